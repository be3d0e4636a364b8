"""Everything that acts, with numpy only: the paper's conventional SMC and bioinspired (shunting-model)
SMC, and the runtime of the learned policies (the pickle-free actor, the memory policy, ``load_policy``).

All act from the PettingZoo env's neighbour-local observations only::

    from agents import BioinspiredSMC, load_policy
    policy = BioinspiredSMC(env)          # or load_policy("residual", env)
    policy.reset()
    actions = policy(observations)

Training them (torch, stable-baselines3) is :mod:`baselines`'s; the studies are :mod:`studies`'.
"""

from .actor import CheckpointError
from .policy import LearnedPolicy, load_policy
from .registry import action_level, make_policy, policy_env
from .smc import BioinspiredSMC, ConventionalSMC, ZeroPolicy, shunting_update

__all__ = [
    "BioinspiredSMC",
    "CheckpointError",
    "ConventionalSMC",
    "LearnedPolicy",
    "ZeroPolicy",
    "action_level",
    "load_policy",
    "policy_env",
    "make_policy",
    "shunting_update",
]
