"""TorchRL as its users write it: GymEnv (single, serial, num_envs) and PettingZooWrapper pass check_env_specs. Runs where the library is installed (the dev extra installs it, so CI runs it)."""

from __future__ import annotations

import pytest

import auv_formation_env  # noqa: F401  (registers the gym ids)
from auv_formation_env import parallel_env

SHORT = {"duration": 0.5}  # 50-step episodes: episode ends inside the few hundred steps of a test


def test_torchrl_gymenv_serial_and_parallel_pass_check_env_specs():
    pytest.importorskip("torchrl")
    import torch
    from torchrl.envs import GymEnv, SerialEnv
    from torchrl.envs.utils import check_env_specs

    torch.set_num_threads(1)
    env = GymEnv("AUVFormation-v2")  # TorchRL passes frameskip; it retries without on Python's wording
    check_env_specs(env)
    td = env.rollout(60)
    assert td["next", "reward"].shape == (60, 1) and torch.isfinite(td["next", "observation"]).all()
    check_env_specs(SerialEnv(2, lambda: GymEnv("AUVFormation-v2", **SHORT)))
    # num_envs: Gymnasium's AsyncVectorEnv in spawned subprocesses, which import nothing of this package
    # unless the id names the module (Gymnasium's "module:id" form) or the main script imports it
    check_env_specs(GymEnv("auv_formation_env:AUVFormation-v2", num_envs=2))


def test_torchrl_pettingzoo_wrapper_passes_check_env_specs():
    pytest.importorskip("torchrl")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(parallel_env("paper", observation_type="body", **SHORT), use_mask=False)
    check_env_specs(env)
    td = env.rollout(20)
    assert td["next", "auv", "observation"].shape == (20, 4, 33)  # TorchRL groups auv_0..3 as "auv"
