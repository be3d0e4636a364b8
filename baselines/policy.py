"""Learned policies behind the reference policies' interface (``reset()``, ``policy(obs) -> actions``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .features import FEATURE_VERSION, body_features

CHECKPOINTS = Path(__file__).parent / "checkpoints"
#: the shipped checkpoints the comparison shows by default
ALGOS = ("pure_acceleration", "pure_force", "ppo", "sac", "residual")


class LearnedPolicy:
    """An SB3 model acting on each agent's features; with ``prior``, a residual on that controller.

    ``action_type`` and ``feature_version`` are what the model was trained with: an env at
    another action level, or features of another version, would give actions that mean
    something else, so both are checked against the env here.
    """

    def __init__(
        self,
        model: Any,
        env: Any,
        prior: Any = None,
        residual_scale: float = 0.0,
        name: str = "rl",
        action_type: str = "force",
        feature_version: int = FEATURE_VERSION,
    ) -> None:
        self.model = model
        self.prior = prior
        self.residual_scale = float(residual_scale)
        self.name = name
        base = getattr(env, "unwrapped", env)
        self.agents = list(base.possible_agents)
        env_level = getattr(getattr(base, "task", None), "action_type", "force")
        if env_level != action_type:
            raise ValueError(
                f"policy {name!r} was trained at the {action_type!r} action level; this env has "
                f"action_type={env_level!r} (build it with action_type={action_type!r})"
            )
        if feature_version != FEATURE_VERSION:
            raise ValueError(
                f"policy {name!r} was trained on feature version {feature_version}; this package computes "
                f"version {FEATURE_VERSION} (use the package release it was trained with)"
            )

    def reset(self) -> None:
        if self.prior is not None:
            self.prior.reset()

    def _rl(self, obs: np.ndarray) -> np.ndarray:
        flat = body_features(obs.reshape(-1, obs.shape[-1]))
        a, _ = self.model.predict(flat, deterministic=True)
        return np.clip(np.asarray(a, dtype=float).reshape(obs.shape[:-1] + (6,)), -1.0, 1.0)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Batched form: obs [B, N, D] -> actions [B, N, 6] (each row from its own observation)."""
        obs = np.asarray(obs)
        a = self._rl(obs)
        if self.prior is not None:
            a = np.clip(self.prior.act(obs) + self.residual_scale * a, -1.0, 1.0)
        return a

    def __call__(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        names = list(observations)
        a = self._rl(np.stack([observations[n] for n in names]))
        if self.prior is not None:
            prior = self.prior(observations)
            a = np.clip(np.stack([prior[n] for n in names]) + self.residual_scale * a, -1.0, 1.0)
        return {n: a[k].astype(np.float32) for k, n in enumerate(names)}


def checkpoint_path(name: str) -> Path:
    """A checkpoint name or path -> its folder or .zip (a multi-seed folder -> its selected seed)."""
    path = CHECKPOINTS / name if (CHECKPOINTS / name).is_dir() else Path(name)
    if (path / "selected.json").exists():
        path = path / json.loads((path / "selected.json").read_text())["seed_folder"]
    return path


def checkpoint_meta(name: str) -> dict[str, Any]:
    """The meta.json of a checkpoint (``{}`` if there is none)."""
    path = checkpoint_path(name)
    meta = (path.parent if path.suffix == ".zip" else path) / "meta.json"
    return json.loads(meta.read_text()) if meta.exists() else {}


def load_policy(name: str, env: Any, device: str = "cpu") -> LearnedPolicy:
    """Load a shipped checkpoint by name (``pure_acceleration``, ``pure_force``, ``ppo``, ``sac``,
    ``residual``, ``residual_robust``) or a path to a checkpoint folder or .zip.

    The folder holds ``best_model.zip`` and ``meta.json`` (algorithm, action level, feature
    version, residual settings). A multi-seed folder (``seed_0``, ``seed_1``, ...) names the seed it
    ships in ``selected.json`` (written by ``python -m baselines.report``: the seed with the median
    held-out error, a representative run rather than the best one).
    """
    from stable_baselines3 import PPO, SAC

    path = checkpoint_path(name)
    folder = path.parent if path.suffix == ".zip" else path
    zip_path = path if path.suffix == ".zip" else folder / "best_model.zip"
    meta_path = folder / "meta.json"
    if not zip_path.exists():
        known = sorted(p.name for p in CHECKPOINTS.iterdir() if p.is_dir()) if CHECKPOINTS.exists() else []
        raise FileNotFoundError(f"no checkpoint at {zip_path}; shipped checkpoints: {known}")
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"algo": "ppo"}
    cls = {"ppo": PPO, "sac": SAC}[meta.get("algo", "ppo")]
    model = cls.load(str(zip_path), device=device)
    prior = None
    if meta.get("residual"):
        from agents import BioinspiredSMC

        prior = BioinspiredSMC(env)
    return LearnedPolicy(
        model,
        env,
        prior=prior,
        residual_scale=meta.get("residual_scale", 0.0),
        name=meta.get("name", name),
        action_type=meta.get("action_type", "force"),
        feature_version=meta.get("feature_version", 1),
    )
