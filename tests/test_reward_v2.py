"""The version-2 reward and the task ladder: bounded, no plateau, surviving beats dying; the rungs build."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import auv_formation_env
from auv_formation_env import (
    LADDER,
    LADDER_NAMES,
    RewardWeights,
    SinusoidalDisturbance,
    StraightLine,
    auv_formation_v1,
    auv_formation_v2,
    make_scenario,
    parallel_env,
    rung,
)
from auv_formation_env.envs.kernel import TRACK_POS_SCALES


def _one_step_reward(d: float, version: int, **weights: float) -> float:
    """One pinned vehicle at rest, d metres from a slot at rest, zero action: its first reward."""
    sc = make_scenario("ladder1_single_line").replace(
        trajectory=StraightLine(start=(0.0, 0.0, 10.0), velocity=(0.0, 0.0, 0.0)),
        init_pos_noise=0.0, init_att_noise=0.0, disturbance=SinusoidalDisturbance.none(),
        initial_eta=np.array([[d, 0.0, 10.0, 0.0, 0.0, 0.0]]),
    )  # fmt: skip
    rw = dataclasses.replace(RewardWeights.for_version(version), **weights)
    env = parallel_env(sc, env_version=version, reward_weights=rw)
    env.reset(seed=0)
    _, rew, *_ = env.step({"auv_0": np.zeros(6, np.float32)})
    return float(rew["auv_0"])


def test_v2_is_the_default_and_v1_stays():
    assert parallel_env().task.reward_weights == RewardWeights.v2()
    assert auv_formation_v2.parallel_env().task.env_version == 2
    assert auv_formation_v1.parallel_env().task.reward_weights == RewardWeights()  # the v1 defaults, untouched


def test_v2_has_a_slope_at_every_distance_from_a_centimetre_to_a_hundred_metres():
    """No plateau: every doubling of the distance costs at least 0.03 per step (the v1 clip is flat beyond 6 m)."""
    distances = np.geomspace(0.01, 100.0, 14)
    r2 = np.array([_one_step_reward(d, 2) for d in distances])
    assert np.all(np.diff(r2) < 0)
    for d in distances:
        assert _one_step_reward(d, 2) - _one_step_reward(2 * d, 2) > 0.03, d
    r1 = np.array([_one_step_reward(d, 1) for d in (10.0, 20.0, 40.0, 80.0)])
    assert np.ptp(r1) == 0.0  # version 1: the plateau this version removes


def test_v2_kernel_value_on_the_slot_and_far_away():
    # the position kernel alone (every other weight 0): 1 on the slot (to the step's drift), -> 0 far away
    only_pos = {"track_att": 0.0, "track_vel": 0.0, "alive": 0.0, "effort": 0.0, "smooth": 0.0}
    assert _one_step_reward(0.0, 2, **only_pos) == pytest.approx(1.0, abs=1e-3)
    far = 1e3
    expected = np.mean([np.exp(-far / s) for s in TRACK_POS_SCALES])
    assert _one_step_reward(far, 2, **only_pos) == pytest.approx(expected, rel=1e-3)


def test_v2_rewards_lie_in_their_bounds_and_surviving_beats_dying():
    w = RewardWeights.v2()
    low, high = w.bounds()
    assert w.never_negative() and low == pytest.approx(0.0) and high == pytest.approx(1.72)
    # random actions at the force level flip vehicles: every step in the bounds, the terminal one below them
    env = parallel_env("paper", duration=20.0)
    rng = np.random.default_rng(0)
    for seed in range(3):
        env.reset(seed=seed)
        while env.agents:
            _, rew, term, *_ = env.step({a: rng.uniform(-1, 1, 6).astype(np.float32) for a in env.agents})
            r = np.array(list(rew.values()))
            if any(term.values()):
                assert np.all(r <= high - w.termination_penalty)
            else:
                assert np.all((r >= low - 1e-12) & (r <= high + 1e-12))
    # a version-1 style weight set is not guaranteed: the bounds say so
    assert not RewardWeights.v1().never_negative()
    assert not dataclasses.replace(w, alive=0.0).never_negative()


def test_the_ladder_is_ordered_registered_and_builds():
    assert LADDER_NAMES == (
        "single_line", "single_paper", "square_line", "paper", "paper_rough_sea", "bluerov2_lawnmower",
        "bluerov2_helix",
    )  # fmt: skip
    assert [r.name for r in auv_formation_env.LADDER] == list(LADDER_NAMES)
    for r in LADDER:
        env = r.parallel_env()
        assert env.task.env_version == 3 and env.task.action_type == r.action_type  # the latest version
        if r.action_type == "acceleration":
            assert env.scenario.max_steps == 400
        else:  # the BlueROV2 rungs: 8 filtered thruster commands per agent, observed; no acceleration scale
            assert r.action_type == "thrusters" and "accel_max" not in r.env_options
            assert env.task.action_dim == 8 and env.task.action_mode == "filter" and env.task.observe_action
            assert env.scenario.max_steps == 1800
        assert env.scenario.dt == 0.05
        genv = gym.make(r.gym_id)
        obs, _ = genv.reset(seed=0)
        command = env.task.action_dim if env.task.observe_action else 0  # (the observed command follows)
        assert obs.shape == (env.scenario.n_agents * (env.task.obs_dim + command),)
        assert genv.unwrapped.task.scenario.name == env.scenario.name and genv.unwrapped.task.env_version == 3
        assert r.gym_id.endswith("-v3") and list(r.earlier_gym_ids) == [r.gym_id.removesuffix("-v3") + "-v2"]
        with pytest.warns(DeprecationWarning, match="out of date"):  # the ladder checkpoints' version, kept
            earlier = gym.make(*r.earlier_gym_ids).unwrapped.task
        assert earlier.env_version == 2 and earlier.scenario.name == env.scenario.name
    assert rung("paper").env_options["init_pos_noise"] == 3.0
    with pytest.raises(ValueError, match="unknown ladder rung 'papr'; the rungs are single_line"):
        rung("papr")


def test_rung_training_starts_are_a_valid_mix():
    env = rung("square_line").parallel_env(start=rung("square_line").train_start)
    kinds = set()
    for seed in range(12):
        env.reset(seed=seed)
        kinds.add(round(float(env.task.sim.t[0]), 6) > 0)
    assert kinds == {True, False}  # scenario starts at t = 0 and near/offset starts at a random time


@pytest.mark.parametrize("table", ["TRACK_POS_SCALES", "TRACK_ATT_SCALES", "TRACK_VEL_SCALES"])
def test_a_tracking_kernel_is_the_mean_of_its_exps_to_1e_12(table):
    """The reward's kernel mean takes one exp per chain of factors of 10 and tenth powers of it; it must
    stay the plain mean of exp(-x / sigma) over the table: within 1e-12 relative from x = 0 to 1e5 (where
    the mean is above 1e-280), 1 at 0, 0 at infinity, NaN for NaN."""
    import numba

    from auv_formation_env.envs import kernel

    scales = getattr(kernel, table)
    chains = kernel._decade_chains(scales)
    assert sum(n for _, n in chains) == len(scales)  # every scale once

    @numba.njit
    def means(xs, out):  # noqa: ANN001, ANN202
        for i in range(xs.shape[0]):
            out[i] = kernel._kernel_mean(xs[i], chains, len(scales))

    xs = np.concatenate([[0.0], np.logspace(-10, 5, 100_001), [np.inf, np.nan]])
    got = np.empty_like(xs)
    means(xs, got)
    with np.errstate(over="ignore"):
        want = np.mean([np.exp(-xs / s) for s in scales], axis=0)
    above = want > 1e-280
    assert np.max(np.abs(got[above] - want[above]) / want[above]) < 1e-12
    assert np.all(np.abs(got[~above & np.isfinite(want)]) < 1e-279)
    assert got[0] == 1.0 and got[-2] == 0.0 and np.isnan(got[-1])
