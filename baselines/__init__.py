"""RL baselines (stable-baselines3) for the formation task, behind the reference-policy interface."""

# the runtime of the learned policies lives in agents (numpy only); re-exported for published snippets
from agents.actor import CheckpointError
from agents.policy import ALGOS, CHECKPOINTS, LearnedPolicy, load_policy
from agents.registry import policy_env

__all__ = ["ALGOS", "CHECKPOINTS", "CheckpointError", "LearnedPolicy", "load_policy", "policy_env"]
