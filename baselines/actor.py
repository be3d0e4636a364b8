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
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .features import FEATURE_DIM

ACTOR_FORMAT = 1
ACTOR_JSON = "actor.json"
ACTOR_WEIGHTS = "actor.safetensors"
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}
SQUASH = {"none": lambda x: x, "tanh": np.tanh}
#: the longest observation history a memory policy may read (its input is stack x 33 features)
MAX_STACK = 64
#: the largest layer a shipped actor may have (a 4096 x 4096 float32 matrix is 64 MiB)
MAX_WIDTH = 4096
MAX_FILE_BYTES = 256 * 2**20


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: the message names the file and the problem."""


def _fail(path: Path, problem: str) -> CheckpointError:
    return CheckpointError(f"checkpoint {str(path)!r}: {problem}")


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


def sb3_actor_tensors(model: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The actor's weights (name -> float32 array) and its description, from a PPO or SAC model."""
    import torch as th
    from stable_baselines3 import SAC

    if isinstance(model, SAC):
        net, head, activation, squash, algo = model.policy.actor.latent_pi, model.policy.actor.mu, None, "tanh", "sac"
    else:
        net, head, activation, squash, algo = (
            model.policy.mlp_extractor.policy_net,
            model.policy.action_net,
            None,
            "none",
            "ppo",
        )
    linears = [m for m in net if isinstance(m, th.nn.Linear)] + [head]
    acts = {type(m).__name__ for m in net if not isinstance(m, th.nn.Linear)}
    activation = {"Tanh": "tanh", "ReLU": "relu"}.get(next(iter(acts), "Tanh"))
    if activation is None or len(acts) > 1:
        raise ValueError(f"actor activation {sorted(acts)} is not one of {sorted(ACTIVATIONS)}")
    tensors: dict[str, np.ndarray] = {}
    names = []
    for k, lin in enumerate(linears):
        tensors[f"layer{k}.weight"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        tensors[f"layer{k}.bias"] = lin.bias.detach().cpu().numpy().astype(np.float32)
        names.append(f"layer{k}")
    desc = {"format": ACTOR_FORMAT, "algo": algo, "layers": names, "activation": activation, "squash": squash}
    return tensors, desc


def numpy_actor(model: Any) -> NumpyActor:
    """The deterministic actor of a live SB3 model as the shipped checkpoints run it (for evaluations
    of models whose observation rows carry more than the actor reads, such as a centralised critic's)."""
    tensors, desc = sb3_actor_tensors(model)
    layers = [(tensors[f"{n}.weight"], tensors[f"{n}.bias"]) for n in desc["layers"]]
    return NumpyActor(layers, desc["activation"], desc["squash"])


def export_actor(model: Any, folder: Path, meta: dict[str, Any]) -> None:
    """Write ``actor.safetensors`` and ``actor.json`` for ``model`` into ``folder`` (the meta's interface)."""
    from safetensors.numpy import save_file

    tensors, desc = sb3_actor_tensors(model)
    desc |= {
        "obs_dim": int(tensors["layer0.weight"].shape[1]),
        "act_dim": int(tensors[f"{desc['layers'][-1]}.weight"].shape[0]),
        "name": meta.get("name"),
        "action_type": meta.get("action_type", "force"),
        "feature_version": meta.get("feature_version", 1),
        "residual": bool(meta.get("residual", False)),
        "residual_scale": float(meta.get("residual_scale", 0.0)),
    }
    folder.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(folder / ACTOR_WEIGHTS))
    (folder / ACTOR_JSON).write_text(json.dumps(desc, indent=2) + "\n")


def read_json_object(path: Path) -> dict[str, Any]:
    """A checkpoint's JSON file (actor.json, meta.json) as a dict; every problem a CheckpointError naming it."""
    if not path.is_file():
        raise _fail(path, "missing (a pickle-free checkpoint has actor.json beside actor.safetensors)")
    if path.stat().st_size > 1 << 20:
        raise _fail(path, f"{path.stat().st_size} bytes; a checkpoint's JSON file is at most 1 MiB")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise _fail(path, f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise _fail(path, f"expected a JSON object, got {type(data).__name__}")
    return data


def read_actor(folder: Path) -> tuple[NumpyActor, dict[str, Any]]:
    """Load and check an exported actor: every inconsistency is a :class:`CheckpointError` naming the file."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    jpath, wpath = folder / ACTOR_JSON, folder / ACTOR_WEIGHTS
    desc = read_json_object(jpath)
    if desc.get("format") != ACTOR_FORMAT:
        raise _fail(jpath, f"format {desc.get('format')!r}; this package reads format {ACTOR_FORMAT}")
    if desc.get("algo") not in ("ppo", "sac", "dagger"):
        raise _fail(jpath, f"unknown algorithm {desc.get('algo')!r}; known are 'ppo', 'sac', 'dagger'")
    for key, choices in (("activation", ACTIVATIONS), ("squash", SQUASH)):
        if desc.get(key) not in choices:
            raise _fail(jpath, f"{key} {desc.get(key)!r} is not one of {sorted(choices)}")
    if desc.get("action_type") not in ("force", "acceleration"):
        raise _fail(jpath, f"action_type {desc.get('action_type')!r} is not 'force' or 'acceleration'")
    for key in ("feature_version", "obs_dim", "act_dim"):
        if isinstance(desc.get(key), bool) or not isinstance(desc.get(key), int):
            raise _fail(jpath, f"{key} must be an integer, got {desc.get(key)!r}")
    scale = desc.get("residual_scale", 0.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not np.isfinite(scale) or scale < 0:
        raise _fail(jpath, f"residual_scale must be a finite number >= 0, got {scale!r}")
    if not isinstance(desc.get("residual", False), bool):
        raise _fail(jpath, f"residual must be true or false, got {desc.get('residual')!r}")
    names = desc.get("layers")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise _fail(jpath, f"layers must be a non-empty list of names, got {names!r}")
    if not wpath.is_file():
        raise _fail(wpath, "missing (the weights of actor.json)")
    if wpath.stat().st_size > MAX_FILE_BYTES:
        raise _fail(wpath, f"{wpath.stat().st_size} bytes; the limit is {MAX_FILE_BYTES} bytes")
    try:
        tensors = load_file(str(wpath))
    except (SafetensorError, OSError, ValueError) as exc:
        raise _fail(wpath, f"not a safetensors file ({exc})") from None
    layers = []
    width = desc["obs_dim"]
    for name in names:
        w, b = tensors.get(f"{name}.weight"), tensors.get(f"{name}.bias")
        if w is None or b is None:
            raise _fail(wpath, f"no tensors {name}.weight / {name}.bias (actor.json lists layer {name!r})")
        if w.dtype != np.float32 or b.dtype != np.float32:
            raise _fail(wpath, f"layer {name!r}: expected float32 tensors, got {w.dtype} / {b.dtype}")
        if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],) or w.shape[0] > MAX_WIDTH:
            raise _fail(
                wpath,
                f"layer {name!r}: weight {w.shape} and bias {b.shape} do not take {width} inputs "
                f"(widths up to {MAX_WIDTH})",
            )
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
            raise _fail(wpath, f"layer {name!r} holds non-finite weights")
        layers.append((w, b))
        width = w.shape[0]
    stack = desc.get("stack", 1)  # a memory policy reads its last `stack` feature rows
    if isinstance(stack, bool) or not isinstance(stack, int) or not 1 <= stack <= MAX_STACK:
        raise _fail(jpath, f"stack must be an integer in [1, {MAX_STACK}], got {stack!r}")
    inputs = desc.get("inputs", [])  # a memory policy's constant inputs (baselines.memory.EXTRA_INPUTS)
    if not isinstance(inputs, list) or not all(i in ("delay", "degree", "pinning") for i in inputs):
        raise _fail(jpath, f"inputs must be a list of 'delay', 'degree', 'pinning', got {inputs!r}")
    width_in = FEATURE_DIM * stack + len(inputs)
    if desc["obs_dim"] != width_in:
        extra = f" and {len(inputs)} inputs" if inputs else ""
        raise _fail(
            jpath, f"obs_dim {desc['obs_dim']}, but {stack} stacked rows of the policy features{extra} have {width_in}"
        )
    if width != desc["act_dim"] or width != 6:
        raise _fail(jpath, f"act_dim {desc['act_dim']}, the weights give {width}; an action has 6 values")
    return NumpyActor(layers, desc["activation"], desc["squash"]), desc
