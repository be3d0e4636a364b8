"""Version 3 (the latest and the default) in PettingZoo's module convention: ``env()``, ``parallel_env()``, ``raw_env()``.

Each takes the options of :class:`~auv_formation_env.envs.parallel_env.AUVFormationParallelEnv`. The reward
is version 2's; the raw observation wraps its angles into (-pi, pi] and declares the bounds the
episode's limits guarantee (docs/usage.md), so a normaliser that reads the space can use it.
"""

from .envs._versioned import versioned_module

parallel_env, raw_env, env = versioned_module(3)
