"""The policy factory by name: reference controllers here, RL checkpoints from ``baselines``."""

from __future__ import annotations

from typing import Any

from .smc import BioinspiredSMC, ConventionalSMC, ZeroPolicy

#: name -> constructor of the reference policies (every other name is looked up as an RL checkpoint)
REFERENCE = {
    "bioinspired": BioinspiredSMC,
    "smc": lambda env: ConventionalSMC(env, phi=1.0),  # the paper's reproduction setting
    "smc_phi3": lambda env: ConventionalSMC(env, phi=3.0),
    "zero": ZeroPolicy,
}


def make_policy(name: str, env: Any) -> Any:
    """A policy by name: bioinspired, smc (phi = 1), smc_phi3, zero, or an RL checkpoint (``baselines.load_policy``)."""
    if name in REFERENCE:
        return REFERENCE[name](env)
    try:
        from baselines.policy import load_policy  # the RL layer sits above this one: imported on demand
    except ImportError as exc:  # pragma: no cover - baselines needs the rl extra
        raise ValueError(f"policy {name!r}: RL checkpoints need the 'rl' extra ({exc})") from None
    return load_policy(name, env)


def action_level(name: str) -> str:
    """The action level a named policy acts at: ``"force"`` for the reference controllers here (they
    act at either level), a checkpoint's own level (its meta.json) otherwise."""
    if name in REFERENCE:
        return "force"
    try:
        from baselines.policy import checkpoint_meta
    except ImportError:  # pragma: no cover - baselines needs the rl extra
        return "force"
    return checkpoint_meta(name).get("action_type", "force")
