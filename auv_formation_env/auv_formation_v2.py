"""Version 2 in PettingZoo's module convention: ``env()``, ``parallel_env()``, ``raw_env()``. The default
until 0.16, and the version every shipped result was flown on.

Each takes the options of :class:`~auv_formation_env.envs.parallel_env.AUVFormationParallelEnv`;
the reward defaults are version 2's: positive multi-scale tracking kernels (docs/reward.md).
"""

from .envs._versioned import versioned_module

parallel_env, raw_env, env = versioned_module(2)
