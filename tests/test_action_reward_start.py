"""Action levels, the version-1 reward, start distributions and env versions."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import auv_formation_env
from agents import BioinspiredSMC
from auv_formation_env import (
    RewardWeights,
    Scenario,
    StartDistribution,
    StraightLine,
    auv_formation_v0,
    auv_formation_v1,
    auv_formation_v2,
)
from auv_formation_env.envs.parallel_env import parallel_env
from auv_formation_env.physics.disturbance import SinusoidalDisturbance
from auv_formation_env.physics.dynamics import coriolis_matrix, damping_matrix, mass_matrix


def _calm(**kw):
    return Scenario.paper(disturbance=SinusoidalDisturbance.none(), **kw)


def _step_all(env, a):
    return env.step({ag: np.asarray(a, dtype=float) for ag in env.agents})


# --- action levels --------------------------------------------------------------
def test_zero_commanded_acceleration_keeps_the_velocity():
    nu0 = np.tile([1.5, -0.4, 0.3, 0.05, -0.02, 0.1], (4, 1))
    env = parallel_env(_calm(initial_nu=nu0), action_type="acceleration")
    env.reset(seed=0)
    for _ in range(200):
        *_, infos = _step_all(env, np.zeros(6))
    np.testing.assert_allclose(env.task.sim.nu[0], nu0, atol=1e-9)
    assert not any(infos[a]["saturated"].any() for a in infos)
    # at the force level the same zero action lets damping slow the vehicles down
    env = parallel_env(_calm(initial_nu=nu0))
    env.reset(seed=0)
    for _ in range(200):
        _step_all(env, np.zeros(6))
    assert np.abs(env.task.sim.nu[0, :, 0]).max() < 1.4


def test_acceleration_level_is_the_nominal_inverse_dynamics():
    nu0 = np.tile([1.0, 0.5, -0.2, 0.1, 0.05, -0.1], (4, 1))
    env = parallel_env(_calm(initial_nu=nu0), action_type="acceleration")
    env.reset(seed=0)
    a = np.array([0.1, -0.05, 0.02, 0.01, -0.02, 0.03])
    *_, infos = _step_all(env, a)
    v = env.scenario.vehicles[0]
    nu = nu0[0]
    want = mass_matrix(v) @ (a * env.task.accel_max) + coriolis_matrix(v, nu) @ nu + damping_matrix(v, nu) @ nu
    np.testing.assert_allclose(infos["auv_0"]["tau"], want, rtol=1e-10, atol=1e-10)


def test_acceleration_saturation_is_reported():
    env = parallel_env("paper", action_type="acceleration", accel_max=(100, 1, 1, 1, 1, 1))
    env.reset(seed=0)
    *_, infos = _step_all(env, [1, 0, 0, 0, 0, 0])
    for ag in env.possible_agents:
        assert infos[ag]["saturated"][0] and not infos[ag]["saturated"][1:].any()
        assert infos[ag]["tau"][0] == pytest.approx(300.0)
    env = parallel_env("paper")
    env.reset(seed=0)
    *_, infos = _step_all(env, [2, 0.5, 0, 0, 0, 0])
    assert infos["auv_0"]["saturated"].tolist() == [True, False, False, False, False, False]


def test_reference_controller_gives_the_same_force_at_either_level():
    forces = {}
    for level in ("force", "acceleration"):
        env = parallel_env(
            "ring6_hexagon_helix",
            action_type=level,
            start={"scenario": 0.0, "near": 1.0, "near_pos": 0.02, "near_att": 0.002, "near_vel": 0.01},
        )
        obs, _ = env.reset(seed=1)
        pol = BioinspiredSMC(env)
        *_, infos = env.step(pol(obs))
        forces[level] = np.stack([infos[a]["tau"] for a in env.possible_agents])
    assert np.abs(forces["force"]).max() < 299  # neither level saturates here
    # equal up to the float32 rounding of the action between the two levels
    np.testing.assert_allclose(forces["acceleration"], forces["force"], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("maker", ["gym", "vector", "sb3"])
def test_action_type_on_every_front_end(maker):
    opts = {"action_type": "acceleration", "accel_max": (1.0, 1.0, 1.0, 0.5, 0.5, 0.5)}
    a = np.array([0.5, -0.2, 0.1, 0.3, 0.0, -0.4])
    ref = parallel_env("paper", **opts)
    ref.reset(seed=0)
    _step_all(ref, a)
    want = ref.task.sim.nu[0]
    if maker == "gym":
        env = gym.make("AUVFormation-v2", **opts)
        env.reset(seed=0)
        env.step(np.tile(a, 4))
    elif maker == "vector":
        env = gym.make_vec("AUVFormation-v2", num_envs=2, vectorization_mode="vector_entry_point", **opts)
        env.reset(seed=0)
        env.step(np.tile(a, (2, 4)))
    else:
        pytest.importorskip("stable_baselines3")
        from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

        env = FormationVecEnv(num_fleets=1, seed=0, **opts)
        env.reset()
        env.step(np.tile(a, (4, 1)))
    np.testing.assert_allclose(env.unwrapped.task.sim.nu[0], want, rtol=1e-12)
    force = parallel_env("paper")
    force.reset(seed=0)
    _step_all(force, a)
    assert not np.allclose(force.task.sim.nu[0], want, rtol=1e-3)  # a different actuator interface


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"action_type": "torque"}, "action_type must be one of"),
        ({"action_type": "acceleration", "accel_max": (1, 2, 3)}, "accel_max must be 6"),
        ({"action_type": "acceleration", "accel_max": (1, 1, 1, 1, 1, -1)}, "accel_max must be 6"),
        ({"env_version": 7}, "env_version must be one of"),
        ({"reward_weights": {"form_pos": -1.0}}, "reward_weights.form_pos must be >= 0"),
        ({"reward_weights": {"clip": "big"}}, "reward_weights.clip: expected a number"),
        ({"start": {"near": -1.0}}, "start.near must be >= 0"),
        ({"start": {"scenario": 0.0}}, "at least one of the weights"),
        ({"start": {"nearby": 1.0}}, "start: unknown key"),
    ],
)
def test_bad_options_are_named(kw, match):
    with pytest.raises((ValueError, TypeError), match=match):
        parallel_env("paper", **kw)


# --- reward ------------------------------------------------------------------------
def test_surviving_always_beats_dying_under_the_default_reward():
    w = RewardWeights()
    assert w.survival_discount() >= 0.995
    # worst case: the clipped reward for ever, discounted at 0.995, costs less than the penalty
    assert w.clip / (1 - 0.995) <= w.termination_penalty
    assert RewardWeights.v0().survival_discount() == 0.0  # v0: unclipped, no guarantee (kept as published)


def test_reward_tracks_the_formation_error():
    # the whole fleet displaced by d from its slots: e1 = 0 except the pinned agent's (b_0 d)
    d = np.array([0.3, -0.4, 0.0])
    sc = _calm(initial_eta=None, trajectory=StraightLine(velocity=(0.0, 0.0, 0.0)))
    env = auv_formation_v1.parallel_env(sc.replace(initial_eta=sc.initial_eta + np.r_[d, 0, 0, 0]))
    env.reset(seed=0)
    _, rew, *_ = _step_all(env, np.zeros(6))
    w = RewardWeights.v1()
    # a reference at rest: after one step the errors are still d
    assert rew["auv_3"] == pytest.approx(-w.form_pos * 0.5, rel=1e-3)
    assert rew["auv_0"] == pytest.approx(-(w.form_pos + w.pos) * 0.5, rel=1e-3)
    env0 = auv_formation_v0.parallel_env(sc.replace(initial_eta=sc.initial_eta + np.r_[d, 0, 0, 0]))
    env0.reset(seed=0)
    _, rew0, *_ = _step_all(env0, np.zeros(6))
    assert abs(rew0["auv_3"]) < 1e-3  # v0 sees only the consensus error, ~0 for a non-pinned agent


def test_reward_override_keeps_the_version_defaults():
    env = parallel_env("paper", reward_weights={"smooth": 0.0})
    assert env.task.reward_weights == dataclasses.replace(RewardWeights.v2(), smooth=0.0)
    env = auv_formation_v1.parallel_env("paper", reward_weights={"smooth": 0.0})
    assert env.task.reward_weights == RewardWeights(smooth=0.0)
    env = auv_formation_v0.parallel_env("paper", reward_weights={"smooth": 0.0})
    assert env.task.reward_weights.termination_penalty == 100.0 and env.task.reward_weights.form_pos == 0.0


# --- versions ----------------------------------------------------------------------
def test_versions_are_registered_and_keep_their_defaults():
    assert auv_formation_env.ENV_VERSION == 3 == max(auv_formation_env.ENV_VERSIONS)  # the latest, by default
    from auv_formation_env import make_scenario
    from auv_formation_env.envs.task import FormationTask

    with pytest.warns(UserWarning, match="latest versioned environment `AUVFormation-v3`"):
        unversioned = gym.make("AUVFormation").unwrapped.task
    for built in (
        parallel_env().task,
        unversioned,
        FormationTask(make_scenario("paper"), 2),
        auv_formation_env.rung("paper").parallel_env().task,
    ):
        assert built.env_version == 3  # every front end builds the latest
    with pytest.warns(DeprecationWarning, match="out of date"):  # Gymnasium's word for an older version
        assert gym.make("AUVFormation-v0").unwrapped.task.reward_weights == RewardWeights.v0()
    with pytest.warns(DeprecationWarning, match="out of date"):
        assert gym.make("AUVFormation-v1").unwrapped.task.reward_weights == RewardWeights.v1() == RewardWeights()
    with pytest.warns(DeprecationWarning, match="out of date"):  # v3 is the latest and the default
        assert gym.make("AUVFormation-v2").unwrapped.task.reward_weights == RewardWeights.v2()
    v3 = gym.make("AUVFormation-v3").unwrapped.task
    assert v3.reward_weights == RewardWeights.v2() and v3.env_version == 3
    assert auv_formation_v2.parallel_env().metadata["name"] == "auv_formation_v2"
    assert auv_formation_v2.parallel_env().task.reward_weights == RewardWeights.v2()
    assert auv_formation_v1.parallel_env().task.reward_weights == RewardWeights.v1()
    assert auv_formation_v0.parallel_env().metadata["name"] == "auv_formation_v0"
    with pytest.raises(ValueError, match="auv_formation_v0 builds env_version=0"):
        auv_formation_v0.parallel_env(env_version=1)
    aec = auv_formation_v1.env()
    aec.reset(seed=0)
    assert aec.agent_selection == "auv_0"


# --- start distributions ------------------------------------------------------------
def test_start_kinds():
    env = parallel_env("paper", start={"scenario": 1.0, "near": 1.0, "offset": 1.0, "time_range": 10.0})
    kinds = {"scenario": 0, "near": 0, "offset": 0}
    for seed in range(60):
        env.reset(seed=seed)
        xi = np.linalg.norm(
            env.task.sim.eta[0, :, :3] - env.task.sim.reference()[0][0, :3] - env.scenario.formation.offsets[:, :3],
            axis=1,
        )
        t0 = env.task.sim.t[0]
        if t0 == 0.0 and np.allclose(env.task.sim.eta[0], env.scenario.initial_eta):
            kinds["scenario"] += 1
        elif xi.max() <= 0.3 * np.sqrt(3) + 1e-9:
            kinds["near"] += 1
            assert 0 < t0 <= 10.0
        else:
            kinds["offset"] += 1
            assert xi.max() <= 10 * np.sqrt(3) and np.allclose(env.task.sim.nu[0], 0)
    assert all(10 <= k <= 30 for k in kinds.values()), kinds


def test_start_is_seeded_and_forced_by_reset_options():
    env = parallel_env("paper", start=StartDistribution(scenario=0.5, near=0.5, time_range=5.0))
    a = env.reset(seed=4)[0]["auv_2"]
    b = env.reset(seed=4)[0]["auv_2"]
    np.testing.assert_array_equal(a, b)
    env.reset(seed=4, options={"start": "scenario"})
    np.testing.assert_array_equal(env.task.sim.eta[0], env.scenario.initial_eta)
    with pytest.raises(ValueError, match="reset option start must be one of"):
        env.reset(seed=0, options={"start": "somewhere"})


def test_near_start_moves_with_the_reference():
    env = parallel_env("paper", start={"scenario": 0.0, "near": 1.0, "near_pos": 0.0, "near_att": 0.0, "near_vel": 0.0})
    env.reset(seed=0)
    ref_vel = env.task.sim.reference()[1][0]
    np.testing.assert_allclose(env.task.sim.eta_dot[0], np.tile(ref_vel, (4, 1)), atol=1e-9)
    _, _, _, _, infos = _step_all(env, BioinspiredSMC(env)(env.reset(seed=0)[0])["auv_0"])
    assert max(np.linalg.norm(infos[a]["formation_error"][:3]) for a in infos) < 0.05


def test_small_accel_max_cannot_follow_the_paper_reference():
    """Why accel_max defaults to tau_max / diag(M): at 3 m/s^2 / 1 rad/s^2 the paper's reference (-30 m/s^2 at
    t = 0) is out of reach and the bioinspired controller itself ends metres away (docs/reward.md)."""
    from auv_formation_env.envs.rollout import rollout
    from auv_formation_env.metrics import episode_metrics

    rms = {}
    for amax in ((3.0, 3.0, 3.0, 1.0, 1.0, 1.0), None):
        env = parallel_env("paper", action_type="acceleration", accel_max=amax)
        rms[amax] = episode_metrics(rollout(env, BioinspiredSMC(env), seed=0), t0=15.0)["formation_pos_rms"]
    assert rms[(3.0, 3.0, 3.0, 1.0, 1.0, 1.0)] == pytest.approx(7.34, abs=0.01)
    assert rms[None] == pytest.approx(0.147, abs=0.001)
