"""The error memory (``error_memory = T``): each agent observes the leaky integral of its own neighbourhood
error, m <- exp(-dt / T) m + dt z, after its observation and command, on every front end."""

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from agents import BioinspiredSMC, ConventionalSMC, load_policy
from auv_formation_env import parallel_env
from auv_formation_env.envs.kernel import split_observation
from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

T = 2.0


def _z(raw: np.ndarray, max_degree: int) -> np.ndarray:
    """A plain transcription of z = (sum_j a_ij + b_i) e1_i - sum_j a_ij e1_j from the observation's fields."""
    f = split_observation(raw, max_degree)
    nb = f["neighbours"]
    w = (nb["weight"] * nb["mask"])[..., None]  # [..., K, 1]
    return (w.sum(-2) + f["pinning"][..., None]) * f["e1"] - (w * nb["e1"]).sum(-2)


def _features(raw: np.ndarray, m: np.ndarray, max_degree: int) -> np.ndarray:
    """The memory's features from the observation's own attitude: symlog of R^T m (position), of m (attitude)."""
    phi, th, psi = np.moveaxis(split_observation(raw, max_degree)["eta"][..., 3:], -1, 0)
    out = []
    for p, t, s, v in zip(phi.ravel(), th.ravel(), psi.ravel(), m.reshape(-1, 6), strict=True):
        rz = np.array([[np.cos(s), -np.sin(s), 0], [np.sin(s), np.cos(s), 0], [0, 0, 1]])
        ry = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
        rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
        body = (rz @ ry @ rx).T @ v[:3]
        sl = np.r_[np.sign(body) * np.log1p(np.abs(body) / 0.05), np.sign(v[3:]) * np.log1p(np.abs(v[3:]) / 0.005)]
        out.append(np.clip(sl, -10, 10))
    return np.array(out).reshape(m.shape)


def test_the_memory_is_the_leaky_integral_of_the_observed_neighbourhood_error():
    """Under noisy, delayed sensing, a recursion over what each agent observed gives the memory the task
    keeps and the features its observation ends with, zero at reset."""
    cond = {"noise_position": 0.01, "noise_attitude": 0.002, "delay_steps": 2, "packet_loss": 0.2}
    env = parallel_env("paper", error_memory=T, conditions=cond)
    obs, _ = env.reset(seed=4)
    task, K = env.task, env.task.max_degree
    d, dt = task.obs_dim, env.scenario.dt
    assert all(np.all(o[-6:] == 0.0) for o in obs.values())
    m = np.zeros((len(env.agents), 6))
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs, *_ = env.step({a: rng.uniform(-0.3, 0.3, 6).astype(np.float32) for a in env.agents})
        raw = np.stack([obs[a][:d] for a in env.possible_agents]).astype(float)
        m = np.exp(-dt / T) * m + dt * _z(raw, K)
    np.testing.assert_allclose(task.memory[0], m, rtol=1e-9, atol=1e-12)
    seen = np.stack([obs[a][d:] for a in env.possible_agents])
    np.testing.assert_allclose(seen, _features(raw, m, K), rtol=1e-5, atol=1e-5)
    assert np.abs(seen).max() > 1.0  # (the test saw a memory, not zeros)
    obs, _ = env.reset(seed=5)
    assert np.all(task.memory == 0.0) and all(np.all(o[-6:] == 0.0) for o in obs.values())


def test_the_memory_follows_the_command_and_is_off_by_default():
    env = parallel_env("paper", action_mode="filter", error_memory=T)
    obs, _ = env.reset(seed=0)
    d = env.task.obs_dim
    assert obs["auv_0"].shape == (d + 6 + 6,) == env.observation_space("auv_0").shape
    u = np.full(6, 0.5, np.float32)
    obs, *_ = env.step({a: u for a in env.agents})
    np.testing.assert_allclose(obs["auv_0"][d : d + 6], 0.5 * -np.expm1(-0.01 / 0.2), rtol=1e-5)  # the command
    plain, _ = parallel_env("paper").reset(seed=0)
    assert plain["auv_0"].shape == (d,) and parallel_env("paper").task.error_memory == 0.0


def test_front_ends_pass_their_checkers_with_the_memory():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    parallel_api_test(parallel_env("paper", error_memory=T), num_cycles=30)
    env = gym.make("AUVFormation-v3", observation_type="body", error_memory=T, duration=0.5)
    check_env(env.unwrapped)
    assert env.observation_space.shape == (4 * (33 + 6),)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped)


def test_front_ends_agree_on_the_memory():
    """The ParallelEnv, the Gym joint view and the SB3 VecEnv hand each agent the same memory columns."""
    opts = {"scenario": "paper", "observation_type": "body", "error_memory": T}
    pz = parallel_env(**opts)
    gy = gym.make("AUVFormation-v3", **opts).unwrapped
    venv = FormationVecEnv(num_fleets=1, seed=7, **opts)
    o_pz, _ = pz.reset(seed=7)
    o_gy, _ = gy.reset(seed=7)
    o_v = venv.reset()
    rng = np.random.default_rng(1)
    for _ in range(25):
        a = rng.uniform(-1, 1, (4, 6)).astype(np.float32)
        o_pz, *_ = pz.step({ag: a[k] for k, ag in enumerate(pz.possible_agents)})
        o_gy, *_ = gy.step(a.reshape(-1))
        o_v, *_ = venv.step(a)
    mem = np.stack([o_pz[ag][-6:] for ag in pz.possible_agents])
    assert np.abs(mem).max() > 1.0
    np.testing.assert_array_equal(o_gy.reshape(4, -1)[:, -6:], mem)
    np.testing.assert_array_equal(o_v[:, -6:], mem)


def test_autoreset_keeps_the_ended_episodes_memory_in_its_final_observation():
    venv = FormationVecEnv(num_fleets=2, scenario="paper", observation_type="body", duration=0.05, error_memory=T)
    venv.reset()
    a = np.ones((venv.num_envs, 6), np.float32)
    for _ in range(4):
        obs, _, dones, infos = venv.step(a)
    assert not dones.any()
    before = venv.task.memory.copy()
    obs, _, dones, infos = venv.step(a)
    assert dones.all()
    final = np.stack([i["terminal_observation"] for i in infos])
    assert np.abs(final[:, -6:]).max() > 0.1 and np.all(obs[:, -6:] == 0.0)
    assert not np.allclose(before, 0.0) and np.all(venv.task.memory == 0.0)


@pytest.mark.parametrize(
    ("value", "match"),
    [(-1.0, r"error_memory .* is outside \[0, 10000\]"), (float("nan"), "error_memory .* must be finite"),
     ("5", "error_memory .*: expected a number"), (True, "error_memory .*: expected a number"),
     (1e5, r"error_memory .* is outside \[0, 10000\]")],
)  # fmt: skip
def test_bad_memory_options_are_named(value, match):
    with pytest.raises(ValueError, match=match):
        parallel_env("paper", error_memory=value)


@pytest.mark.parametrize("controller", [BioinspiredSMC, ConventionalSMC])
def test_controllers_refuse_an_env_with_a_memory(controller):
    with pytest.raises(ValueError, match="error_memory=2.0 .*build it with error_memory=0"):
        controller(parallel_env("paper", error_memory=T))


def test_a_checkpoint_records_and_requires_its_memory(tmp_path):
    """meta.json records error_memory; load_policy acts on the raw observation + memory as on the body
    features + memory, and refuses an env whose memory differs (a checkpoint recording none needs none)."""
    from stable_baselines3 import PPO

    from baselines.evaluation import save_best

    opts = {"error_memory": T, "action_mode": "filter"}
    venv = FormationVecEnv(num_fleets=1, scenario="paper", observation_type="body", **opts)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=32, seed=0, device="cpu")
    save_best(model, {"name": "t", "env": opts}, tmp_path, zip_name=None)
    meta = {"name": "t", "env_options": venv.task.interface_options()}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    assert meta["env_options"]["error_memory"] == T
    raw, body = parallel_env("paper", **opts), parallel_env("paper", observation_type="body", **opts)
    o_raw, o_body = raw.reset(seed=3)[0], body.reset(seed=3)[0]
    rng = np.random.default_rng(2)
    for _ in range(10):
        a = {ag: rng.uniform(-1, 1, 6).astype(np.float32) for ag in raw.agents}
        o_raw, o_body = raw.step(a)[0], body.step(a)[0]
    a_raw, a_body = load_policy(str(tmp_path), raw)(o_raw), load_policy(str(tmp_path), body)(o_body)
    feats = np.stack([o_body[ag] for ag in body.possible_agents])
    want = model.predict(feats, deterministic=True)[0]
    for k, ag in enumerate(raw.possible_agents):
        np.testing.assert_allclose(a_raw[ag], a_body[ag], atol=1e-5)
        np.testing.assert_allclose(a_body[ag], np.clip(want[k], -1, 1), atol=1e-5)
    for other in (0.0, 5.0):
        with pytest.raises(ValueError, match=f"trained on an env with .*error_memory = {T}"):
            load_policy(str(tmp_path), parallel_env("paper", **(opts | {"error_memory": other})))
    with pytest.raises(ValueError, match="trained on an env with .*error_memory = 0.0 .*this env: 2.0"):
        load_policy("scratch_thrusters", parallel_env("square4_bluerov2_lawnmower", action_type="thrusters",
                                                      action_mode="filter", action_tau=0.1, dt=0.05, substeps=5,
                                                      error_memory=T))  # fmt: skip
    desc = json.loads((tmp_path / "actor.json").read_text())
    assert desc["memory_inputs"] == 6 and desc["obs_dim"] == 33 + 6 + 6
    for bad in (3, True, "6"):
        (tmp_path / "actor.json").write_text(json.dumps(desc | {"memory_inputs": bad}))
        with pytest.raises(Exception, match="memory_inputs must be 0 or 6"):
            load_policy(str(tmp_path), raw)
    (tmp_path / "actor.json").write_text(json.dumps(desc | {"memory_inputs": 0}))
    with pytest.raises(Exception, match="obs_dim 45, but .* have 39"):
        load_policy(str(tmp_path), raw)
    (tmp_path / "actor.json").write_text(json.dumps(desc))
    meta["env_options"]["error_memory"] = "long"
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(Exception, match="env_options.error_memory must be a number of seconds"):
        load_policy(str(tmp_path), raw)


def test_an_actor_widened_for_the_memory_acts_as_before():
    """init_actor on a run with a memory: the new inputs' weights start at zero, so the model's action is
    the shipped actor's on the observation without them, whatever the memory holds."""
    from stable_baselines3 import PPO

    from agents.actor import read_actor
    from baselines.marl import load_actor_weights

    folder = "baselines/checkpoints/scratch_thrusters/seed_0"
    actor, _ = read_actor(__import__("pathlib").Path(folder))
    opts = {"action_type": "thrusters", "action_mode": "filter", "action_tau": 0.1, "observation_type": "body"}
    venv = FormationVecEnv(num_fleets=1, scenario="square4_bluerov2_lawnmower", error_memory=T, **opts)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=32, seed=0, device="cpu",
                policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}})  # fmt: skip
    with pytest.raises(ValueError, match="does not fit"):
        load_actor_weights(model, folder)
    load_actor_weights(model, folder, new_inputs=6)
    x = np.random.default_rng(0).uniform(-3, 3, (64, venv.observation_space.shape[0])).astype(np.float32)
    got = model.predict(x, deterministic=True)[0]
    np.testing.assert_allclose(got, np.clip(actor(x[:, :-6]), -1, 1), atol=1e-5)


def test_pilot_curves_reads_what_training_wrote_and_draws_it(tmp_path):
    """studies.pilot_curves: one line per pilot folder, the critic warm-up's repeated start left out, a lost
    evaluation kept as inf (drawn as an x), and a folder with no curve named."""
    from studies.pilot_curves import main, read_curves

    head = "agent_steps,wall_s,phase,formation_pos_rms,formation_pos_final,force_tv,return,steps_survived,score\n"
    (tmp_path / "A").mkdir()
    (tmp_path / "A" / "learning_curve.csv").write_text(
        head + "0,1,start,2.0,3,10,0,1200,1\n255,2,critic_warmup,2.0,3,10,0,1200,1\n1000,3,rl,inf,inf,inf,0,0,inf\n"
    )
    (tmp_path / "B").mkdir()
    (tmp_path / "B" / "learning_curve.csv").write_text(head + "0,1,start,5.0,3,20,0,1200,1\n")
    curves = read_curves(tmp_path)
    assert list(curves) == ["A", "B"] and curves["A"]["steps"] == [0.0, 0.001]
    assert curves["A"]["rms"][0] == 2.0 and curves["A"]["rms"][1] == float("inf")
    assert main([str(tmp_path)]) == 0 and (tmp_path / "curves.png").stat().st_size > 10_000
    with pytest.raises(SystemExit, match="no subfolder holds a learning_curve.csv"):
        main([str(tmp_path / "A")])
