"""The policy factory by name: the reference controllers (:data:`agents.smc.REFERENCE`), and every other name
as a learned checkpoint (:func:`agents.policy.load_policy`)."""

from __future__ import annotations

from typing import Any

from .smc import REFERENCE


def make_policy(name: str, env: Any) -> Any:
    """A policy by name: bioinspired, smc (phi = 1), smc_phi3, zero, or an RL checkpoint (``baselines.load_policy``)."""
    if name in REFERENCE:
        return REFERENCE[name](env)
    from .policy import load_policy  # (numpy and safetensors only)

    return load_policy(name, env)


def action_level(name: str) -> str:
    """The action level a named policy acts at: ``"force"`` for the reference controllers here (they
    act at either level), a checkpoint's own level (its meta.json) otherwise."""
    if name in REFERENCE:
        return "force"
    from .policy import checkpoint_meta

    return checkpoint_meta(name).get("action_type", "force")
