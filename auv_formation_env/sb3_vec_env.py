"""Stable-Baselines3 VecEnv over the batched task: one sub-environment per agent.

``B`` fleets of ``N`` agents give ``B * N`` sub-environments that all share one
policy (parameter sharing), each acting on its own agent's neighbour-local
observation. Fleets auto-reset as a whole; every agent of a finished fleet gets
``terminal_observation`` and ``TimeLimit.truncated`` in its info, as SB3 expects.
Optional hooks:

* ``obs_transform``: features computed from each agent's observation
  (a function of that observation only), with its ``observation_space``;
* ``prior``: a policy with ``act(obs [B, N, D]) -> [B, N, 6]`` and
  ``reset(env_ids)`` whose action is added to ``residual_scale * action``
  (the residual formulation).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .kernel import OBS_BOUND
from .scenario import ScenarioLike
from .task import FormationTask


class FormationVecEnv(VecEnv):
    def __init__(
        self,
        num_fleets: int = 8,
        scenario: ScenarioLike = "paper",
        obs_transform: Callable[[np.ndarray], np.ndarray] | None = None,
        observation_space: spaces.Box | None = None,
        prior: Any = None,
        residual_scale: float = 0.3,
        seed: int | None = None,
        **options: Any,
    ) -> None:
        self.task = FormationTask.build(scenario, num_fleets, autoreset=True, **options)
        self.scenario = self.task.scenario
        self.num_fleets, self.n_agents = num_fleets, self.scenario.n_agents
        if (obs_transform is None) != (observation_space is None):
            raise ValueError("obs_transform and observation_space go together")
        self.obs_transform = obs_transform
        self.render_mode = None
        obs_space = observation_space or spaces.Box(-OBS_BOUND, OBS_BOUND, (self.task.obs_dim,), np.float32)
        super().__init__(num_fleets * self.n_agents, obs_space, spaces.Box(-1.0, 1.0, (6,), np.float32))
        self.prior = prior
        self.residual_scale = float(residual_scale)
        self._actions: np.ndarray | None = None
        self._raw = None
        self._next_seed = seed

    # ------------------------------------------------------------------
    def _out(self, raw: np.ndarray) -> np.ndarray:
        """[fleets, N, D] raw observations -> [fleets * N, F] (one row per agent sub-environment)."""
        x = raw if self.obs_transform is None else self.obs_transform(raw)
        return np.asarray(x, dtype=np.float32).reshape(raw.shape[0] * raw.shape[1], -1)

    def reset(self) -> np.ndarray:
        seeds = getattr(self, "_seeds", None) or []
        if seeds and seeds[0] is not None:
            fleet_seeds = [seeds[b * self.n_agents] for b in range(self.num_fleets)]
        elif self._next_seed is not None:
            fleet_seeds = [self._next_seed + b for b in range(self.num_fleets)]
        else:
            fleet_seeds = None
        self._next_seed = None
        self._seeds = []
        self._raw = self.task.reset(seeds=fleet_seeds)
        if self.prior is not None:
            self.prior.reset()
        return self._out(self._raw)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float).reshape(self.num_fleets, self.n_agents, 6)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        a = self._actions
        if self.prior is not None:
            a = np.clip(self.prior.act(self._raw) + self.residual_scale * np.clip(a, -1, 1), -1.0, 1.0)
        r = self.task.step(a)
        n = self.n_agents
        done_fleet = r.terminated | r.truncated
        dones = np.repeat(done_fleet, n)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if r.final_ids is not None:
            final = self._out(r.final_obs).reshape(len(r.final_ids), n, -1)
            for k, b in enumerate(r.final_ids):
                trunc = bool(r.truncated[b])
                for i in range(n):
                    infos[b * n + i] = {"terminal_observation": final[k, i], "TimeLimit.truncated": trunc}
            if self.prior is not None:
                self.prior.reset(env_ids=r.final_ids)
        self._raw = r.obs
        return self._out(r.obs), r.reward.reshape(-1).astype(np.float32), dones, infos

    # --- VecEnv plumbing (no sub-process envs to reach into) -----------------
    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
