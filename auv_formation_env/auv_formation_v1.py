"""Version 1 of the environment in PettingZoo's module convention (``env()``, ``parallel_env()``, ``raw_env()``).

``from auv_formation_env import auv_formation_v1``; every function takes the
options of :class:`~auv_formation_env.parallel_env.AUVFormationParallelEnv`.
The version fixes the defaults of that release (the reward; see the class's
Version History), so published results stay reproducible.
"""

from __future__ import annotations

from ._versioned import versioned_module

parallel_env, raw_env, env = versioned_module(1)

__all__ = ["env", "parallel_env", "raw_env"]
