"""One SB3 VecEnv over several scenarios: a shared policy trained on many fleets at once.

Each scenario keeps its own batched task (:class:`FormationVecEnv`: its N, graph,
formation and reference); this VecEnv lays their agent rows end to end. The
rows all carry the same features (``body_features`` does not depend on N or on
the graph), so one policy acts on every row. Used to train the generalist
(docs/rl.md): scenarios drawn by :class:`~auv_formation_env.scenarios.sampling.ScenarioDistribution`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces as gym_spaces

from auv_formation_env.envs.sb3_vec_env import FormationVecEnv, InProcessVecEnv


class MixedVecEnv(InProcessVecEnv):
    """Rows of ``parts`` end to end (part k's rows follow part k-1's); every part steps each call."""

    def __init__(self, parts: list[FormationVecEnv]) -> None:
        if not parts:
            raise ValueError("MixedVecEnv: needs at least one FormationVecEnv")
        spaces = {(p.observation_space.shape, p.action_space.shape) for p in parts}
        if len(spaces) != 1:
            raise ValueError(f"MixedVecEnv: the parts' spaces differ ({sorted(spaces)}); give them one obs_transform")
        self.parts = parts
        self.bounds = np.cumsum([0] + [p.num_envs for p in parts])
        self.render_mode = None
        # the parts' bounds may differ (version 3's raw bounds follow each scenario's limits and
        # reference): the space that holds every part's observations
        obs_space = gym_spaces.Box(
            np.min([p.observation_space.low for p in parts], axis=0),
            np.max([p.observation_space.high for p in parts], axis=0),
            dtype=parts[0].observation_space.dtype,
        )
        super().__init__(int(self.bounds[-1]), obs_space, parts[0].action_space)

    def reset(self) -> np.ndarray:
        return np.concatenate([p.reset() for p in self.parts])

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions)
        if a.shape[:1] != (self.num_envs,):
            raise ValueError(f"actions: expected {self.num_envs} rows (one per agent of every part), got {a.shape}")
        for k, p in enumerate(self.parts):
            p.step_async(a[self.bounds[k] : self.bounds[k + 1]])

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        outs = [p.step_wait() for p in self.parts]
        infos: list[dict[str, Any]] = [i for o in outs for i in o[3]]
        return (
            np.concatenate([o[0] for o in outs]),
            np.concatenate([o[1] for o in outs]),
            np.concatenate([o[2] for o in outs]),
            infos,
        )

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Part k gets ``seed + 1000 k`` (each part seeds its fleets ``seed + b``)."""
        for k, p in enumerate(self.parts):
            p._next_seed = None if seed is None else seed + 1000 * k
        return [seed] * self.num_envs

    def close(self) -> None:
        for p in self.parts:
            p.close()
