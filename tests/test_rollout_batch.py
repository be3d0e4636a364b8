"""Batched rollouts give the episodes of one-at-a-time rollouts, seed for seed, failures included."""

import numpy as np
import pytest

from agents import BioinspiredSMC, ConventionalSMC, ZeroPolicy
from auv_formation_env import parallel_env
from auv_formation_env.rollout import rollout, rollout_batch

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
    options = {"conditions": {"rate_limit": 6000.0}, "init_pos_noise": 1.0}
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
    options = {"init_pos_noise": 1.0, "action_type": "acceleration"}
    batch = rollout_batch("paper", make, [1, 2], max_steps=300, **options)
    env = parallel_env("paper", **options)
    for ep, seed in zip(batch, (1, 2), strict=True):
        _same(ep, rollout(env, make(env), seed=seed, max_steps=300))


def test_residual_policy_batches_bit_for_bit():
    pytest.importorskip("safetensors")
    from baselines import load_policy

    make = lambda env: load_policy("residual", env)  # noqa: E731
    batch = rollout_batch("paper", make, [1, 2], max_steps=300, init_pos_noise=1.0)
    env = parallel_env("paper", init_pos_noise=1.0)
    for ep, seed in zip(batch, (1, 2), strict=True):
        _same(ep, rollout(env, make(env), seed=seed, max_steps=300))
