"""observation_type="body" on every front end, and the observation and state spaces' bounds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_formation_env  # noqa: F401  (registers the gym ids)
from auv_formation_env import parallel_env
from auv_formation_env.envs.observation import BODY_DIM, body_features
from auv_formation_env.envs.task import FormationTask
from auv_formation_env.scenarios.scenario import make_scenario


def _rollout_parallel(env, steps: int = 60, seed: int = 3) -> list[dict]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step({a: rng.uniform(-1, 1, 6).astype(np.float32) for a in env.agents})
        out.append(obs)
    return out


def test_body_observation_is_the_body_features_of_the_raw_one_on_the_parallel_env():
    raw, body = parallel_env("paper"), parallel_env("paper", observation_type="body")
    space = body.observation_space("auv_0")
    assert space.shape == (BODY_DIM,) and space.low.min() == -10 and space.high.max() == 10
    for r, b in zip(_rollout_parallel(raw), _rollout_parallel(body), strict=True):
        for a in raw.possible_agents:
            np.testing.assert_array_equal(b[a], body_features(r[a]))
            assert space.contains(b[a])


def test_body_observation_on_the_gym_vector_and_sb3_front_ends():
    from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

    single = gym.make("AUVFormation-v2", observation_type="body")
    o, _ = single.reset(seed=1)
    assert o.shape == (4 * BODY_DIM,) and single.observation_space.contains(o)
    raw = gym.make("AUVFormation-v2")
    r, _ = raw.reset(seed=1)
    np.testing.assert_array_equal(o, body_features(r.reshape(4, -1)).reshape(-1))
    vec = gym.make_vec("AUVFormation-v2", num_envs=3, vectorization_mode="vector_entry_point", observation_type="body")
    o, _ = vec.reset(seed=0)
    assert o.shape == (3, 4 * BODY_DIM)
    for _ in range(3):
        o, *_ = vec.step(vec.action_space.sample())
        assert vec.observation_space.contains(o)
    sb3 = FormationVecEnv(num_fleets=2, seed=0, observation_type="body")
    assert sb3.reset().shape == (8, BODY_DIM) and sb3.observation_space.shape == (BODY_DIM,)


def test_body_observation_passes_the_api_checkers():
    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import parallel_api_test

    parallel_api_test(parallel_env("paper", observation_type="body", duration=0.3), num_cycles=40)
    check_env(gym.make("AUVFormation-v2", observation_type="body").unwrapped, skip_render_check=True)


def test_raw_observations_and_states_stay_in_their_spaces_and_bounds_are_exact_where_known():
    env = parallel_env("paper")
    space = env.observation_space("auv_0")
    parts = env.split_observation(space.high)
    assert np.all(parts["neighbours"]["mask"] == 1.0)
    assert np.all(parts["neighbours"]["weight"] == env.scenario.graph.adjacency.max())
    assert parts["pinning"] == env.scenario.graph.pinning.max()
    assert np.all(env.split_observation(space.low)["neighbours"]["weight"] == 0.0)
    assert np.isfinite(env.state_space.low).all() and np.isfinite(env.state_space.high).all()
    for obs in _rollout_parallel(env, steps=100):
        assert all(space.contains(o) for o in obs.values())
        assert env.state_space.contains(env.state())


def test_normalize_obs_sees_more_than_a_constant_with_body_observations():
    supersuit = pytest.importorskip("supersuit")
    env = supersuit.normalize_obs_v0(parallel_env("paper", observation_type="body"))
    obs = _rollout_parallel(env, steps=30)[-1]["auv_0"]
    assert obs.min() >= 0 and obs.max() <= 1 and np.ptp(obs) > 0.2  # not every value 0.5


def test_what_needs_the_raw_observation_says_so_on_a_body_env():
    from agents import make_policy

    env = parallel_env("paper", observation_type="body")
    with pytest.raises(ValueError, match="split_observation names the parts of the raw observation"):
        env.split_observation(np.zeros(BODY_DIM))
    with pytest.raises(ValueError, match="acts on the raw neighbour-local observation.*observation_type='raw'"):
        make_policy("bioinspired", env)
    with pytest.raises(ValueError, match="observation_type must be one of \\['raw', 'body'\\], got 'bodyy'"):
        parallel_env("paper", observation_type="bodyy")


def test_a_learned_policy_acts_the_same_on_a_body_env_as_on_a_raw_one():
    pytest.importorskip("safetensors")
    from baselines import load_policy

    opts = {"action_type": "acceleration", "accel_max": (4, 4, 4, 1, 1, 1), "dt": 0.05, "substeps": 5, "env_version": 2}
    raw = parallel_env("paper", **opts)
    body = parallel_env("paper", **opts, observation_type="body")
    pr, pb = load_policy("scratch", raw), load_policy("scratch", body)
    o_r, _ = raw.reset(seed=5)
    o_b, _ = body.reset(seed=5)
    for _ in range(20):
        a_r, a_b = pr(o_r), pb(o_b)
        for a in raw.possible_agents:
            np.testing.assert_array_equal(a_r[a], a_b[a])
        o_r, *_ = raw.step(a_r)
        o_b, *_ = body.step(a_b)
    with pytest.raises(ValueError, match="acts on the raw neighbour-local observation.*observation_type='raw'"):
        load_policy("residual", parallel_env("paper", observation_type="body", env_version=0))


def _body_features_numpy(obs: np.ndarray) -> np.ndarray:
    """The features' formula (auv_formation_env/envs/observation.py's table) in plain numpy: the reference the
    compiled pass must equal to the bit."""
    from auv_formation_env.envs.kernel import split_observation
    from auv_formation_env.envs.observation import symlog
    from auv_formation_env.physics.dynamics import rotation_matrix

    p = split_observation(np.asarray(obs, dtype=float))
    nbrs = p["neighbours"]
    R_T = np.swapaxes(rotation_matrix(p["eta"][..., 3:]), -1, -2)

    def body(v: np.ndarray) -> np.ndarray:
        return np.einsum("...ij,...j->...i", R_T, v)

    w = nbrs["weight"] * nbrs["mask"]
    z = (w.sum(-1) + p["pinning"])[..., None] * p["e1"] - np.einsum("...k,...kj->...j", w, nbrs["e1"])
    att = p["eta"][..., 3:]
    f = np.concatenate(
        [
            symlog(body(p["e1"][..., :3]), 0.05), symlog(p["e1"][..., 3:], 0.005),
            symlog(body(p["e1_dot"][..., :3]), 0.05), symlog(p["e1_dot"][..., 3:], 0.005),
            symlog(body(z[..., :3]), 0.05), symlog(z[..., 3:], 0.005),
            p["nu"] / np.array([5.0, 5, 5, 1, 1, 1]), np.sin(att), np.cos(att), body(p["ref_acc"][..., :3]) / 5.0,
        ],
        axis=-1,
    )  # fmt: skip
    return np.clip(f, -10.0, 10.0).astype(np.float32)


@pytest.mark.parametrize("name", ["paper", "ring6_hexagon_helix", "random8_cube_waypoints", "ladder1_single_line"])
def test_the_compiled_body_features_are_the_numpy_formula_to_the_bit(name):
    task = FormationTask(make_scenario(name), num_envs=16, autoreset=True)
    rng = np.random.default_rng(1)
    rows = [task.reset(seeds=list(range(16)))]
    for _ in range(150):
        rows.append(task.step(rng.uniform(-1, 1, (16, task.n_agents, 6))).obs)
    obs = np.stack(rows)  # [T, B, N, D] float32, leading dims kept
    np.testing.assert_array_equal(body_features(obs), _body_features_numpy(obs))
    wide = obs[:5].astype(np.float64) * 37.0  # float64 input, values far beyond the clip
    wide[0, 0, 0, :3] = [np.nan, np.inf, -np.inf]
    np.testing.assert_array_equal(body_features(wide), _body_features_numpy(wide))
    with pytest.raises(ValueError, match="not a valid observation length"):
        body_features(obs[..., :-1])
