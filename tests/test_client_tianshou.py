"""Tianshou as its users write it: the PPO trainer for a few hundred steps. Runs where the library is installed (the dev extra installs it, so CI runs it)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_formation_env  # noqa: F401  (registers the gym ids)

SHORT = {"duration": 0.5}  # 50-step episodes: episode ends inside the few hundred steps of a test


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
