"""Learned policies behind the reference policies' interface (``reset()``, ``policy(obs) -> actions``).

Loading and running a shipped checkpoint needs numpy and safetensors only: the actor is read from its
pickle-free files (:mod:`agents.actor`); only ``trusted=True`` imports stable-baselines3 to unpickle a zip.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from auv_formation_env._fields import check_residual_scale, short
from auv_formation_env.envs.observation import BODY_VERSION as FEATURE_VERSION
from auv_formation_env.envs.observation import MEMORY_DIM, body_features
from auv_formation_env.envs.options import INTERFACE_OPTIONS

from .actor import ACTOR_JSON, CheckpointError, NumpyActor, read_actor, read_json_object

#: the shipped checkpoints: data of the training package, read here without importing it
CHECKPOINTS = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints"
#: the shipped checkpoints the comparison shows by default
ALGOS = ("pure_acceleration", "pure_force", "generalist", "ppo", "sac", "residual")


class LearnedPolicy:
    """A trained actor on each agent's features; with ``prior``, a residual on that controller.

    ``model`` is a :class:`~baselines.actor.NumpyActor` (a shipped, pickle-free checkpoint) or
    a live SB3 model (training's evaluations, ``trusted=True`` loads); both give the
    deterministic action.

    ``action_type`` and ``feature_version`` are what the model was trained with: an env at
    another action level, or features of another version, would give actions that mean
    something else, so both are checked against the env here.
    """

    def __init__(
        self,
        model: Any,
        env: Any,
        prior: Any = None,
        residual_scale: float | tuple[float, ...] = 0.0,
        name: str = "rl",
        action_type: str = "force",
        feature_version: int = FEATURE_VERSION,
    ) -> None:
        self.model = model
        self.prior = prior
        self.name = name
        base = getattr(env, "unwrapped", env)
        if not hasattr(base, "possible_agents"):
            raise TypeError(
                f"policy {short(name)} acts on a PettingZoo ParallelEnv (auv_formation_env.parallel_env(...)), got "
                f"{type(base).__name__}; a Gymnasium env's joint view is not a set of agents"
            )
        self.agents = list(base.possible_agents)
        env_level = getattr(getattr(base, "task", None), "action_type", "force")
        if env_level != action_type:
            raise ValueError(
                f"policy {short(name)} was trained at the {short(action_type)} action level; this env has "
                f"action_type={short(env_level)} (build it with action_type={short(action_type)})"
            )
        # an env that hands out the body features already (observation_type="body") is fed as it is;
        # a residual's controller prior acts on the raw observation, so it needs a raw env
        self._body_env = getattr(getattr(base, "task", None), "observation_type", "raw") == "body"
        task = getattr(base, "task", None)
        # with observe_action the env hands each agent its last command after the observation, with
        # error_memory its error memory's features after that: the actor's inputs as they come
        self._own_dim = task.action_dim if getattr(task, "observe_action", False) else 0
        self._own_dim += MEMORY_DIM if getattr(task, "error_memory", 0.0) else 0
        self._action_dim = int(getattr(task, "action_dim", 6))  # 6, or one value per thruster
        if self._body_env and prior is not None:
            raise ValueError(
                f"policy {short(name)} is a residual on a controller, which acts on the raw observation; this env has "
                "observation_type='body' (build it with observation_type='raw')"
            )
        # one bound for every channel (a Python float, as before) or one per channel of the prior's action
        self.residual_scale = check_residual_scale(
            residual_scale, f"policy {short(name)} residual_scale", None if prior is None else self._action_dim, 1e6
        )
        self._scale = self.residual_scale if isinstance(self.residual_scale, float) else np.array(self.residual_scale)
        if feature_version != FEATURE_VERSION:
            raise ValueError(
                f"policy {short(name)} was trained on feature version {feature_version}; this package computes "
                f"version {FEATURE_VERSION} (use the package release it was trained with)"
            )

    def reset(self) -> None:
        if self.prior is not None:
            self.prior.reset()

    def _rl(self, obs: np.ndarray) -> np.ndarray:
        flat = obs.reshape(-1, obs.shape[-1])
        if self._body_env:
            flat = flat.astype(np.float32)
        elif self._own_dim:  # raw observation, then the agent's own columns: the features, then those
            k = self._own_dim
            flat = np.concatenate([body_features(flat[:, :-k]), flat[:, -k:].astype(np.float32)], axis=1)
        else:
            flat = body_features(flat)
        if isinstance(self.model, NumpyActor):
            a = self.model(flat)
        else:
            a, _ = self.model.predict(flat, deterministic=True)
        return np.clip(np.asarray(a, dtype=float).reshape(obs.shape[:-1] + (self._action_dim,)), -1.0, 1.0)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Batched form: obs [B, N, D] -> actions [B, N, A] (A = 6, or one per thruster; each row from its own
        observation)."""
        obs = np.asarray(obs)
        a = self._rl(obs)
        if self.prior is not None:
            # the prior's action in float32, as its dict interface gives it (batched = one at a time, bit for bit)
            a = np.clip(self.prior.act(obs).astype(np.float32) + self._scale * a, -1.0, 1.0)
        return a

    def __call__(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        names = list(observations)
        a = self._rl(np.stack([observations[n] for n in names]))
        if self.prior is not None:
            prior = self.prior(observations)
            a = np.clip(np.stack([prior[n] for n in names]) + self._scale * a, -1.0, 1.0)
        return {n: a[k].astype(np.float32) for k, n in enumerate(names)}


def shipped_checkpoints() -> list[str]:
    """The names ``load_policy`` takes for the shipped checkpoints: every folder (two levels deep) with an
    actor or a ``selected.json``, leaving out the seeds of a multi-seed folder (its name loads its
    selected seed) and the study folders (``marl/...`` and the recipes' ``pilots/...``, loadable by path)."""
    if not CHECKPOINTS.exists():
        return []
    names = []
    for top in sorted(p for p in CHECKPOINTS.iterdir() if p.is_dir()):
        for folder in (top, *sorted(p for p in top.iterdir() if p.is_dir())):
            if folder.name.startswith("seed_") or top.name.startswith("marl") or top.name == "pilots":
                continue
            if (folder / ACTOR_JSON).exists() or (folder / "selected.json").exists():
                names.append(folder.relative_to(CHECKPOINTS).as_posix())
    return names


def checkpoint_path(name: Any) -> Path:
    """A checkpoint name or path -> its folder or .zip (a multi-seed folder -> its selected seed, which
    ``selected.json`` names: a plain name of one of its subfolders, nothing else)."""
    import os

    if not isinstance(name, (str, os.PathLike)):
        raise TypeError(f"a policy is named by a str or a path, got {type(name).__name__} {short(name)}")
    if isinstance(name, str) and not 0 < len(name) <= 4096:
        raise ValueError(f"a policy name or path has 1 to 4096 characters, got {len(name)}")
    try:
        path = CHECKPOINTS / name if (CHECKPOINTS / name).is_dir() else Path(name)
        selected = path / "selected.json"
        has_selected = selected.exists() or selected.is_symlink()
    except OSError as exc:  # a name too long for the file system
        raise ValueError(f"policy {short(str(name))}: not a usable path ({exc.strerror or exc})") from None
    if has_selected:
        seed = read_json_object(selected).get("seed_folder")
        parts = Path(seed).parts if isinstance(seed, str) and 0 < len(seed) <= 255 else ()
        if not parts or Path(seed).is_absolute() or any(p in (".", "..") for p in parts) or len(parts) > 3:
            raise CheckpointError(
                f"checkpoint {short(str(selected), 200)}: seed_folder must name a folder inside {short(path.name)} "
                f"(a relative path without '..'), got {short(seed)}"
            )
        target = path / seed
        if not target.is_dir() or not target.resolve().is_relative_to(path.resolve()):
            raise CheckpointError(
                f"checkpoint {short(str(selected), 200)}: seed_folder {short(seed)} is not a folder inside {short(path.name)}"
            )
        path = path / seed
    return path


def checkpoint_meta(name: str) -> dict[str, Any]:
    """The meta.json of a checkpoint (``{}`` if there is none)."""
    path = checkpoint_path(name)
    return _read_meta((path.parent if path.suffix == ".zip" else path) / "meta.json")


def load_policy(name: str, env: Any, device: str = "cpu", trusted: bool = False) -> Any:
    """Load a shipped checkpoint by name (``pure_acceleration``, ``pure_force``, ``generalist``, ``ppo``,
    ``sac``, ``residual``, ``residual_robust``, ``memory``) or a path to a checkpoint folder (or, trusted,
    an SB3 .zip). A :class:`LearnedPolicy`, or for ``memory`` (a stacked-observation actor) a
    :class:`~baselines.memory.MemoryPolicy`, whose ``reset()`` clears its history.

    By default only the pickle-free actor is read (``actor.safetensors`` + ``actor.json``,
    see :mod:`baselines.actor`): nothing in the folder can run code. ``trusted=True``
    unpickles the SB3 ``best_model.zip`` instead, which executes whatever the file
    names: use it only for files you made yourself. A multi-seed folder (``seed_0``,
    ``seed_1``, ...) names the seed it ships in ``selected.json`` (the median seed,
    written by ``python -m studies.report`` or ``python -m studies.generalise``).
    Every bad checkpoint raises :class:`~baselines.actor.CheckpointError` (or
    ``FileNotFoundError``) naming the file and the problem.
    """
    if not isinstance(trusted, bool):  # a "False" from a config file or a 1 must never unpickle
        raise TypeError(
            f"load_policy: trusted must be True or False (a Python bool), got {type(trusted).__name__} "
            f"{str(trusted)[:40]!r}; only trusted=True unpickles an SB3 zip"
        )
    path = checkpoint_path(name)
    if not path.exists():
        from .smc import REFERENCE

        raise FileNotFoundError(
            f"no policy or checkpoint {short(name)}: reference controllers are {sorted(REFERENCE)}; shipped "
            f"checkpoints are {shipped_checkpoints()} (the study runs under marl/ and marl_scratch/ load by "
            "path); or give a path to a checkpoint folder"
        )
    folder = path.parent if path.is_file() else path
    meta = _read_meta(folder / "meta.json")
    if trusted is True and meta.get("algo") != "dagger":  # (a memory policy has no SB3 zip: its actor is all it is)
        model, desc = _load_sb3(path if path.is_file() else folder / "best_model.zip", meta, device)
    else:
        if path.is_file():
            raise CheckpointError(
                f"checkpoint {short(str(path))}: a file; the default load reads a checkpoint folder's pickle-free "
                f"actor ({ACTOR_JSON}). An SB3 zip is unpickled (it can run code) only with trusted=True"
            )
        if not (folder / ACTOR_JSON).exists() and (folder / "best_model.zip").exists():
            raise CheckpointError(
                f"checkpoint {short(str(folder))}: no pickle-free actor ({ACTOR_JSON}), only an SB3 zip, which "
                "unpickles (and can run code): export it with python -m baselines.export, or load it with "
                "trusted=True if you made it"
            )
        model, desc = read_actor(folder)
        for key in ("action_type", "feature_version", "residual", "prior"):
            if key in meta and meta[key] != desc.get(key):
                raise CheckpointError(
                    f"checkpoint {short(str(folder))}: meta.json says {key} = {short(meta[key])}, "
                    f"{ACTOR_JSON} says {short(desc.get(key))}"
                )
    task = getattr(getattr(env, "unwrapped", env), "task", None)
    _check_env_options(name, meta, task)
    # the columns after the features: the last command (observe_action), the error memory (error_memory)
    for field, what, option in (("command_inputs", "its last command", "observe_action"),
                                ("memory_inputs", "an error memory", "error_memory")):  # fmt: skip
        inputs = desc.get(field, 0)
        if task is not None and bool(inputs) != bool(getattr(task, option)):
            raise ValueError(
                f"policy {short(name)} {'observes' if inputs else 'does not observe'} {what} (actor.json {field} = "
                f"{short(inputs)}); this env has {option} = {getattr(task, option)!r}: build its env with "
                f"agents.policy_env({short(name)}, scenario)"
            )
    act_dim = desc.get("act_dim", 6)
    if task is not None and act_dim != task.action_dim:
        raise ValueError(
            f"policy {short(name)} gives {act_dim} values per agent; this env's action has {task.action_dim} "
            f"(action_type={short(task.action_type)}{', one per thruster' if task.action_type == 'thrusters' else ''})"
        )
    if desc.get("stack", 1) > 1:  # a memory policy: its own history per agent row
        from .memory import MemoryPolicy

        label = meta.get("name", desc.get("name") or name)
        return MemoryPolicy(model, env, desc["stack"], name=label, inputs=tuple(desc.get("inputs", [])))
    prior = None
    if desc.get("residual"):
        from .smc import controller

        spec = desc.get("prior") or {"law": "bioinspired", "gains": {}}  # (before 0.14: the paper's gains)
        prior = controller(spec["law"], env, spec["gains"], spec.get("observer", False))
    return LearnedPolicy(
        model,
        env,
        prior=prior,
        residual_scale=desc.get("residual_scale", 0.0),
        name=meta.get("name", desc.get("name") or name),
        action_type=desc.get("action_type", "force"),
        feature_version=desc.get("feature_version", 1),
    )


#: the interface options a checkpoint's meta.json may fix (``env_options``), compared with the env's task
_INTERFACE = tuple(k for k in INTERFACE_OPTIONS if k != "substeps")
#: what a checkpoint's ``env_options`` may hold: its interface and the env version it was trained on
_RECORDED = (*INTERFACE_OPTIONS, "env_version")
_REAL = ("dt", "action_rate", "action_tau")


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and bool(np.isfinite(x)) and abs(x) < 1e300


def _checked_options(name: Any, required: Any) -> dict[str, Any]:
    """``meta.json``'s ``env_options`` with every value of its JSON type (a number is a number, not a bool
    or a list; ``accel_max`` six of them; ``observe_action`` true or false; ``env_version`` a registered
    version) and no unknown key."""
    from auv_formation_env.envs.options import ENV_VERSIONS

    if not isinstance(required, dict):
        raise CheckpointError(f"policy {short(name)}: meta.json env_options must be a table, got {short(required)}")
    unknown = sorted(str(k) for k in required if k not in _RECORDED)
    if unknown:
        raise CheckpointError(
            f"policy {short(name)}: meta.json env_options has unknown key(s) {short(unknown)}; known are "
            f"{list(_RECORDED)}"
        )
    for key, value in required.items():
        if key == "env_version":
            ok = isinstance(value, int) and not isinstance(value, bool) and value in ENV_VERSIONS
        elif key in _REAL:
            ok = _is_real(value) and value > 0
        elif key == "substeps":
            ok = isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= 10_000
        elif key == "accel_max":
            ok = isinstance(value, list) and len(value) == 6 and all(_is_real(v) and v > 0 for v in value)
        elif key == "observe_action":
            ok = isinstance(value, bool)
        elif key == "error_memory":
            ok = _is_real(value) and 0 <= value <= 1e4
        else:  # action_type, action_mode
            ok = isinstance(value, str) and len(value) < 40
        if not ok:
            what = {"accel_max": "a list of 6 positive numbers", "observe_action": "true or false",
                    "error_memory": "a number of seconds from 0 to 10000",
                    "substeps": "an integer from 1 to 10000", "action_type": "a string",
                    "action_mode": "a string", "env_version": f"one of {list(ENV_VERSIONS)}",
                    }.get(key, "a positive number")  # fmt: skip
            raise CheckpointError(
                f"policy {short(name)}: meta.json env_options.{key} must be {what}, got {short(value)}"
            )
    return required


def recorded_version(meta: dict[str, Any]) -> Any:
    """The env version a checkpoint was trained on: its ``meta.json``'s ``env_version`` (also in its
    ``env_options`` from 0.17), or None for a checkpoint that records none."""
    options = meta.get("env_options")
    inner = options.get("env_version") if isinstance(options, dict) else None
    return meta.get("env_version", inner)


def env_mismatches(meta: dict[str, Any], task: Any, name: Any = "policy") -> list[str]:
    """Every way ``task`` differs from the env a checkpoint was trained on (its ``meta.json``): the
    interface options it records (``substeps`` is recorded, not required: it changes the integration, not
    what an action means) and its env version. Empty when the policy may act there."""
    required = meta.get("env_options")
    out = []
    scale = meta.get("accel_max_required")  # (earlier checkpoints: the acceleration scale, no env_options)
    if scale is not None and meta.get("action_type") == "acceleration" and "accel_max" not in (required or {}):
        if not (isinstance(scale, list) and len(scale) == 6 and all(_is_real(v) and v > 0 for v in scale)):
            raise CheckpointError(f"policy {short(name)}: meta.json accel_max_required must be 6 positive numbers")
        if not np.allclose(task.accel_max, scale):
            out.append(f"accel_max = {short(scale)} (this env: {short(task.accel_max.tolist())})")
    version = recorded_version(meta)
    if version is not None:  # (versions 0-2 differ in the reward only; 3 wraps and bounds the raw observation)
        from auv_formation_env.envs.observation import WRAPPED_VERSION

        if not isinstance(version, int) or isinstance(version, bool):
            raise CheckpointError(
                f"policy {short(name)}: meta.json env_version must be an integer, got {short(version)}"
            )
        if (version >= WRAPPED_VERSION) != (task.env_version >= WRAPPED_VERSION):
            out.append(
                f"env_version = {version} (this env: {task.env_version}; before {WRAPPED_VERSION} and from it the "
                "raw observation differs)"
            )
    if required is None:  # (an earlier checkpoint: its action level is all it records of the interface)
        level = meta.get("action_type")
        if isinstance(level, str) and level != getattr(task, "action_type", level):
            out.insert(0, f"action_type = {short(level)} (this env: {short(task.action_type)})")
        return out
    required = _checked_options(name, required)
    have = task.interface_options()
    for key in _INTERFACE:
        if key == "error_memory":  # (a checkpoint from before 0.20 observes no error memory)
            required = {**required, key: required.get(key, 0.0)}
        if key not in required or (key == "accel_max" and required.get("action_type") != "acceleration"):
            continue  # (the acceleration scale matters at the acceleration level only)
        want, got = required[key], have[key]
        mode = {"action_rate": "rate", "action_tau": "filter"}.get(key)
        if mode and have["action_mode"] != mode and required.get("action_mode") != mode:
            continue  # (the rate matters in rate mode only, the time constant in filter mode only)
        real = ("dt", "accel_max", "action_rate", "action_tau", "error_memory")
        same = bool(np.allclose(want, got)) if key in real else want == got
        if not same:
            out.append(f"{key} = {short(want)} (this env: {short(got)})")
    return out


def _check_env_options(name: Any, meta: dict[str, Any], task: Any) -> None:
    """Refuse an env whose interface differs from the one the policy was trained on, naming every
    mismatched option at once, and the call that builds the right env."""
    if task is None:
        return
    wrong = env_mismatches(meta, task, name)
    if wrong:
        raise ValueError(
            f"policy {short(name)} was trained on an env with {'; '.join(wrong)}; build its env with "
            f"agents.policy_env({short(name)}, scenario) (the checkpoint's env on any scenario)"
        )


def _read_meta(path: Path) -> dict[str, Any]:
    """A checkpoint's meta.json (``{}`` if it has none)."""
    return read_json_object(path) if path.exists() else {}


def _load_sb3(zip_path: Path, meta: dict[str, Any], device: str) -> tuple[Any, dict[str, Any]]:
    """``trusted=True``: unpickle an SB3 zip (this runs code the file names)."""
    import zipfile

    from stable_baselines3 import PPO, SAC

    if not zip_path.is_file():
        raise FileNotFoundError(f"no checkpoint at {short(str(zip_path))}")
    if not zipfile.is_zipfile(zip_path):
        raise CheckpointError(f"checkpoint {short(str(zip_path))}: not a zip file (an SB3 model is a .zip)")
    algo = meta.get("algo", "ppo")
    if algo not in ("ppo", "sac"):
        raise CheckpointError(f"checkpoint {short(str(zip_path))}: unknown algorithm {short(algo)} in meta.json")
    try:
        scale = check_residual_scale(meta.get("residual_scale", 0.0), "residual_scale", None, 1e6)
    except ValueError as exc:
        raise CheckpointError(f"checkpoint {short(str(zip_path))}: meta.json: {exc}") from None
    model = {"ppo": PPO, "sac": SAC}[algo].load(str(zip_path), device=device)
    desc = {k: meta.get(k, d) for k, d in (("action_type", "force"), ("feature_version", 1), ("residual", False))}
    return model, desc | {"residual_scale": scale, "prior": meta.get("prior")}
