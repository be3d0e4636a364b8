"""Third-party RL libraries, used as their users write them (each test runs where its library is installed;
the dev extra installs TorchRL, Tianshou and SuperSuit together, so CI runs them).

What broke before: TorchRL's ``GymEnv`` passes ``frameskip`` and drops it only when the error has Python's
own wording; Tianshou's buffer refused infos whose keys came and went; TorchRL turns only numbers into
tensors, so every info value is numeric and present at every step and at reset."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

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


def test_tianshou_ppo_trains_a_few_hundred_steps():
    pytest.importorskip("tianshou")
    import torch
    from tianshou.algorithm import PPO
    from tianshou.algorithm.modelfree.reinforce import ProbabilisticActorPolicy
    from tianshou.algorithm.optim import AdamOptimizerFactory
    from tianshou.data import Collector, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv
    from tianshou.trainer import OnPolicyTrainerParams
    from tianshou.utils.net.common import Net
    from tianshou.utils.net.continuous import ContinuousActorProbabilistic, ContinuousCritic

    torch.set_num_threads(1)
    make = lambda: gym.make("AUVFormation-v2", observation_type="body", **SHORT)  # noqa: E731
    train_envs, test_envs = DummyVectorEnv([make, make]), DummyVectorEnv([make])
    env = make()
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    actor = ContinuousActorProbabilistic(
        preprocess_net=Net(state_shape=obs_dim, hidden_sizes=(32,)), action_shape=act_dim, unbounded=True
    )
    critic = ContinuousCritic(preprocess_net=Net(state_shape=obs_dim, hidden_sizes=(32,)))

    def dist(loc_scale):  # noqa: ANN001, ANN202
        loc, scale = loc_scale
        return torch.distributions.Independent(torch.distributions.Normal(loc, scale), 1)

    policy = ProbabilisticActorPolicy(actor=actor, dist_fn=dist, action_space=env.action_space)
    algo = PPO(policy=policy, critic=critic, optim=AdamOptimizerFactory(lr=3e-4))
    train_collector = Collector(algo, train_envs, VectorReplayBuffer(400, len(train_envs)))
    test_collector = Collector(algo, test_envs)
    result = algo.run_training(
        OnPolicyTrainerParams(
            training_collector=train_collector,
            test_collector=test_collector,
            max_epochs=1,
            epoch_num_steps=300,
            collection_step_num_env_steps=100,
            update_step_num_repetitions=1,
            test_step_num_episodes=1,
            batch_size=50,
            show_progress=False,
            verbose=False,
        )
    )
    assert result.timing.total_time > 0 and np.isfinite(result.best_reward)


def test_supersuit_normalize_obs_and_vector_wrappers():
    supersuit = pytest.importorskip("supersuit")
    env = supersuit.normalize_obs_v0(parallel_env("paper", observation_type="body", **SHORT))
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        obs, *_ = env.step({a: np.zeros(6, np.float32) for a in env.agents})
    o = np.stack(list(obs.values()))
    assert o.min() >= 0 and o.max() <= 1 and np.ptp(o) > 0.2  # informative, not 0.5 everywhere
    vec = supersuit.pettingzoo_env_to_vec_env_v1(parallel_env("paper", **SHORT))
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (4, 83)
