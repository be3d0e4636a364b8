"""IPPO / MAPPO plumbing: the global state, the critic's columns, the split-critic policy, the report's statistics."""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch as th  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402

from auv_formation_env.envs.sb3_vec_env import FormationVecEnv  # noqa: E402
from auv_formation_env.envs.task import FormationTask  # noqa: E402
from auv_formation_env.scenarios.scenario import make_scenario  # noqa: E402
from baselines import marl  # noqa: E402
from baselines.actor import numpy_actor  # noqa: E402
from baselines.features import FEATURE_DIM, body_features, critic_dim, critic_features  # noqa: E402
from studies.stats import iqm, iqm_ci, probability_of_improvement  # noqa: E402


def _stepped_task(autoreset: bool, duration: float = 0.05) -> FormationTask:
    task = FormationTask(make_scenario("paper", duration=duration), 3, autoreset=autoreset)
    task.reset(seeds=[0, 1, 2])
    return task


def test_states_rows_are_state_and_final_state_is_the_ended_state():
    task = _stepped_task(autoreset=True)
    ref = _stepped_task(autoreset=False)  # the same episodes, without the reset
    assert task.states().shape == (3, task.state_dim)
    np.testing.assert_array_equal(task.states()[1], task.state(1))
    a = np.full((3, 4, 6), 0.1)
    for _ in range(task.max_steps):
        r = task.step(a)
        ref.step(a)
    assert r.final_ids is not None and list(r.final_ids) == [0, 1, 2]
    np.testing.assert_array_equal(r.final_state, ref.states())  # the last state, not the reset one
    assert not np.array_equal(task.states(), ref.states())


def test_critic_features_are_zero_error_on_the_slots_and_name_the_agent():
    task = _stepped_task(autoreset=False)
    sc = task.scenario
    offsets = sc.formation.offsets
    pose, vel, _ = (x[0] for x in sc.trajectory(task.sim.t[:1]))
    s = task.states().astype(float)
    N = sc.n_agents
    per = s[:, : 12 * N].reshape(3, N, 12)
    per[..., :6] = pose + offsets  # every vehicle exactly on its slot
    s[:, : 12 * N] = per.reshape(3, -1)
    f = critic_features(s, offsets)
    assert f.shape == (3, N, critic_dim(N))
    np.testing.assert_allclose(f[..., : 6 * N], 0.0, atol=1e-4)
    np.testing.assert_array_equal(f[0, :, -N:], np.eye(N))
    np.testing.assert_array_equal(f[:, 0, :-N], f[:, 1, :-N])  # the fleet part is every agent's


def _split_model(critic: str) -> tuple[PPO, FormationVecEnv]:
    sc = make_scenario("paper")
    venv = FormationVecEnv(
        num_fleets=2,
        obs_transform=body_features,
        observation_space=marl.observation_space(sc.n_agents),
        state_transform=marl.state_transform(sc.formation.offsets),
        action_type="acceleration",
        seed=0,
        threads=1,
    )
    pk = {"critic": critic, "net_arch": {"pi": [16, 16], "vf": [16, 16]}}
    return PPO(marl.SplitCriticPolicy, venv, n_steps=8, batch_size=16, policy_kwargs=pk, seed=0, device="cpu"), venv


@pytest.mark.parametrize("critic", ["local", "central"])
def test_actor_reads_local_columns_and_only_mappo_critic_reads_the_state(critic):
    model, venv = _split_model(critic)
    obs = th.as_tensor(venv.reset())
    assert obs.shape == (8, FEATURE_DIM + critic_dim(4))
    changed = obs.clone()
    changed[:, FEATURE_DIM:] += 1.0
    pol = model.policy
    with th.no_grad():
        a0, a1 = (pol.get_distribution(x).distribution.mean for x in (obs, changed))
        v0, v1 = pol.predict_values(obs), pol.predict_values(changed)
    th.testing.assert_close(a0, a1)  # the actor never sees the privileged columns
    if critic == "local":
        th.testing.assert_close(v0, v1)
    else:
        assert (v0 - v1).abs().max() > 1e-4
    # the exported actor is the SB3 actor (on the local columns)
    np.testing.assert_allclose(numpy_actor(model)(obs[:, :FEATURE_DIM].numpy()), a0.clamp(-1, 1).numpy(), atol=1e-5)


def test_split_model_learns_saves_and_loads(tmp_path):
    model, venv = _split_model("central")
    model.learn(32)
    model.save(tmp_path / "m.zip")
    back = PPO.load(tmp_path / "m.zip", env=venv, device="cpu")
    assert back.policy.critic_kind == "central"
    x = th.as_tensor(venv.reset())
    with th.no_grad():
        th.testing.assert_close(back.policy.predict_values(x), model.policy.predict_values(x))


def test_terminal_rows_carry_the_ended_state_columns():
    sc = make_scenario("paper", duration=0.03)
    venv = FormationVecEnv(
        num_fleets=2,
        scenario=sc,
        obs_transform=body_features,
        observation_space=marl.observation_space(4),
        state_transform=marl.state_transform(sc.formation.offsets),
        seed=0,
        threads=1,
    )
    ref = FormationTask(sc, 2)
    ref.reset(seeds=[0, 1])
    venv.reset()
    a = np.zeros((8, 6), dtype=np.float32)
    for _ in range(3):
        venv.step_async(a)
        _, _, dones, infos = venv.step_wait()
        ref.step(np.zeros((2, 4, 6)))
    assert dones.all()
    expect = critic_features(ref.states(), sc.formation.offsets)
    np.testing.assert_allclose(infos[5]["terminal_observation"][FEATURE_DIM:], expect[1, 1], atol=1e-6)


def test_init_actor_copies_a_shipped_actor_and_refuses_a_misfit(tmp_path):
    from baselines import CHECKPOINTS
    from baselines.actor import read_actor

    sc = make_scenario("paper")
    venv = FormationVecEnv(
        num_fleets=1,
        obs_transform=body_features,
        observation_space=marl.observation_space(4),
        state_transform=marl.state_transform(sc.formation.offsets),
        threads=1,
    )
    pk = {"critic": "local", "net_arch": {"pi": [256, 256], "vf": [32]}}
    model = PPO(marl.SplitCriticPolicy, venv, n_steps=8, batch_size=8, policy_kwargs=pk, device="cpu")
    folder = CHECKPOINTS / "generalist" / "seed_2"
    marl.load_actor_weights(model, folder)
    x = venv.reset()[:, :FEATURE_DIM]
    np.testing.assert_allclose(numpy_actor(model)(x), read_actor(folder)[0](x), atol=1e-6)
    for arch, match in (([8], "actor has 3 layers"), ([8, 8], "does not fit")):
        small = PPO(marl.SplitCriticPolicy, venv, n_steps=8, batch_size=8, policy_kwargs=pk | {"net_arch": arch})
        with pytest.raises(ValueError, match=match):
            marl.load_actor_weights(small, folder)


def test_unknown_critic_is_named():
    with pytest.raises(ValueError, match="critic must be one of"):
        _split_model("global")


def test_report_statistics():
    x = np.array([1.0, 2.0, 3.0, 4.0, 100.0])
    assert iqm(x) == pytest.approx(3.0)  # the outlier is trimmed (25 % each side: 1.25 values)
    mid, lo, hi = iqm_ci(x, reps=500)
    assert lo <= mid <= hi
    p, plo, phi = probability_of_improvement(np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.6, 0.7]), reps=500)
    assert p == 1.0 and plo == 1.0
    p, _, _ = probability_of_improvement(np.array([0.1, 0.5]), np.array([0.5, 0.2]), reps=200)
    assert p == pytest.approx(0.625)  # 0.1<0.5, 0.1<0.2, 0.5=0.5 (half), 0.5>0.2


@pytest.mark.parametrize("scenario", ["paper", "ring6"])
@pytest.mark.parametrize("critic", ["local", "central"])
def test_marl_scratch_configs_train_at_the_rung_defaults(tmp_path, scenario, critic):
    """The from-scratch IPPO/MAPPO configs: no initial actor, version 2, 20 Hz, 4 m/s^2; the selection
    episode at the same settings (a few hundred steps here)."""
    import json

    from auv_formation_env.envs.ladder import RUNG_OPTIONS
    from baselines.train import eval_env, tomllib
    from baselines.train import main as train_main

    cfg_path = Path(__file__).parent.parent / "baselines" / "configs" / "marl_scratch" / f"{scenario}.toml"
    cfg = tomllib.loads(cfg_path.read_text())
    assert "init_actor" not in cfg and "bc" not in cfg
    ev = eval_env(cfg)
    assert ev.scenario.dt == RUNG_OPTIONS["dt"] and ev.task.accel_max.tolist() == list(RUNG_OPTIONS["accel_max"])
    small = ["env.num_fleets=2", "hyperparameters.n_steps=32", "hyperparameters.batch_size=64", "eval_freq=1000000"]
    args = ["--config", str(cfg_path), "--out", str(tmp_path / "run"), "--steps", "256", "--no-progress"]
    args += ["--set", f'critic="{critic}"'] + [x for s in small for x in ("--set", s)]
    assert train_main(args) == 0
    meta = json.loads((tmp_path / "run" / "meta.json").read_text())
    assert meta["critic"] == critic and meta["env_version"] == 2 and meta["accel_max_required"] == [4, 4, 4, 1, 1, 1]


def test_study_queue_skips_finished_runs_and_reports_the_worst_rc(tmp_path):
    import json

    from studies.study_runs import run_queue

    for name, status in (("a", "done"), ("b", "running")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "meta.json").write_text(json.dumps({"status": status}))
    ran = []

    def run(job: str) -> int:
        ran.append(job)
        return {"b": 3, "c": 0}[job]

    assert run_queue(["a", "b", "c"], lambda j: tmp_path / j, run, workers=1, quiet=True) == 3
    assert ran == ["b", "c"]  # the finished run is skipped; the stopped one and the new one run
