"""Info keys and types the clients rely on (every step and reset alike). Runs where the library is installed (the dev extra installs it, so CI runs it)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import auv_formation_env  # noqa: F401  (registers the gym ids)
from auv_formation_env import parallel_env

SHORT = {"duration": 0.5}  # 50-step episodes: episode ends inside the few hundred steps of a test


def test_every_step_and_reset_carries_the_same_info_keys_and_types():
    env = gym.make("AUVFormation-v2", **SHORT)
    _, info = env.reset(seed=0)
    want = {k: type(v) for k, v in info.items()}
    assert "termination_code" in want and info["termination_code"] == 0
    for _ in range(60):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        assert {k: type(v) for k, v in info.items()} == want
        if term or trunc:
            env.reset()
    penv = parallel_env("paper", **SHORT)
    _, infos = penv.reset(seed=0)
    keys = {k: type(v) for k, v in infos["auv_0"].items()}
    _, _, _, _, infos = penv.step({a: np.zeros(6, np.float32) for a in penv.agents})
    assert {k: type(v) for k, v in infos["auv_0"].items()} == keys
