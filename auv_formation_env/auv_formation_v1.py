"""Version 1 in PettingZoo's module convention: ``env()``, ``parallel_env()``, ``raw_env()``.

Each takes the options of :class:`~auv_formation_env.envs.parallel_env.AUVFormationParallelEnv`;
the reward defaults are version 1's (docs/reward.md).
"""

from .envs._versioned import versioned_module

parallel_env, raw_env, env = versioned_module(1)
