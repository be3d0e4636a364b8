"""Reference policies: the paper's conventional SMC and bioinspired (shunting-model) SMC.

Both act from the PettingZoo env's neighbour-local observations only::

    from agents import BioinspiredSMC
    policy = BioinspiredSMC(env)
    policy.reset()
    actions = policy(observations)
"""

from .registry import action_level, make_policy
from .smc import BioinspiredSMC, ConventionalSMC, ZeroPolicy, shunting_update

__all__ = ["BioinspiredSMC", "ConventionalSMC", "ZeroPolicy", "action_level", "make_policy", "shunting_update"]
