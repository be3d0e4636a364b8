"""Run a policy on the PettingZoo env and record what metrics need."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Episode:
    """Recorded episode; arrays are [T, N, 6] (time after each step in ``t``)."""

    t: np.ndarray
    eta: np.ndarray
    e1: np.ndarray
    e1_dot: np.ndarray
    formation_error: np.ndarray
    tau: np.ndarray
    reward: np.ndarray  # [T, N]
    dt: float
    tau_max: float
    termination_reason: str | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def episode_return(self) -> float:
        """Sum over steps of the mean reward over agents."""
        return float(self.reward.mean(axis=1).sum())

    def save(self, path: str) -> None:
        np.savez_compressed(path, **{k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)})


def rollout(
    env: Any,
    policy: Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]],
    seed: int | None = None,
    max_steps: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Episode:
    """Run ``policy`` (obs dict -> action dict) on a ParallelEnv from ``reset(seed)`` to the episode end."""
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    base = env.unwrapped
    limit = max_steps or base.scenario.max_steps
    rec: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "eta", "e1", "e1_dot", "formation_error", "tau", "reward")}
    reason = None
    eta0 = base.task.sim.eta[0].copy()
    for k in range(limit):
        actions = policy(obs)
        obs, rew, term, trunc, infos = env.step(actions)
        agents = list(infos)
        rec["t"].append(np.float64(infos[agents[0]]["t"]))
        rec["eta"].append(base.task.sim.eta[0].copy())
        for key in ("e1", "e1_dot", "formation_error", "tau"):
            rec[key].append(np.stack([infos[a][key] for a in agents]))
        rec["reward"].append(np.array([rew[a] for a in agents]))
        if progress is not None:
            progress(k + 1, limit)
        if any(term.values()) or any(trunc.values()):
            reason = infos[agents[0]].get("termination_reason")
            break
    arr = {k: np.asarray(v) for k, v in rec.items()}
    return Episode(
        t=arr["t"],
        eta=np.concatenate([eta0[None], arr["eta"]]),
        e1=arr["e1"],
        e1_dot=arr["e1_dot"],
        formation_error=arr["formation_error"],
        tau=arr["tau"],
        reward=arr["reward"],
        dt=float(base.scenario.dt),
        tau_max=float(base.scenario.tau_max),
        termination_reason=reason,
    )
