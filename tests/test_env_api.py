"""API conformance: PettingZoo, Gymnasium, SB3 checkers, seeding, pickling, rendering."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from pettingzoo.test import api_test, parallel_api_test
from pettingzoo.utils.conversions import parallel_to_aec

import auv_formation_env
from auv_formation_env import parallel_env, termination_reason


def test_parallel_api():
    parallel_api_test(parallel_env(), num_cycles=300)


def test_aec_api():
    api_test(parallel_to_aec(parallel_env()), num_cycles=100)


def test_agents_and_spaces():
    env = parallel_env()
    assert env.possible_agents == ["auv_0", "auv_1", "auv_2", "auv_3"]
    assert env.observation_space("auv_0") is env.observation_space("auv_0")
    assert env.observation_space("auv_0").shape == (83,)
    assert env.action_space("auv_1") == gym.spaces.Box(-1, 1, (6,), np.float32)
    assert env.unwrapped.scenario.name == "paper"
    with pytest.raises(ValueError, match="unknown agent"):
        env.observation_space("auv_9")


def _rollout(env, seed, steps=400):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = [obs]
    for _ in range(steps):
        acts = {a: rng.uniform(-0.3, 0.3, 6).astype(np.float32) for a in env.agents}
        step = env.step(acts)
        out.append(step)
        if not env.agents:
            break
    return out


def test_seeding_over_many_steps():
    kw = dict(init_pos_noise=2.0, init_att_noise=0.1)
    a = _rollout(parallel_env(**kw), seed=7)
    b = _rollout(parallel_env(**kw), seed=7)
    c = _rollout(parallel_env(**kw), seed=8)
    assert len(a) == len(b) > 300
    assert data_equivalence(a, b)
    assert not data_equivalence(a[0], c[0])


def test_state_layout():
    env = parallel_env()
    env.reset(seed=0)
    s = env.state()
    assert env.state_space.contains(s)
    sim = env.unwrapped.task.sim
    np.testing.assert_allclose(s[:48].reshape(4, 12), np.concatenate([sim.eta[0], sim.nu[0]], 1).astype(np.float32))


def test_infos_and_truncation():
    env = parallel_env(duration=0.5)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, rew, term, trunc, infos = env.step({a: np.zeros(6) for a in env.agents})
        steps += 1
        assert all(type(r) is float for r in rew.values())
        for a in infos:
            for k in ("e1", "e1_dot", "formation_error", "tau"):
                assert infos[a][k].shape == (6,)
    assert steps == 50 and all(trunc.values()) and not any(term.values())


def test_tau_is_saturated_action():
    env = parallel_env()
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: np.full(6, 2.0) for a in env.agents})
    np.testing.assert_allclose(infos["auv_0"]["tau"], 300.0)


def test_pitch_singularity_terminates_with_reason():
    env = parallel_env()
    env.reset(seed=0)
    act = {a: np.array([0, 0, 0, 0, 1.0, 0]) for a in env.agents}
    for _ in range(2000):
        _, rew, term, _, infos = env.step(act)
        if any(term.values()):
            break
    assert all(term.values())
    assert termination_reason(infos["auv_0"]["termination_code"]) == "pitch_singularity"
    assert not env.agents
    with pytest.raises(RuntimeError, match="reset"):
        env.step(act)


def _roll_over(env, steps: int = 400):
    """Full roll moment through the thrusters until the episode ends (or ``steps`` pass)."""
    alloc = env.task.scenario.vehicles[0].allocation_matrix()
    u = np.linalg.pinv(alloc) @ np.array([0, 0, 0, 1.0, 0, 0])
    act = {a: (u / np.abs(u).max()).astype(np.float32) for a in env.possible_agents}
    env.reset(seed=0)
    for k in range(steps):
        _, _, term, _, infos = env.step(act)
        if any(term.values()):
            return k, termination_reason(infos["auv_0"]["termination_code"])
    return steps, None


def test_rolled_over_vehicle_ends_with_roll_reason():
    env = parallel_env("square4_bluerov2_lawnmower", action_type="thrusters")
    assert env.task.roll_limit == pytest.approx(np.pi / 2)  # restoring forces: on by default
    k, reason = _roll_over(env)
    assert reason == "roll_limit"
    assert abs(env.task.sim.eta[0, :, 3]).max() > np.pi / 2 and k < 100
    # configurable: a looser limit lets it roll further first; pi (wrapped roll) never ends an episode
    k_loose, reason_loose = _roll_over(
        parallel_env("square4_bluerov2_lawnmower", action_type="thrusters", roll_limit=2.5)
    )
    assert reason_loose == "roll_limit" and k_loose > k
    assert _roll_over(parallel_env("square4_bluerov2_lawnmower", action_type="thrusters", roll_limit=np.pi), 150) == (
        150,
        None,
    )


def test_roll_limit_default_off_for_the_paper_vehicle_and_checked():
    assert parallel_env("paper").task.roll_limit == np.pi  # neutral vehicle: the earlier releases' episodes
    for bad in (0.0, -1.0, 3.2, float("nan")):
        with pytest.raises(ValueError, match="roll_limit"):
            parallel_env("paper", roll_limit=bad)


def test_pickle_roundtrip():
    env = parallel_env()
    env.reset(seed=3)
    env.step({a: np.full(6, 0.1) for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))
    act = {a: np.full(6, -0.2) for a in env.agents}
    assert data_equivalence(env.step(act), clone.step(act))


def test_rgb_array_frame():
    env = parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    env.step({a: np.zeros(6) for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0  # something was drawn
    env.close()


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("AUVFormation-v2")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    assert env.observation_space.shape == (4 * 83,)
    assert env.action_space.shape == (24,)


def test_sb3_check_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    for version in (2, 3):
        with warnings.catch_warnings():  # (v2: Gymnasium's notice that v3 is registered)
            warnings.simplefilter("ignore", DeprecationWarning)
            env = gym.make(f"AUVFormation-v{version}")
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped, warn=True)


def test_gym_matches_parallel():
    genv = gym.make("AUVFormation-v2", init_pos_noise=1.0)
    penv = parallel_env(init_pos_noise=1.0)
    go, _ = genv.reset(seed=5)
    po, _ = penv.reset(seed=5)  # one seed, one episode, whichever front end
    np.testing.assert_array_equal(go, np.concatenate([po[f"auv_{i}"] for i in range(4)]))
    a = np.linspace(-1, 1, 24).astype(np.float32)
    go, gr, *_ = genv.step(a)
    ps = penv.step({f"auv_{i}": a[6 * i : 6 * i + 6] for i in range(4)})
    np.testing.assert_array_equal(go, np.concatenate([ps[0][f"auv_{i}"] for i in range(4)]))
    assert gr == pytest.approx(np.mean(list(ps[1].values())))


def test_registered_id():
    assert "AUVFormation-v2" in gym.registry
    assert auv_formation_env.__version__


def test_observation_tables_come_from_the_field_table():
    """The usage page's and the env docstring's observation tables list exactly the kernel's layout."""
    from pathlib import Path

    from auv_formation_env.envs.kernel import OWN_DIM, SLOT_DIM, observation_table
    from auv_formation_env.envs.parallel_env import AUVFormationParallelEnv

    readme = (Path(__file__).parent.parent / "docs" / "usage.md").read_text()
    for row in observation_table():
        assert row in readme, row
    for row in observation_table(rst=True):
        assert row in AUVFormationParallelEnv.__doc__, row
    assert f"{OWN_DIM} + {SLOT_DIM} K" in readme and f"{OWN_DIM} + {SLOT_DIM} K" in AUVFormationParallelEnv.__doc__
    # and split_observation reads the same offsets the kernel writes
    env = parallel_env("paper")
    obs, _ = env.reset(seed=0)
    parts = env.split_observation(obs["auv_1"])
    np.testing.assert_allclose(parts["eta"], env.task.sim.eta[0, 1], rtol=1e-6)
    np.testing.assert_allclose(
        parts["neighbours"]["rel_pose"][0], env.task.sim.eta[0, 0] - env.task.sim.eta[0, 1], rtol=1e-5, atol=1e-5
    )
    assert parts["pinning"] == 0.0 and parts["neighbours"]["mask"].tolist() == [1.0, 1.0]


def test_environment_package_imports_no_policy_package():
    """Layering: the environment knows nothing of the policies, the RL layer or the studies above it."""
    import subprocess
    import sys

    for modules, banned in (
        ("auv_formation_env, auv_formation_env.envs.gym_env", "'agents', 'baselines', 'studies', 'torch'"),
        ("auv_formation_env.envs.sb3_vec_env", "'agents', 'baselines', 'studies'"),  # SB3 itself brings torch
    ):
        code = f"import sys, {modules}; print(sorted(m for m in ({banned}) if m in sys.modules))"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_dropped_envs_are_garbage_collected():
    import gc
    import weakref

    refs = []
    for _ in range(5):
        env = parallel_env("paper")
        env.reset(seed=0)
        env.observation_space("auv_0")
        env.action_space("auv_1")
        refs.append(weakref.ref(env))
        del env
    gc.collect()
    assert all(r() is None for r in refs)


def test_env_that_rendered_pickles_and_deep_copies():
    import copy
    import pickle

    env = parallel_env("paper", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    clone = pickle.loads(pickle.dumps(env))
    twin = copy.deepcopy(env)
    a = {ag: np.full(6, 0.1, dtype=np.float32) for ag in env.agents}
    o1 = env.step(a)[0]
    for other in (clone, twin):
        np.testing.assert_array_equal(other.step(a)[0]["auv_2"], o1["auv_2"])
        assert other.render().shape == env.render().shape
    assert env.metadata["render_fps"] == 100  # one frame per control step: videos play in real time


def test_max_cycles_is_the_episode_length_in_steps():
    """PettingZoo's and MPE's ``max_cycles``: accepted by every front end, as the episode length in steps."""
    from pettingzoo.test import max_cycles_test

    from auv_formation_env import auv_formation_v2

    max_cycles_test(auv_formation_v2)
    env = parallel_env("paper", max_cycles=7, dt=0.05, substeps=5)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: np.zeros(6, np.float32) for a in env.agents})
        steps += 1
    assert steps == 7
    g = gym.make("AUVFormation-v2", max_cycles=3)
    g.reset(seed=0)
    assert [g.step(g.action_space.sample())[3] for _ in range(3)] == [False, False, True]
    with pytest.raises(ValueError, match=r"max_cycles \(steps\) or duration"):
        parallel_env("paper", max_cycles=5, duration=1.0)
    with pytest.raises(ValueError, match="max_cycles"):
        parallel_env("paper", max_cycles=0)


def test_aec_last_and_observe_before_reset_are_named():
    from auv_formation_env import auv_formation_v2

    env = auv_formation_v2.env()
    with pytest.raises(RuntimeError, match=r"last\(\) called before reset\(\)"):
        env.last()
    with pytest.raises(RuntimeError, match=r"observe\(\) called before reset\(\)"):
        env.observe("auv_0")
    env.reset(seed=0)
    obs, *_ = env.last()
    assert obs.shape == env.observation_space("auv_0").shape
