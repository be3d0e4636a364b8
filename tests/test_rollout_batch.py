"""Batched rollouts give the episodes of one-at-a-time rollouts, seed for seed, failures included."""

import numpy as np
import pytest

from agents import BioinspiredSMC, ConventionalSMC, ZeroPolicy
from auv_formation_env import parallel_env
from auv_formation_env.envs.rollout import rollout, rollout_batch

ROUGH = {
    "init_pos_noise": 1.0,
    "conditions": {"noise_position": 0.05, "delay_steps": 3, "packet_loss": 0.3, "model_uncertainty": 0.3},
}


def _same(a, b):
    assert a.termination_reason == b.termination_reason
    assert len(a.t) == len(b.t)
    for key in ("t", "eta", "e1", "e1_dot", "formation_error", "tau", "reward"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)


@pytest.mark.parametrize(
    "make, options",
    [
        (BioinspiredSMC, ROUGH),
        (BioinspiredSMC, {"init_pos_noise": 2.0, "action_type": "acceleration"}),
        (lambda env: ConventionalSMC(env, phi=3.0), {"init_pos_noise": 1.0}),
        (ZeroPolicy, {"duration": 2.0}),
    ],
)
def test_batch_equals_one_at_a_time(make, options):
    seeds = [0, 3, 7]
    batch = rollout_batch("paper", make, seeds, max_steps=400, **options)
    env = parallel_env("paper", **options)
    for ep, seed in zip(batch, seeds, strict=True):
        _same(ep, rollout(env, make(env), seed=seed, max_steps=400))


def test_a_failed_fleet_stops_the_others_go_on():
    """The conventional SMC (phi = 1) on rate-limited actuators (6000 N/s) loses the fleet at different
    times for different seeds and survives one: each batched episode ends where its own run ends."""
    # (on version 2, where these seeds end at four different steps; version 3 ends two of them together)
    options = {"conditions": {"rate_limit": 6000.0}, "init_pos_noise": 1.0, "env_version": 2}
    make = lambda env: ConventionalSMC(env, phi=1.0)  # noqa: E731
    seeds = [0, 1, 2, 3]
    batch = rollout_batch("paper", make, seeds, **options)
    env = parallel_env("paper", **options)
    singles = [rollout(env, make(env), seed=s) for s in seeds]
    reasons = [ep.termination_reason for ep in singles]
    assert None in reasons and "pitch_singularity" in reasons  # failures and a survivor in one batch
    assert len({len(ep.t) for ep in singles}) == len(seeds)  # every failure at its own step
    for ep, single in zip(batch, singles, strict=True):
        _same(ep, single)


def test_learned_policy_batches_bit_for_bit():
    pytest.importorskip("safetensors")
    from baselines import load_policy

    make = lambda env: load_policy("pure_acceleration", env)  # noqa: E731
    options = {"init_pos_noise": 1.0, "action_type": "acceleration", "env_version": 1}  # (its recorded version)
    batch = rollout_batch("paper", make, [1, 2], max_steps=300, **options)
    env = parallel_env("paper", **options)
    for ep, seed in zip(batch, (1, 2), strict=True):
        _same(ep, rollout(env, make(env), seed=seed, max_steps=300))


def test_residual_policy_batches_bit_for_bit():
    pytest.importorskip("safetensors")
    from baselines import load_policy

    make = lambda env: load_policy("residual", env)  # noqa: E731
    batch = rollout_batch("paper", make, [1, 2], max_steps=300, init_pos_noise=1.0, env_version=0)
    env = parallel_env("paper", init_pos_noise=1.0, env_version=0)
    for ep, seed in zip(batch, (1, 2), strict=True):
        _same(ep, rollout(env, make(env), seed=seed, max_steps=300))


class _CommandEcho:
    """A row-wise policy that reads its observed last command (the observation's final values): the
    batched rollout must hand it the command as the ParallelEnv does."""

    def __init__(self, env) -> None:
        self.dim = env.unwrapped.task.action_dim

    def act(self, obs):
        return np.clip(0.9 - 0.5 * obs[..., -self.dim :] + 0.05 * np.sin(obs[..., : self.dim]), -1, 1)

    def __call__(self, observations):
        return {a: self.act(o[None])[0].astype(np.float32) for a, o in observations.items()}


def test_observed_command_and_thrusters_batch_bit_for_bit():
    options = {"action_type": "thrusters", "action_mode": "filter", "action_tau": 0.1, "dt": 0.05, "substeps": 5}
    batch = rollout_batch("square4_bluerov2_lawnmower", _CommandEcho, [0, 5], max_steps=60, **options)
    env = parallel_env("square4_bluerov2_lawnmower", **options)
    for ep, seed in zip(batch, (0, 5), strict=True):
        single = rollout(env, _CommandEcho(env), seed=seed, max_steps=60)
        _same(ep, single)
        for key in ("saturated", "thrust", "tau_achieved"):  # the thrusters' record too
            np.testing.assert_array_equal(getattr(ep, key), getattr(single, key), err_msg=key)
        assert ep.thrust.shape == (60, 4, 8) and np.abs(ep.thrust).max() > 1.0


def test_thrust_metrics_follow_their_definitions():
    from auv_formation_env.metrics import episode_metrics

    env = parallel_env("square4_bluerov2_lawnmower", duration=4.0)  # the force allocated to the thrusters
    ep = rollout(env, BioinspiredSMC(env), seed=0)
    assert ep.termination_reason is None
    m = episode_metrics(ep, t0=2.0)
    w = ep.t >= 2.0 - 1e-9
    span = ep.t[w][-1] - ep.t[w][0]
    thrust_tv = np.abs(np.diff(ep.thrust[w], axis=0)).sum(axis=0) / span  # [N, M] per thruster
    assert m["thrust_tv"] == pytest.approx(thrust_tv.mean())
    got = np.abs(np.diff(ep.tau_achieved[w][..., :3], axis=0)).sum(axis=(0, 2)) / span
    assert m["achieved_force_tv"] == pytest.approx(got.mean())
    assert m["saturated_share"] == pytest.approx(ep.saturated[w].any(axis=-1).mean())
    # without thrusters the thrust metrics are absent, the saturated share is still there
    plain = episode_metrics(rollout(parallel_env("paper", duration=1.0), ZeroPolicy(parallel_env("paper")), seed=0))
    assert "thrust_tv" not in plain and plain["saturated_share"] == 0.0
