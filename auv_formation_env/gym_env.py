"""Gymnasium views: a centralised single-agent env and a batched vector env.

Both run on :class:`~auv_formation_env.task.FormationTask`, the same code as
the PettingZoo env. The single-agent env concatenates the agents'
neighbour-local observations (``N * D`` values) and actions (``N * 6``) and
returns the mean of the agents' rewards.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from .kernel import OBS_BOUND, TERMINATION_REASONS
from .scenario import ScenarioLike
from .task import FormationTask, reset_start


class AUVFormationEnv(gym.Env):
    """Centralised view of the formation task (``gymnasium.make("AUVFormation-v0")``).

    ## Action Space
    ``Box(-1, 1, (N*6,), float32)``: agent i's normalised force/moment is
    ``action[6i:6i+6]``; ``tau = tau_max * a``.

    ## Observation Space
    ``Box(-1e6, 1e6, (N*D,), float32)``: agent i's neighbour-local observation
    (see :class:`~auv_formation_env.parallel_env.AUVFormationParallelEnv`) is
    ``obs[D*i : D*(i+1)]``.

    ## Rewards
    Mean over agents of the per-agent reward of the PettingZoo env.

    ## Episode End
    As the PettingZoo env; ``info["termination_reason"]`` on termination.

    ## Info
    ``e1``, ``e1_dot``, ``formation_error``, ``tau``: [N, 6] arrays; ``t``.

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(self, scenario: ScenarioLike = "paper", render_mode: str | None = None, **options: Any) -> None:
        from .parallel_env import AUVFormationParallelEnv

        # the PettingZoo env owns rendering and bookkeeping; this view flattens it
        self._penv = AUVFormationParallelEnv(scenario, render_mode=render_mode, **options)
        self.render_mode = render_mode
        self.scenario = self._penv.scenario
        self.task = self._penv.task
        n, d = self.scenario.n_agents, self.task.obs_dim
        self.n_agents = n
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (n * d,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (n * 6,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        # one seeded stream: the task's generator is derived from the env's np_random
        task_seed = int(self.np_random.integers(2**63 - 1)) if seed is not None else None
        obs = self.task.reset(seeds=[task_seed], start=reset_start(options))
        self._penv.agents = list(self._penv.possible_agents)
        return obs[0].reshape(-1), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action contains a non-finite value at index {int(np.argwhere(~np.isfinite(a))[0, 0])}")
        r = self.task.step(a.reshape(1, self.n_agents, 6))
        term, trunc = bool(r.terminated[0]), bool(r.truncated[0])
        info: dict[str, Any] = {
            "e1": r.e1[0],
            "e1_dot": r.e1_dot[0],
            "formation_error": r.formation_error[0],
            "tau": r.tau[0],
            "saturated": r.saturated[0],
            "t": float(r.t[0]),
        }
        if term:
            info["termination_reason"] = TERMINATION_REASONS[int(r.code[0])]
        if self.render_mode is not None:
            self._penv._trail.append(self.task.sim.eta[0, :, :3].copy())
            if self.render_mode == "human":
                self._penv.render()
        return r.obs[0].reshape(-1), float(r.reward[0].mean()), term, trunc, info

    def render(self) -> np.ndarray | None:
        return self._penv.render()

    def close(self) -> None:
        self._penv.close()


class AUVFormationVectorEnv(VectorEnv):
    """``B`` centralised envs stepped in one call (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``).

    Sub-environment ``b`` behaves exactly like ``AUVFormationEnv`` reset with
    seed ``seed + b``. Autoreset is same-step: when an episode ends, the
    returned observation is the first of the next episode and the last one is in
    ``infos["final_obs"]`` (masked by ``infos["_final_obs"]``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, scenario: ScenarioLike = "paper", **options: Any) -> None:
        self.task = FormationTask.build(scenario, num_envs, autoreset=True, **options)
        self.scenario = self.task.scenario
        self.num_envs = num_envs
        n, d = self.scenario.n_agents, self.task.obs_dim
        self.n_agents = n
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (n * d,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (n * 6,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        B = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * B
        elif isinstance(seed, int):
            seeds = [seed + b for b in range(B)]
        else:
            seeds = list(seed)
        # match AUVFormationEnv: its task seed is drawn from np_random(seed)
        task_seeds = [None if s is None else int(gym.utils.seeding.np_random(s)[0].integers(2**63 - 1)) for s in seeds]
        obs = self.task.reset(seeds=task_seeds, start=reset_start(options))
        return obs.reshape(B, -1), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        B = self.num_envs
        a = np.asarray(actions, dtype=float)
        if a.shape != (B, self.n_agents * 6):
            raise ValueError(f"actions must have shape {(B, self.n_agents * 6)}, got {a.shape}")
        r = self.task.step(a.reshape(B, self.n_agents, 6))
        infos: dict[str, Any] = {"formation_error": r.formation_error, "t": r.t}
        if r.final_ids is not None:
            final = np.zeros((B, self.n_agents * self.task.obs_dim), dtype=np.float32)
            final[r.final_ids] = r.final_obs.reshape(len(r.final_ids), -1)
            mask = np.zeros(B, dtype=bool)
            mask[r.final_ids] = True
            infos["final_obs"], infos["_final_obs"] = final, mask
        return r.obs.reshape(B, -1), r.reward.mean(axis=1), r.terminated, r.truncated, infos
