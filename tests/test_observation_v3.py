"""Version 3's raw observation: angles wrapped into (-pi, pi], bounds the episode's limits guarantee.

Against version 2 under the same random actions: the same terminations, every other component bit for
bit, each angle the wrapped version-2 angle; every observation of a running episode inside the declared
space; no zero-width dimension; a normaliser that reads the bounds gives finite values in [0, 1]; the
reference controllers act as on version 2.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_formation_env
from auv_formation_env.envs.kernel import split_observation
from auv_formation_env.envs.task import FormationTask
from auv_formation_env.metrics import wrap_angle
from auv_formation_env.scenarios.scenario import make_scenario

CASES = [
    ("paper", {}),
    ("paper_rough_sea", {}),  # measurement noise, delay and packet loss: the received slots
    ("ring6_hexagon_helix", {}),
    ("square4_bluerov2_lawnmower", {"action_type": "thrusters"}),
]


def angle_mask(task: FormationTask) -> np.ndarray:
    idx = split_observation(np.arange(task.obs_dim), task.max_degree)
    mask = np.zeros(task.obs_dim, bool)
    for part in (
        idx["eta"][[3, 5]],
        idx["e1"][3:],
        idx["ref_pose"][3:],
        idx["neighbours"]["rel_pose"][:, 3:],
        idx["neighbours"]["e1"][:, 3:],
    ):
        mask[np.asarray(part).ravel()] = True
    return mask


def random_rollout(
    name: str, version: int, steps: int = 1500, **kw: object
) -> tuple[np.ndarray, np.ndarray, FormationTask]:
    task = FormationTask(make_scenario(name), num_envs=6, env_version=version, **kw)
    obs = [task.reset(seeds=list(range(6)))]
    codes = []
    rng = np.random.default_rng(7)
    for _ in range(steps):
        r = task.step(rng.uniform(-1, 1, (6, task.n_agents, task.action_dim)))
        obs.append(r.obs.copy())
        codes.append(r.termination_code.copy())
    return np.array(obs), np.array(codes), task


@pytest.mark.parametrize("name,kw", CASES)
def test_version_3_wraps_the_angles_and_changes_nothing_else(name, kw):
    o2, c2, _ = random_rollout(name, 2, **kw)
    o3, c3, task = random_rollout(name, 3, **kw)
    assert np.array_equal(c2, c3)  # the bounds end no episode that version 2 did not end
    assert (c3 != 0).any(axis=0).sum() >= 5  # random actions end most: the terminal steps are compared too
    running = np.ones(o3.shape[:2], bool)  # each step of an episode up to and including its last
    running[1:] = np.cumsum(c3 != 0, axis=0) - (c3 != 0) == 0
    a, b = o2[running], o3[running]
    ang = angle_mask(task)
    np.testing.assert_array_equal(a[..., ~ang], b[..., ~ang])
    diff = np.abs(wrap_angle(a[..., ang]) - b[..., ang])
    assert np.minimum(diff, 2 * np.pi - diff).max() < 1e-6  # float32 rounding of the wrapped value
    assert np.abs(b[..., ang]).max() <= np.float32(np.pi)
    assert np.abs(a[..., ang]).max() > np.pi  # version 2 integrates roll and yaw unwrapped


@pytest.mark.parametrize("name,kw", CASES)
def test_every_running_observation_lies_in_the_declared_space(name, kw):
    env = auv_formation_env.parallel_env(name, env_version=3, **kw)
    space = env.observation_space(env.possible_agents[0])
    assert np.all(space.high - space.low > 0)  # no zero-width dimension (a normaliser divides by it)
    rng = np.random.default_rng(3)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        while env.agents:
            assert all(space.contains(o) for o in obs.values())
            acts = {a: rng.uniform(-1, 1, space_a.shape).astype(np.float32) for a, space_a in
                    ((a, env.action_space(a)) for a in env.agents)}  # fmt: skip
            obs, _, _, _, _ = env.step(acts)


def test_the_bounds_follow_the_limits_and_the_reference():
    """Pitch within pi/2, wrapped angles within pi, body velocities within 1.5 x velocity_limit (20 by
    default), positions within 1.5 x (the reference's extent + position_limit)."""
    task = FormationTask(make_scenario("paper", position_limit=50.0), env_version=3)
    idx = split_observation(np.arange(task.obs_dim), task.max_degree)
    high = task.obs_high
    assert task.velocity_limit == 20.0
    assert high[idx["eta"][4]] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(high[idx["eta"][[3, 5]]], np.float32(np.pi))
    np.testing.assert_allclose(high[idx["nu"]], 30.0)
    t = np.arange(0.0, task.scenario.duration + 2 * task.scenario.dt, task.scenario.dt)
    extent = np.abs(task.scenario.trajectory(t)[0][:, :3]).max(axis=0)
    np.testing.assert_allclose(high[idx["eta"][:3]], 1.5 * (extent + 50.0))
    assert high[idx["eta"][:3]].max() < 300  # a normaliser's scale, where version 2 declares 1e6
    # before version 3 nothing changes: +-1e6, and the velocity limit of 1000
    old = FormationTask(make_scenario("paper"), env_version=2)
    assert old.velocity_limit == 1e3 and np.all(old.obs_high == 1e6)
    with pytest.raises(ValueError, match="velocity_limit"):
        FormationTask(make_scenario("paper"), env_version=3, velocity_limit=float("nan"))


def test_a_velocity_beyond_the_limit_ends_the_episode_as_exploded():
    task = FormationTask(make_scenario("paper"), env_version=3)
    task.reset(seeds=[0])
    task.sim.nu[0, 0, 3] = 25.0  # a roll rate no vehicle here reaches
    r = task.step(np.zeros((1, task.n_agents, 6)))
    assert auv_formation_env.termination_reason(int(r.termination_code[0])) == "state_exploded"
    assert np.all(np.abs(r.obs) <= task.obs_high.astype(np.float32))


def test_a_bounds_based_normaliser_gives_finite_values_in_the_unit_interval():
    supersuit = pytest.importorskip("supersuit")
    env = supersuit.normalize_obs_v0(auv_formation_env.parallel_env("ladder1_single_line", env_version=3))
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
        values = np.concatenate(list(obs.values()))
        assert np.all(np.isfinite(values)) and values.min() >= 0 and values.max() <= 1


def test_version_3_passes_the_checkers_and_is_registered():
    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import parallel_api_test

    parallel_api_test(auv_formation_env.auv_formation_v3.parallel_env("paper", duration=2.0), num_cycles=30)
    env = gym.make("AUVFormation-v3", duration=2.0)
    check_env(env.unwrapped)
    assert env.unwrapped.task.env_version == 3
    assert auv_formation_env.parallel_env(env_version=3).metadata["name"] == "auv_formation_v3"


@pytest.mark.parametrize("law", ["smc", "bioinspired"])
def test_the_reference_controllers_fly_version_3_as_version_2(law):
    """They read angles only through sines and cosines and attitude errors that stay small: the same
    formation error to 1e-9 over the paper's episode. (Where a controller chatters chaotically, the
    last-bit differences of sin(wrapped) grow: docs/usage.md, "Version 3".)"""
    from agents.registry import make_policy
    from auv_formation_env.envs.rollout import rollout

    rms = []
    for version in (2, 3):
        env = auv_formation_env.parallel_env("paper", env_version=version, duration=30.0)
        ep = rollout(env, make_policy(law, env), seed=0)
        rms.append(np.sqrt((np.linalg.norm(ep.formation_error[..., :3], axis=-1) ** 2).mean()))
    assert rms[1] == pytest.approx(rms[0], rel=1e-9, abs=1e-12)
