"""The policy factory by name: the reference controllers (:data:`agents.smc.REFERENCE`), and every other name
as a learned checkpoint (:func:`agents.policy.load_policy`)."""

from __future__ import annotations

from typing import Any

from .smc import REFERENCE


def make_policy(name: str, env: Any) -> Any:
    """A policy by name: a reference controller of ``agents.smc.REFERENCE`` (bioinspired, smc (phi = 1),
    smc_phi3, the observer forms bioinspired_observer, smc_observer and their 0.16 forms, the tuned and
    scheduled gains of agents.smc.TUNED, zero), or an RL checkpoint (``baselines.load_policy``)."""
    if name in REFERENCE:
        return REFERENCE[name](env)
    from .policy import load_policy  # (numpy and safetensors only)

    return load_policy(name, env)


def action_level(name: str) -> str:
    """The action level a named policy acts at: ``"force"`` for the reference controllers here (they
    act at either level), a checkpoint's own level (its meta.json) otherwise."""
    return str(policy_env_options(name).get("action_type", "force"))


def policy_env_options(name: str) -> dict[str, Any]:
    """The env options a named policy must act in: the force level for the reference controllers (at the
    latest env version: they read either), a checkpoint's recorded interface (its meta.json
    ``env_options``) and the env version it was trained on otherwise. A ladder checkpoint from before
    those were recorded (``scratch/<rung>``) acts at its rung's interface; an older one at its action
    level and scale."""
    if name in REFERENCE:
        return {"action_type": "force"}
    from .policy import checkpoint_meta, recorded_version

    meta = checkpoint_meta(name)
    opts = _interface(name, meta)
    version = recorded_version(meta)
    if version is not None:  # (checked by load_policy's env check, which names it)
        opts["env_version"] = version
    return opts


def _interface(name: str, meta: dict[str, Any]) -> dict[str, Any]:
    """The interface options a checkpoint's meta.json records (or implies, for the earliest ones)."""
    from auv_formation_env.envs.ladder import LADDER_NAMES, rung
    from auv_formation_env.envs.options import INTERFACE_OPTIONS

    from .policy import _checked_options

    recorded = meta.get("env_options") or {}
    if recorded:
        recorded = _checked_options(name, recorded)
        return {k: recorded[k] for k in INTERFACE_OPTIONS if k in recorded}
    label = str(meta.get("name", ""))
    if label.startswith("scratch/") and label.split("/", 1)[1] in LADDER_NAMES:
        opts = rung(label.split("/", 1)[1]).env_options
        return {k: opts[k] for k in INTERFACE_OPTIONS if k in opts}
    out: dict[str, Any] = {"action_type": meta.get("action_type", "force")}
    if meta.get("accel_max_required") is not None:
        out["accel_max"] = meta["accel_max_required"]
    return out


def policy_env(name: str, scenario: Any = None, **changes: Any) -> Any:
    """The PettingZoo env a named policy acts in, on any ``scenario``: for a checkpoint, the env version
    and every interface option its ``meta.json`` records (decision period, action level and scale,
    smoothness options; :func:`policy_env_options`), for a reference controller the force level; the
    scenario's fields and ``changes`` (e.g. ``conditions=...``, ``duration=...``) on top. Without a
    ``scenario``: the paper's, or for a thrusters-level policy or one trained on the BlueROV2 task splits
    the BlueROV2 square (``square4_bluerov2_lawnmower``).
    ``load_policy(name, policy_env(name, "ring6_hexagon_helix"))`` always loads."""
    from auv_formation_env import parallel_env

    from .policy import checkpoint_meta, checkpoint_path, load_policy

    if name not in REFERENCE and not checkpoint_path(name).exists():
        load_policy(name, None)  # (raises the FileNotFoundError that lists every name)
    options = policy_env_options(name)
    clash = sorted(k for k in changes if k in options)
    if clash:
        raise ValueError(
            f"policy_env({name!r}): {clash} are the policy's own env options (what its actions and observations "
            "mean); pass scenario fields or conditions only"
        )
    if scenario is None:  # (a policy for the BlueROV2: trained at its thrusters or on its task splits)
        rov = options.get("action_type") == "thrusters" or (
            name not in REFERENCE and (checkpoint_meta(name).get("scenarios") or {}).get("vehicle") == "bluerov2_heavy"
        )
        scenario = "square4_bluerov2_lawnmower" if rov else "paper"
    return parallel_env(scenario, **options, **changes)
