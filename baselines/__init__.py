"""RL baselines (stable-baselines3) for the formation task, behind the reference-policy interface."""

from .actor import CheckpointError
from .policy import ALGOS, CHECKPOINTS, LearnedPolicy, load_policy

__all__ = ["ALGOS", "CHECKPOINTS", "CheckpointError", "LearnedPolicy", "load_policy"]
