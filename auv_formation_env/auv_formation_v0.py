"""Version 0 in PettingZoo's module convention: ``env()``, ``parallel_env()``, ``raw_env()``.

Version 0 is the first release's reward (consensus errors only, no clip,
termination penalty 100), kept so that published results stay reproducible.
"""

from .envs._versioned import versioned_module

parallel_env, raw_env, env = versioned_module(0)
