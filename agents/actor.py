"""Checkpoints that load without running code: an actor as safetensors weights plus a JSON description.

An SB3 ``.zip`` holds pickles, and unpickling a file runs whatever code the file
names: a shared checkpoint could run a shell command inside ``load_policy``. The
shipped checkpoints therefore carry their deterministic actor twice over:

* ``actor.safetensors``: the weight matrices and biases, in the safetensors format
  (a JSON header and raw little-endian arrays: nothing in it can execute), read
  with ``safetensors.numpy`` into numpy arrays;
* ``actor.json``: what the weights mean: the layer names in order, the
  activation, the output squashing, input and output sizes, the action level, the
  feature version and the residual settings.

:class:`NumpyActor` evaluates the network in numpy (``a = out(act(W_k ... x))``,
clipped to [-1, 1]), which needs neither torch nor SB3 at run time. The SB3 zip
stays beside it for resuming training and is read only with ``trusted=True``.

This module reads and runs an actor (numpy and safetensors only); writing one from a live SB3 model
is training's (:mod:`baselines.actor`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from auv_formation_env._fields import check_residual_scale, read_at_most, short, stat_regular_file
from auv_formation_env.envs.observation import BODY_DIM as FEATURE_DIM
from auv_formation_env.envs.observation import MEMORY_DIM

ACTOR_FORMAT = 1
ACTOR_JSON = "actor.json"
ACTOR_WEIGHTS = "actor.safetensors"
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}
SQUASH = {"none": lambda x: x, "tanh": np.tanh}
#: the longest observation history a memory policy may read (its input is stack x 33 features)
MAX_STACK = 64
#: the widest action an actor may give (the thrusters level: one value per thruster)
MAX_ACTION = 16  # (the env allows 16 thrusters per vehicle)
#: the largest layer a shipped actor may have (a 4096 x 4096 float32 matrix is 64 MiB)
MAX_WIDTH = 4096
MAX_FILE_BYTES = 256 * 2**20
#: the most layers an actor may list (each a weight and a bias in the safetensors file)
MAX_LAYERS = 32
#: the largest safetensors header (JSON) read: a few hundred bytes per tensor
MAX_HEADER_BYTES = 1 << 16
#: the largest checkpoint JSON file (actor.json, meta.json, selected.json)
MAX_JSON_BYTES = 1 << 20


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: the message names the file and the problem."""


def _fail(path: Path, problem: str) -> CheckpointError:
    return CheckpointError(f"checkpoint {short(str(path), 200)}: {problem}")


def _regular(path: Path, limit: int, missing: str = "missing") -> None:
    """``path`` is a regular file of at most ``limit`` bytes (:func:`~auv_formation_env._fields.stat_regular_file`)."""
    try:
        st = stat_regular_file(path)
    except FileNotFoundError:
        raise _fail(path, missing) from None
    except ValueError as exc:
        raise _fail(path, str(exc)) from None
    if st.st_size > limit:
        raise _fail(path, f"{st.st_size} bytes; the limit is {limit} bytes")


def read_regular_file(path: Path, limit: int, missing: str = "missing") -> bytes:
    """The bytes of the regular file ``path`` (:func:`_regular`), at most ``limit`` of them."""
    _regular(path, limit, missing)
    try:
        return read_at_most(path, limit)
    except ValueError as exc:
        raise _fail(path, str(exc)) from None


class NumpyActor:
    """The deterministic actor of a PPO (mean action) or SAC (tanh of the mean) policy, in numpy.

    Each row is evaluated on its own (one matrix-vector product per layer, in float64), so a
    row's action does not depend on how many rows are evaluated together: a batched rollout
    of many fleets gives bit for bit the actions of one fleet at a time (a matrix-matrix
    product's blocking would change the last bits with the batch size).
    """

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], activation: str, squash: str) -> None:
        self.layers = [(w.astype(np.float64), b.astype(np.float64)) for w, b in layers]
        self.activation = activation
        self.squash = squash
        self._act = ACTIVATIONS[activation]
        self._squash = SQUASH[squash]

    def __call__(self, features: np.ndarray) -> np.ndarray:
        """features [M, F] -> actions [M, act_dim] in [-1, 1]."""
        x = np.asarray(features, dtype=np.float64).reshape(-1, self.obs_dim)
        *hidden, (w_out, b_out) = self.layers
        out = np.empty((len(x), self.act_dim))
        for m in range(len(x)):
            h = x[m]
            for w, b in hidden:
                h = self._act(w @ h + b)
            out[m] = self._squash(w_out @ h + b_out)
        return np.clip(out, -1.0, 1.0)

    @property
    def obs_dim(self) -> int:
        return int(self.layers[0][0].shape[1])

    @property
    def act_dim(self) -> int:
        return int(self.layers[-1][0].shape[0])


class _StrictJSON(ValueError):
    """What a checkpoint's JSON may not hold although Python's parser takes it: NaN, duplicate keys.
    (Infinity stays readable: Python's own writer gives it for a score that never became finite, as a
    run's ``best_eval_score`` before its first surviving evaluation.)"""


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise _StrictJSON(f"not valid JSON: duplicate key(s) {short(dup)} (which one counts would be a guess)")
    return dict(pairs)


def _nan_path(value: Any, where: str = "") -> str | None:
    """The path of the first NaN in ``value`` (``key.sub[2]``), or None."""
    if isinstance(value, float) and value != value:
        return where or "the value"
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for k, v in items:
        found = _nan_path(v, f"{where}[{k}]" if isinstance(k, int) else (f"{where}.{k}" if where else str(k)))
        if found:
            return found
    return None


def _text_ok(value: Any) -> None:
    """Every string of ``value`` (keys too) encodes as UTF-8: no lone surrogates."""
    if isinstance(value, str):
        value.encode("utf-8")
    elif isinstance(value, dict):
        for k, v in value.items():
            _text_ok(k)
            _text_ok(v)
    elif isinstance(value, list):
        for v in value:
            _text_ok(v)


def read_json_object(path: Path) -> dict[str, Any]:
    """A checkpoint's JSON file (actor.json, meta.json, selected.json) as a dict; every problem a
    CheckpointError naming it (a regular file of at most 1 MiB; integers past Python's 4300 digits and
    nesting past its recursion limit are refused by the parser, and named here)."""
    raw = read_regular_file(
        path, MAX_JSON_BYTES, "missing (a pickle-free checkpoint has actor.json beside actor.safetensors)"
    )
    try:
        data = json.loads(raw.decode("utf-8"), object_pairs_hook=_unique_keys)
    except _StrictJSON as exc:
        raise _fail(path, str(exc)) from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:  # (JSONDecodeError is a ValueError)
        raise _fail(path, f"not valid JSON ({short(str(exc), 120)})") from None
    nan = _nan_path(data)
    if nan:
        raise _fail(path, f"{nan} is NaN, not a number a checkpoint may hold")
    try:
        _text_ok(data)  # a lone surrogate (a "\ud800" escape) is no text
    except UnicodeEncodeError as exc:
        raise _fail(path, f"holds a string that is not valid Unicode text ({short(str(exc), 80)})") from None
    if not isinstance(data, dict):
        raise _fail(path, f"expected a JSON object, got {type(data).__name__}")
    return data


def check_safetensors_header(path: Path, names: list[str]) -> None:
    """Read only the header of a safetensors file and check it before the weights are loaded: its size,
    the weight and bias of each listed layer, and the dtype of every entry (float32), so that a header of
    a million entries or a bfloat16 tensor (numpy has no such dtype) is named, not parsed."""
    import struct

    with open(path, "rb") as f:
        head = f.read(8)
        if len(head) < 8:
            raise _fail(path, "not a safetensors file (shorter than its 8-byte header length)")
        (n,) = struct.unpack("<Q", head)
        if n > MAX_HEADER_BYTES:
            raise _fail(
                path,
                f"not a safetensors file of an actor: its header length says {n} bytes; the limit is "
                f"{MAX_HEADER_BYTES} (a few hundred bytes per tensor)",
            )
        try:
            header = json.loads(f.read(n).decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise _fail(path, "not a safetensors file (its header is not JSON)") from None
    if not isinstance(header, dict):
        raise _fail(path, "not a safetensors file (its header is not a JSON object)")
    for n in names:
        if f"{n}.weight" not in header or f"{n}.bias" not in header:
            raise _fail(path, f"no tensors {n}.weight / {n}.bias (actor.json lists layer {n!r})")
    for key in sorted(k for k in header if k != "__metadata__"):
        entry = header[key]
        dtype = entry.get("dtype") if isinstance(entry, dict) else None
        if dtype != "F32":
            raise _fail(path, f"tensor {short(key)} has dtype {short(dtype)}; the actor's tensors are float32 (F32)")


#: the gains a residual's prior may name, by law (agents.smc.LAWS)
PRIOR_GAINS = {
    "conventional": ("k1", "beta0", "phi", "degree_limit"),
    "bioinspired": ("k1", "beta0", "A", "B", "D", "degree_limit"),
}


def _check_prior(jpath: Path, prior: Any) -> None:
    """A residual's controller prior (``{"law": ..., "gains": {...}}``, optionally ``"observer": true``), or
    none (an older residual: the bioinspired SMC with its default gains): a known law and finite numbers
    for known gains."""
    if prior is None:
        return
    if not isinstance(prior, dict) or not {"law", "gains"} <= set(prior) <= {"law", "gains", "observer"}:
        raise _fail(jpath, f"prior must be a table with 'law', 'gains' and optionally 'observer', got {short(prior)}")
    if "observer" in prior:
        from .smc import check_observer_form

        try:
            check_observer_form(prior["observer"], "prior.observer")
        except ValueError as exc:
            raise _fail(jpath, str(exc)) from None
    law, gains = prior["law"], prior["gains"]
    if not isinstance(law, str) or law not in PRIOR_GAINS:
        raise _fail(jpath, f"prior.law {short(law)} is not one of {sorted(PRIOR_GAINS)}")
    if not isinstance(gains, dict):
        raise _fail(jpath, f"prior.gains must be a table of gain names to numbers, got {short(gains)}")
    for k, v in gains.items():
        if k not in PRIOR_GAINS[law]:
            raise _fail(
                jpath, f"prior.gains: {short(k)} is not a gain of the {law} law (known: {list(PRIOR_GAINS[law])})"
            )
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or not 0 <= v <= 1e6:
            raise _fail(jpath, f"prior.gains.{k} must be a finite number in [0, 1e6], got {short(v)}")


def read_actor(folder: Path) -> tuple[NumpyActor, dict[str, Any]]:
    """Load and check an exported actor: every inconsistency is a :class:`CheckpointError` naming the file."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    jpath, wpath = folder / ACTOR_JSON, folder / ACTOR_WEIGHTS
    desc = read_json_object(jpath)
    if isinstance(desc.get("format"), bool) or desc.get("format") != ACTOR_FORMAT:  # (True == 1 in Python)
        raise _fail(jpath, f"format {short(desc.get('format'))}; this package reads format {ACTOR_FORMAT}")
    if desc.get("algo") not in ("ppo", "sac", "dagger"):
        raise _fail(jpath, f"unknown algorithm {short(desc.get('algo'))}; known are 'ppo', 'sac', 'dagger'")
    for key, choices in (("activation", ACTIVATIONS), ("squash", SQUASH)):
        if not isinstance(desc.get(key), str) or desc.get(key) not in choices:
            raise _fail(jpath, f"{key} {short(desc.get(key))} is not one of {sorted(choices)}")
    levels = ("force", "acceleration", "thrusters")
    if not isinstance(desc.get("action_type"), str) or desc.get("action_type") not in levels:
        raise _fail(jpath, f"action_type {short(desc.get('action_type'))} is not one of {list(levels)}")
    for key in ("feature_version", "obs_dim", "act_dim"):
        v = desc.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_WIDTH * MAX_STACK:
            raise _fail(jpath, f"{key} must be an integer in [0, {MAX_WIDTH * MAX_STACK}], got {short(v)}")
    try:  # one finite number in [0, 1e6], or one per channel of the prior's action
        check_residual_scale(desc.get("residual_scale", 0.0), "residual_scale", None, 1e6)
    except ValueError as exc:
        raise _fail(jpath, str(exc)) from None
    if not isinstance(desc.get("residual", False), bool):
        raise _fail(jpath, f"residual must be true or false, got {short(desc.get('residual'))}")
    _check_prior(jpath, desc.get("prior"))
    names = desc.get("layers")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and 0 < len(n) <= 64 for n in names):
        raise _fail(jpath, f"layers must be a non-empty list of names (up to 64 characters), got {short(names)}")
    if len(names) > MAX_LAYERS or len(set(names)) != len(names):
        raise _fail(
            jpath, f"layers must name at most {MAX_LAYERS} distinct layers (each stored once), got {short(names)}"
        )
    _regular(wpath, MAX_FILE_BYTES, "missing (the weights of actor.json)")
    check_safetensors_header(wpath, names)
    try:
        tensors = load_file(str(wpath))
    except (SafetensorError, OSError, ValueError, TypeError) as exc:
        raise _fail(wpath, f"not a safetensors file numpy can read ({short(str(exc), 120)})") from None
    layers = []
    width = desc["obs_dim"]
    for name in names:
        w, b = tensors.get(f"{name}.weight"), tensors.get(f"{name}.bias")
        if w is None or b is None:
            raise _fail(wpath, f"no tensors {name}.weight / {name}.bias (actor.json lists layer {short(name)})")
        if w.dtype != np.float32 or b.dtype != np.float32:
            raise _fail(wpath, f"layer {short(name)}: expected float32 tensors, got {w.dtype} / {b.dtype}")
        if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],) or w.shape[0] > MAX_WIDTH:
            raise _fail(
                wpath,
                f"layer {short(name)}: weight {w.shape} and bias {b.shape} do not take {width} inputs "
                f"(widths up to {MAX_WIDTH})",
            )
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
            raise _fail(wpath, f"layer {short(name)} holds non-finite weights")
        layers.append((w, b))
        width = w.shape[0]
    stack = desc.get("stack", 1)  # a memory policy reads its last `stack` feature rows
    if isinstance(stack, bool) or not isinstance(stack, int) or not 1 <= stack <= MAX_STACK:
        raise _fail(jpath, f"stack must be an integer in [1, {MAX_STACK}], got {short(stack)}")
    inputs = desc.get("inputs", [])  # a memory policy's constant inputs (baselines.memory.EXTRA_INPUTS)
    if not isinstance(inputs, list) or not all(i in ("delay", "degree", "pinning") for i in inputs):
        raise _fail(jpath, f"inputs must be a list of 'delay', 'degree', 'pinning', got {short(inputs)}")
    # a policy that observes its own last command (observe_action): the command's values follow the features
    commands = desc.get("command_inputs", 0)
    if isinstance(commands, bool) or not isinstance(commands, int) or commands not in (0, desc["act_dim"]):
        raise _fail(
            jpath,
            f"command_inputs must be 0 or act_dim = {short(desc['act_dim'])} (the last command's values), "
            f"got {short(commands)}",
        )
    # a policy that observes its error memory (error_memory): the memory's features follow the command
    memory = desc.get("memory_inputs", 0)
    if isinstance(memory, bool) or not isinstance(memory, int) or memory not in (0, MEMORY_DIM):
        raise _fail(
            jpath, f"memory_inputs must be 0 or {MEMORY_DIM} (the error memory's features), got {short(memory)}"
        )
    width_in = FEATURE_DIM * stack + len(inputs) + commands + memory
    if desc["obs_dim"] != width_in:
        extra = f" and {len(inputs)} inputs" if inputs else ""
        extra += f" and {commands} command values" if commands else ""
        extra += f" and {memory} memory features" if memory else ""
        raise _fail(
            jpath, f"obs_dim {desc['obs_dim']}, but {stack} stacked rows of the policy features{extra} have {width_in}"
        )
    valid = 6 if desc.get("action_type") != "thrusters" else width  # (thrusters: one value per thruster)
    if width != desc["act_dim"] or width != valid or not 1 <= width <= MAX_ACTION:
        raise _fail(
            jpath,
            f"act_dim {desc['act_dim']}, the weights give {width}; an action has 6 values (at the thrusters "
            f"level one per thruster, at most {MAX_ACTION})",
        )
    return NumpyActor(layers, desc["activation"], desc["squash"]), desc
