"""Batched adapters give the single env's trajectories (issue 5)."""

import gymnasium as gym
import numpy as np
import pytest

from auv_formation_env import parallel_env
from auv_formation_env.envs.gym_env import AUVFormationVectorEnv

KW = dict(init_pos_noise=2.0, init_att_noise=0.1, duration=0.8)  # short: several auto-resets


def test_make_vec_returns_batched_env():
    venv = gym.make_vec("AUVFormation-v2", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, AUVFormationVectorEnv)
    assert venv.observation_space.shape == (3, 4 * 83)


def test_vector_env_matches_single_envs_over_many_steps_same_step_autoreset():
    B, steps = 3, 250
    venv = gym.make_vec(
        "AUVFormation-v2", num_envs=B, vectorization_mode="vector_entry_point", autoreset_mode="SAME_STEP", **KW
    )
    singles = [gym.make("AUVFormation-v2", **KW) for _ in range(B)]
    rng = np.random.default_rng(1)
    acts = rng.uniform(-0.5, 0.5, (steps, B, 24)).astype(np.float32)
    vo, _ = venv.reset(seed=10)
    so = [e.reset(seed=10 + b)[0] for b, e in enumerate(singles)]
    np.testing.assert_array_equal(vo, np.stack(so))
    resets = 0
    for k in range(steps):
        vo, vr, vt, vtr, vinfo = venv.step(acts[k])
        for b, e in enumerate(singles):
            o, r, t, tr, _ = e.step(acts[k, b])
            assert vr[b] == pytest.approx(r, abs=1e-12) and vt[b] == t and vtr[b] == tr
            if t or tr:
                resets += 1
                assert vinfo["_final_obs"][b]
                np.testing.assert_array_equal(vinfo["final_obs"][b], o)
                o, _ = e.reset()
            np.testing.assert_array_equal(vo[b], o)
    assert resets == 3 * B  # 0.8 s episodes over 2.5 s


def test_next_step_autoreset_matches_gymnasium_sync_mode():
    """The default (next-step) mode steps like Gymnasium's own SyncVectorEnv over the single env, infos included."""
    B, steps = 2, 200
    venv = gym.make_vec("AUVFormation-v2", num_envs=B, vectorization_mode="vector_entry_point", **KW)
    sync = gym.make_vec("AUVFormation-v2", num_envs=B, vectorization_mode="sync", **KW)
    assert venv.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    rng = np.random.default_rng(3)
    vo, _ = venv.reset(seed=7)
    so, _ = sync.reset(seed=7)
    np.testing.assert_array_equal(vo, so)
    ended = 0
    for _ in range(steps):
        a = rng.uniform(-0.5, 0.5, (B, 24)).astype(np.float32)
        vo, vr, vt, vtr, vi = venv.step(a)
        so, sr, st, stru, si = sync.step(a)
        np.testing.assert_array_equal(vo, so)
        np.testing.assert_allclose(vr, sr, atol=1e-12)
        np.testing.assert_array_equal(vt, st)
        np.testing.assert_array_equal(vtr, stru)
        ended += int((vt | vtr).sum())
        assert set(si) <= set(vi)
        for k in [k for k in si if k.startswith("_") and k != "_final_obs"]:
            np.testing.assert_array_equal(vi[k], si[k], err_msg=k)
        for k in ("e1", "tau", "formation_error"):
            if k in si:
                np.testing.assert_allclose(vi[k][si["_" + k]], si[k][si["_" + k]], atol=1e-12)
    assert ended == 2 * B


def test_vector_env_works_with_gymnasium_vector_wrappers():
    venv = gym.make_vec("AUVFormation-v2", num_envs=3, vectorization_mode="vector_entry_point", **KW)
    venv = gym.wrappers.vector.NormalizeObservation(gym.wrappers.vector.RecordEpisodeStatistics(venv))
    venv.reset(seed=0)
    for _ in range(100):
        obs, *_ = venv.step(venv.action_space.sample() * 0.1)
    assert np.isfinite(obs).all() and abs(float(obs.mean())) < 5


def test_vector_env_renders_its_first_fleet_and_seeds_with_numpy_ints():
    venv = gym.make_vec("AUVFormation-v2", num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array")
    venv.reset(seed=np.int64(5))
    venv.step(np.zeros((2, 24), dtype=np.float32))
    frame = venv.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    with pytest.raises(TypeError, match="seed must be an int"):
        venv.reset(seed=1.5)
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        gym.make_vec("AUVFormation-v2", num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode="LATER")


def test_sb3_vec_env_matches_parallel_env():
    pytest.importorskip("stable_baselines3")
    from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

    B, N, steps = 2, 4, 200
    venv = FormationVecEnv(num_fleets=B, seed=5, **KW)
    envs = [parallel_env(**KW) for _ in range(B)]
    obs = venv.reset()
    assert obs.shape == (B * N, 83) and venv.num_envs == B * N
    po = [e.reset(seed=5 + b)[0] for b, e in enumerate(envs)]
    np.testing.assert_array_equal(obs.reshape(B, N, -1), np.stack([np.stack(list(p.values())) for p in po]))
    rng = np.random.default_rng(2)
    for _ in range(steps):
        a = rng.uniform(-0.5, 0.5, (B * N, 6)).astype(np.float32)
        obs, rew, dones, infos = venv.step(a)
        for b, e in enumerate(envs):
            o, r, t, tr, _ = e.step({f"auv_{i}": a[b * N + i] for i in range(N)})
            np.testing.assert_allclose(rew[b * N : (b + 1) * N], list(r.values()), rtol=1e-6)
            done = any(t.values()) or any(tr.values())
            assert all(dones[b * N : (b + 1) * N] == done)
            if done:
                for i in range(N):
                    np.testing.assert_array_equal(infos[b * N + i]["terminal_observation"], o[f"auv_{i}"])
                    assert infos[b * N + i]["TimeLimit.truncated"] == any(tr.values())
                o, _ = e.reset()
            np.testing.assert_array_equal(obs[b * N : (b + 1) * N], np.stack(list(o.values())))


def test_batched_autoreset_resets_only_finished_envs():
    from auv_formation_env import FormationTask, Scenario

    task = FormationTask(Scenario.paper(duration=0.05), num_envs=2, autoreset=True)
    task.reset(seeds=[0, 1])
    task.steps[1] = -3  # env 1 ends 3 steps after env 0
    ends = {}
    for k in range(1, 9):
        r = task.step(np.full((2, 4, 6), 0.1))
        if r.final_ids is not None:
            ends[k] = r.final_ids.tolist()
            for b in r.final_ids:
                assert task.sim.t[b] == 0 and task.steps[b] == 0
                np.testing.assert_array_equal(task.sim.eta[b], task.scenario.initial_eta)
    assert ends == {5: [0], 8: [1]}
    assert r.truncated.tolist() == [False, True]


def test_sb3_vec_env_fleet_ending_alone():
    """One fleet terminates (pitch) while the other runs on: only its agents are done and reset."""
    pytest.importorskip("stable_baselines3")
    from auv_formation_env.envs.sb3_vec_env import FormationVecEnv
    from baselines.features import FEATURE_SPACE, body_features

    venv = FormationVecEnv(num_fleets=2, seed=0, obs_transform=body_features, observation_space=FEATURE_SPACE)
    venv.reset()
    a = np.zeros((8, 6), dtype=np.float32)
    a[:4, 4] = 1.0  # fleet 0: full pitch moment
    for _ in range(2000):
        obs, _, dones, infos = venv.step(a)
        if dones.any():
            break
    assert dones.tolist() == [True] * 4 + [False] * 4
    assert all("terminal_observation" in infos[i] and not infos[i]["TimeLimit.truncated"] for i in range(4))
    assert all(infos[i] == {} for i in range(4, 8))
    assert infos[0]["terminal_observation"].shape == FEATURE_SPACE.shape and obs.shape == (8, FEATURE_SPACE.shape[0])
