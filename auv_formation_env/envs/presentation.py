"""How the front ends hand each agent its observation: the observation type, then the agent's own columns.

:class:`FormationTask` keeps the raw observation, each agent's command and its error memory; this is
what turns them into what an agent receives (:meth:`Presentation.present`), the same on every front end.
"""

from __future__ import annotations

import numpy as np

from .observation import BODY_DIM, MEMORY_DIM, body_features, memory_features


class Presentation:
    """The presentation half of :class:`~auv_formation_env.envs.task.FormationTask` (its ``observation_type``,
    ``observe_action``, ``error_memory``, ``action_dim`` and ``obs_dim``)."""

    observation_type: str
    observe_action: bool
    error_memory: float
    action_dim: int
    obs_dim: int

    def present(
        self, raw: np.ndarray, command: np.ndarray | None = None, memory: np.ndarray | None = None
    ) -> np.ndarray:
        """Raw observations [..., N, D] as the agents receive them (``observation_type``); with
        ``observe_action``, each agent's own last command (``command`` [..., N, action_dim], the rows of
        :attr:`command` that go with ``raw``) follows; with ``error_memory``, the features of each agent's
        error memory (``memory`` [..., N, 6], the rows of :attr:`memory` that go with ``raw``)."""
        x = raw if self.observation_type == "raw" else body_features(raw)
        if not self.observe_action and not self.error_memory:
            return x
        return np.concatenate([x, *self.own_columns(raw, command, memory)], axis=-1)

    def own_columns(self, raw: np.ndarray, command: np.ndarray | None, memory: np.ndarray | None) -> list[np.ndarray]:
        """What :meth:`present` appends to the observations ``raw`` [..., N, D] (float32): the commands with
        ``observe_action``, the error memory's features with ``error_memory`` (empty with neither)."""
        rows = raw.shape[:-1]
        parts = []
        if self.observe_action:
            if command is None or command.shape != rows + (self.action_dim,):
                raise ValueError(f"present: observe_action needs the commands of these observations {rows}")
            parts.append(command.astype(np.float32))
        if self.error_memory:
            if memory is None or memory.shape != rows + (MEMORY_DIM,):
                raise ValueError(f"present: error_memory needs the memories of these observations {rows}")
            parts.append(memory_features(raw, memory))
        return parts

    @property
    def agent_obs_dim(self) -> int:
        """Width of one agent's observation as the front ends hand it out (``observation_type``, then the
        last command with ``observe_action``, then the error memory's features with ``error_memory``)."""
        width = self.obs_dim if self.observation_type == "raw" else BODY_DIM
        return width + (self.action_dim if self.observe_action else 0) + (MEMORY_DIM if self.error_memory else 0)
