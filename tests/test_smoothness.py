"""The env's smoothness options: rate actions (the action changes a bounded command), the agent's own last
command in its observation; every front end, bad input named, controllers refusing what they cannot drive."""

import json
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import auv_formation_env
from agents import BioinspiredSMC, ConventionalSMC
from auv_formation_env import parallel_env
from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

RATE = {"dt": 0.05, "substeps": 5, "action_type": "acceleration", "action_mode": "rate", "action_rate": 2.0}


def test_rate_actions_integrate_a_bounded_command():
    env = parallel_env("paper", **RATE)
    obs, _ = env.reset(seed=0)
    step = 2.0 * 0.05  # action_rate x dt
    assert np.all(obs["auv_0"][-6:] == 0.0)  # the command starts at zero
    expect = np.zeros(6)
    for a in (np.ones(6), np.ones(6), -np.ones(6), 5 * np.ones(6)):  # (5: clipped to 1 before integrating)
        obs, *_ = env.step({ag: a.astype(np.float32) for ag in env.agents})
        expect = np.clip(expect + step * np.clip(a, -1, 1), -1, 1)
        np.testing.assert_allclose(obs["auv_0"][-6:], expect, atol=1e-7)
        np.testing.assert_allclose(env.task.command[0, 0], expect)
    for _ in range(30):  # never beyond full scale
        obs, *_ = env.step({ag: np.ones(6, np.float32) for ag in env.agents})
    assert np.all(obs["auv_1"][-6:] == 1.0)
    obs, _ = env.reset(seed=1)
    assert np.all(env.task.command == 0.0) and np.all(obs["auv_1"][-6:] == 0.0)


def test_rate_mode_flies_the_force_it_commands():
    """At the force level the applied force is the integrated command times tau_max: a step of full rate
    action moves the force by action_rate x dt x tau_max, never more."""
    env = parallel_env("paper", action_mode="rate", action_rate=5.0)
    env.reset(seed=0)
    taus = []
    for _ in range(5):
        _, _, _, _, infos = env.step({ag: np.ones(6, np.float32) for ag in env.agents})
        taus.append(infos["auv_0"]["tau"].copy())
    d = np.diff(np.array(taus), axis=0)
    np.testing.assert_allclose(d, 5.0 * env.task.scenario.dt * env.task.tau_max, rtol=1e-9)


def test_observed_command_in_absolute_mode_is_the_clipped_action():
    env = parallel_env("paper", observe_action=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space("auv_0").shape == (env.task.obs_dim + 6,)
    a = np.array([0.3, -2.0, 0.0, 0.1, 0.9, -0.4], np.float32)
    obs, *_ = env.step({ag: a for ag in env.agents})
    np.testing.assert_allclose(obs["auv_2"][-6:], np.clip(a, -1, 1))
    space = env.observation_space("auv_0")
    assert np.all(space.low[-6:] == -1) and np.all(space.high[-6:] == 1) and space.contains(obs["auv_2"])


def test_front_ends_pass_their_checkers_with_the_options():
    parallel_api_test(parallel_env("paper", **RATE), num_cycles=30)
    env = gym.make("AUVFormation-v2", observation_type="body", **RATE)
    check_env(env.unwrapped)
    assert env.observation_space.shape == (4 * (33 + 6),)


def test_final_observation_carries_the_final_command():
    """With autoreset the ended episode's last observation keeps its own command, the new one starts at 0."""
    venv = FormationVecEnv(num_fleets=2, scenario="paper", observation_type="body", duration=0.03, **{
        k: v for k, v in RATE.items() if k not in ("dt", "substeps")})  # fmt: skip
    venv.reset()
    a = np.ones((venv.num_envs, 6), np.float32)
    for _ in range(2):
        obs, _, dones, infos = venv.step(a)
    assert not dones.any()
    obs, _, dones, infos = venv.step(a)
    assert dones.all()
    final = np.stack([i["terminal_observation"] for i in infos])
    np.testing.assert_allclose(final[:, -6:], 3 * 2.0 * 0.01)  # three steps of 0.02 (dt = 0.01 here)
    assert np.all(obs[:, -6:] == 0.0)
    assert venv.observation_space.shape == (39,)


def test_gym_vector_final_obs_has_the_command():
    env = gym.make_vec(
        "AUVFormation-v2",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        duration=0.02,
        observe_action=True,
        autoreset_mode="SAME_STEP",
    )
    env.reset(seed=0)
    a = np.full(env.action_space.shape, 0.5, np.float32)
    env.step(a)
    _, _, _, trunc, infos = env.step(a)
    assert trunc.all()
    final = infos["final_obs"].reshape(2, 4, -1)
    np.testing.assert_allclose(final[..., -6:], 0.5)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"action_mode": "delta"}, "action_mode must be one of"),
        ({"action_mode": "rate", "action_rate": 0.0}, "action_rate must be > 0"),
        ({"action_mode": "rate", "action_rate": float("nan")}, "action_rate"),
        ({"action_mode": "rate", "action_rate": -1}, "action_rate"),
        ({"action_mode": "rate", "observe_action": False}, "observe_action=False with action_mode='rate'"),
        ({"observe_action": "yes"}, "observe_action must be True, False or None"),
    ],
)
def test_bad_options_are_named(options, match):
    with pytest.raises(ValueError, match=match):
        parallel_env("paper", **options)


@pytest.mark.parametrize("controller", [BioinspiredSMC, ConventionalSMC])
def test_controllers_refuse_interfaces_they_cannot_drive(controller):
    with pytest.raises(ValueError, match="action_mode='rate'"):
        controller(parallel_env("paper", action_mode="rate"))
    with pytest.raises(ValueError, match="observe_action=True"):
        controller(parallel_env("paper", observe_action=True))
    with pytest.raises(ValueError, match="action_type='thrusters'"):
        controller(parallel_env("square4_bluerov2_lawnmower", action_type="thrusters"))


def test_registered_ids_take_the_options():
    env = gym.make("AUVFormationPaper20Hz-v2", action_mode="rate")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4 * (env.unwrapped.task.obs_dim + 6),)
    assert auv_formation_env.envs.options.ACTION_MODES == ("absolute", "rate", "filter")


def test_a_checkpoint_records_and_requires_its_interface(tmp_path):
    """meta.json's env_options hold what the actions and observations mean; load_policy refuses an env
    that differs in any of them, naming it, and acts on the raw observation + command as on the body one."""
    import json

    from stable_baselines3 import PPO

    from agents import load_policy
    from baselines.evaluation import save_best

    cfg = {"name": "t", "env": dict(RATE)}
    venv = FormationVecEnv(num_fleets=1, scenario="paper", observation_type="body", **RATE)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=32, seed=0, device="cpu")
    save_best(model, cfg, tmp_path, zip_name=None)
    meta = {"name": "t", "action_type": "acceleration", "env_options": venv.task.interface_options()}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    assert meta["env_options"]["action_mode"] == "rate" and meta["env_options"]["observe_action"] is True
    assert json.loads((tmp_path / "actor.json").read_text())["command_inputs"] == 6
    raw, body = parallel_env("paper", **RATE), parallel_env("paper", observation_type="body", **RATE)
    o_raw, _ = raw.reset(seed=3)
    o_body, _ = body.reset(seed=3)
    a_raw = load_policy(str(tmp_path), raw)(o_raw)
    a_body = load_policy(str(tmp_path), body)(o_body)
    for ag in a_raw:
        np.testing.assert_allclose(a_raw[ag], a_body[ag], atol=1e-5)
    for change, name in (({"action_mode": "absolute"}, "action_mode"), ({"dt": 0.01, "substeps": 1}, "dt"),
                         ({"action_rate": 4.0}, "action_rate")):  # fmt: skip
        with pytest.raises(ValueError, match=f"trained on an env with .*{name} = "):
            load_policy(str(tmp_path), parallel_env("paper", **(RATE | change)))


def test_filter_mode_is_the_exact_first_order_lag():
    """action_mode='filter': after k steps of a constant action u the command is u (1 - exp(-k dt / tau))."""
    env = parallel_env("paper", action_mode="filter", action_tau=0.05)
    env.reset(seed=0)
    u = np.array([0.8, -0.5, 0.2, 0.0, 1.0, -1.0], np.float32)
    for k in range(1, 8):
        obs, *_ = env.step({ag: u for ag in env.agents})
        np.testing.assert_allclose(obs["auv_0"][-6:], u * (1 - np.exp(-k * 0.01 / 0.05)), rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="action_tau must be > 0"):
        parallel_env("paper", action_mode="filter", action_tau=0.0)
    with pytest.raises(ValueError, match="observe_action=False with action_mode='filter'"):
        parallel_env("paper", action_mode="filter", observe_action=False)


@pytest.mark.parametrize("mode", ["rate", "filter"])
def test_sb3_checker_passes_with_the_smoothness_options(mode):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("AUVFormation-v2", observation_type="body", action_mode=mode, duration=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (SB3 warns on a space it cannot handle)
        sb3_check_env(env.unwrapped)


@pytest.mark.parametrize(("env", "observed"), [({"action_mode": "filter"}, True), ({"action_mode": "rate"}, True),
                                                ({}, False), ({"observe_action": True}, True)])  # fmt: skip
def test_an_exported_actor_knows_whether_it_reads_the_command(env, observed):
    from baselines.evaluation import observes_command

    assert observes_command({"env": env}) is observed


@pytest.mark.parametrize(("options", "columns"), [({"action_mode": "filter"}, True), ({}, False), (None, False)])
def test_an_export_of_an_older_run_reads_the_command_from_its_env_options(tmp_path, options, columns):
    """``python -m baselines.export`` of a run whose meta.json predates ``command_inputs`` (only its env
    options) gives the actor its command's columns, so that ``load_policy`` builds the features it trained on."""
    from stable_baselines3 import PPO

    from baselines.actor import export_actor

    env = gym.make("AUVFormation-v2", observation_type="body", duration=0.5)
    model = PPO("MlpPolicy", env.unwrapped, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [8]})
    meta = {"name": "old", "action_type": "force"} | ({} if options is None else {"env_options": options})
    export_actor(model, tmp_path, meta)
    desc = json.loads((tmp_path / "actor.json").read_text())
    assert desc["command_inputs"] == (desc["act_dim"] if columns else 0)  # one column per action
    export_actor(model, tmp_path, meta | {"command_inputs": 3})  # what training records wins
    assert json.loads((tmp_path / "actor.json").read_text())["command_inputs"] == 3


def test_every_committed_actor_reads_the_command_its_run_observed():
    """Each actor.json in the repository agrees with its run's env options on the command's columns (a
    pilot exported before the fix above could not be loaded)."""
    from baselines.actor import command_in_options

    root = Path(__file__).resolve().parents[1]
    checked = 0
    for actor in [*root.glob("baselines/checkpoints/**/actor.json"), *root.glob("docs/results/**/actor.json")]:
        meta = next((p / "meta.json" for p in (actor.parent, actor.parent.parent) if (p / "meta.json").exists()), None)
        if meta is None:
            continue
        desc, options = json.loads(actor.read_text()), json.loads(meta.read_text()).get("env_options")
        want = desc["act_dim"] if isinstance(options, dict) and command_in_options(options) else 0
        assert desc.get("command_inputs", 0) == want, actor.relative_to(root)
        checked += 1
    assert checked > 50
