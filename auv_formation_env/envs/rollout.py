"""Run a policy on the PettingZoo env and record what metrics need."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .kernel import termination_reason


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
    #: [T, N, A] where the action saturated (``infos["saturated"]``: beyond [-1, 1], or a DOF the
    #: thrusters could not give)
    saturated: np.ndarray | None = None
    #: vehicles with thrusters: [T, N, 6] the generalized force the thrust gave, [T, N, M] each thrust [N]
    tau_achieved: np.ndarray | None = None
    thrust: np.ndarray | None = None
    #: [T, N, A] the action the policy gave (float32, before the env's clipping, rate limit or filter):
    #: a learned policy's raw output, whose smoothness a filter in the env would hide
    action: np.ndarray | None = None

    @property
    def episode_return(self) -> float:
        """Sum over steps of the mean reward over agents."""
        return float(self.reward.mean(axis=1).sum())

    def save(self, path: str) -> None:
        np.savez_compressed(path, **{k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)})


def _recorded(task: Any) -> tuple[str, ...]:
    """The per-step arrays an episode records of ``task`` (the thrust and what it gave, with thrusters)."""
    return ("e1", "e1_dot", "formation_error", "tau", "saturated") + (
        ("tau_achieved", "thrust") if task.n_thrusters else ()
    )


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
    keys = _recorded(base.task)
    rec: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "eta", "reward", "action", *keys)}
    reason = None
    eta0 = base.task.sim.eta[0].copy()
    for k in range(limit):
        actions = policy(obs)
        obs, rew, term, trunc, infos = env.step(actions)
        agents = list(infos)
        rec["action"].append(np.stack([np.asarray(actions[a], dtype=np.float32) for a in agents]))
        rec["t"].append(np.float64(infos[agents[0]]["t"]))
        rec["eta"].append(base.task.sim.eta[0].copy())
        for key in keys:
            rec[key].append(np.stack([infos[a][key] for a in agents]))
        rec["reward"].append(np.array([rew[a] for a in agents]))
        if progress is not None:
            progress(k + 1, limit)
        if any(term.values()) or any(trunc.values()):
            reason = termination_reason(infos[agents[0]]["termination_code"])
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
        saturated=arr["saturated"],
        tau_achieved=arr.get("tau_achieved"),
        thrust=arr.get("thrust"),
        action=arr["action"],
    )


def rollout_batch(
    scenario: Any,
    make_policy: Callable[[Any], Any],
    seeds: list[int],
    max_steps: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    **options: Any,
) -> list[Episode]:
    """One episode per seed, all fleets in one batched task: the same episodes as :func:`rollout` per seed.

    ``make_policy(env)`` builds the policy from a one-fleet ParallelEnv of the same scenario and
    options (its interface: agents, nominal model, action level); the policy must have the batched
    ``act(obs [B, N, D]) -> [B, N, 6]`` (each row from its own observation and state) and, if it keeps
    state, ``reset()``. Fleet b is seeded ``seeds[b]``, with its own generator, so its episode is the
    one ``rollout(env, policy, seed=seeds[b])`` gives, bit for bit, provided the policy's batched action
    of a row does not depend on the other rows (the reference controllers; the learned policies, whose
    actor evaluates row by row). A fleet that ends stops being recorded; the others go on.
    """
    from .kernel import TERMINATION_REASONS
    from .parallel_env import parallel_env
    from .task import FormationTask

    seeds = list(seeds)
    if not seeds:
        return []
    env = parallel_env(scenario, **options)
    policy = make_policy(env)
    task = FormationTask.build(env.scenario, len(seeds), autoreset=False, **options)
    obs = task.reset(seeds=seeds)
    if hasattr(policy, "reset"):
        policy.reset()
    B = len(seeds)
    limit = max_steps or env.scenario.max_steps
    eta0 = task.sim.eta.copy()
    keys = _recorded(task)
    rec: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "eta", "reward", "action", *keys)}
    length = np.full(B, limit)
    reasons: list[str | None] = [None] * B
    alive = np.ones(B, dtype=bool)
    for k in range(limit):
        # float32 actions, as the ParallelEnv's action space hands them to the task
        # (with observe_action each agent's last command follows its observation, as the ParallelEnv gives it)
        seen = task.present(obs, task.command, task.memory) if task.observe_action or task.error_memory else obs
        action = np.asarray(policy.act(seen), dtype=np.float32)
        r = task.step(action)
        rec["action"].append(action.copy())
        obs = r.obs
        rec["t"].append(r.t.copy())
        rec["eta"].append(task.sim.eta.copy())
        rec["reward"].append(r.reward.copy())
        for key in keys:
            rec[key].append(getattr(r, key).copy())
        ended = alive & (r.terminated | r.truncated)
        for b in np.flatnonzero(ended):
            length[b] = k + 1
            if r.terminated[b]:
                reasons[b] = TERMINATION_REASONS[int(r.termination_code[b])]
        alive &= ~ended
        if progress is not None:
            progress(k + 1, limit)
        if not alive.any():
            break
    arr = {key: np.asarray(v) for key, v in rec.items()}
    return [
        Episode(
            t=arr["t"][: length[b], b],
            eta=np.concatenate([eta0[b][None], arr["eta"][: length[b], b]]),
            e1=arr["e1"][: length[b], b],
            e1_dot=arr["e1_dot"][: length[b], b],
            formation_error=arr["formation_error"][: length[b], b],
            tau=arr["tau"][: length[b], b],
            reward=arr["reward"][: length[b], b],
            dt=float(env.scenario.dt),
            tau_max=float(env.scenario.tau_max),
            termination_reason=reasons[b],
            saturated=arr["saturated"][: length[b], b],
            tau_achieved=arr["tau_achieved"][: length[b], b] if "tau_achieved" in arr else None,
            thrust=arr["thrust"][: length[b], b] if "thrust" in arr else None,
            action=arr["action"][: length[b], b],
        )
        for b in range(B)
    ]
