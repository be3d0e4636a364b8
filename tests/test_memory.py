"""The memory policy: the privileged observation, the observation history, the checkpoint and its behaviour."""

import json
import shutil

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

from auv_formation_env import parallel_env  # noqa: E402
from auv_formation_env.envs.rollout import rollout, rollout_batch  # noqa: E402
from auv_formation_env.envs.task import FormationTask  # noqa: E402
from auv_formation_env.scenarios.conditions import Conditions  # noqa: E402
from auv_formation_env.scenarios.scenario import make_scenario  # noqa: E402
from baselines import CHECKPOINTS, load_policy  # noqa: E402
from baselines.actor import CheckpointError  # noqa: E402
from baselines.memory import History, MemoryPolicy, export_memory, extra_inputs, student_net  # noqa: E402

NOISE = Conditions(noise_position=0.05, noise_attitude=0.01, noise_velocity=0.02)
DELAY = Conditions(delay_steps=5)


@pytest.mark.parametrize("cond", [NOISE, DELAY, Conditions(packet_loss=0.3)], ids=["noise", "delay", "loss"])
def test_ideal_observations_are_what_ideal_conditions_show_and_change_nothing(cond):
    sc = make_scenario("paper")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, (30, 2, 4, 6))

    def run(peek: bool) -> tuple[FormationTask, np.ndarray]:
        t = FormationTask(sc.replace(conditions=cond), 2)
        t.reset(seeds=[0, 1])
        for a in actions:
            if peek:
                t.ideal_observations()
            t.step(a)
        return t, t.obs.copy()

    t, obs = run(peek=True)
    _, obs_no_peek = run(peek=False)
    np.testing.assert_array_equal(obs, obs_no_peek)  # no noise drawn, no message passed
    ideal = FormationTask(sc, 2)
    ideal.reset(seeds=[0, 1])
    for name in ("eta", "nu", "eta_dot", "t"):
        getattr(ideal.sim, name)[:] = getattr(t.sim, name)
    ideal.prev_action[:] = t.prev_action
    np.testing.assert_array_equal(t.ideal_observations(), ideal.observe())
    assert np.abs(t.ideal_observations() - obs).max() > 1e-3  # the agents' own view differs


#: the version the memory policy's results were flown on (it was trained on 1: the same observation)
V = 2


def test_history_stacks_oldest_first_and_refills_fresh_rows():
    h = History(3)
    f = lambda v: np.full((2, 1), float(v))  # noqa: E731 - two rows of one feature
    np.testing.assert_array_equal(h.push(f(1)), [[1, 1, 1], [1, 1, 1]])
    h.push(f(2))
    np.testing.assert_array_equal(h.push(f(3)), [[1, 2, 3], [1, 2, 3]])
    out = h.push(f(4), fresh=np.array([False, True]))
    np.testing.assert_array_equal(out, [[2, 3, 4], [4, 4, 4]])
    h.clear()
    np.testing.assert_array_equal(h.push(f(5)), [[5, 5, 5], [5, 5, 5]])


def test_shipped_memory_policy_loads_under_conditions_and_resets():
    env = parallel_env("paper", action_type="acceleration", conditions=DELAY.to_dict(), env_version=V)
    pol = load_policy("memory", env)
    assert isinstance(pol, MemoryPolicy) and pol.stack > 1
    obs, _ = env.reset(seed=0)
    a1 = pol(obs)
    for _ in range(5):
        obs, *_ = env.step(pol(obs))
    pol.reset()
    obs0, _ = env.reset(seed=0)
    for k, v in pol(obs0).items():  # a cleared memory acts as on a fresh episode
        np.testing.assert_array_equal(v, a1[k])
    with pytest.raises(ValueError, match="acceleration"):
        load_policy("memory", parallel_env("paper"))


def test_memory_policy_batched_is_one_at_a_time():
    sc = make_scenario("paper", duration=1.0, init_pos_noise=1.0).replace(conditions=NOISE)
    eps = rollout_batch(sc, lambda env: load_policy("memory", env), [3, 4], action_type="acceleration", env_version=V)
    env = parallel_env(sc, action_type="acceleration", env_version=V)
    one = rollout(env, load_policy("memory", env), seed=4)
    np.testing.assert_array_equal(eps[1].tau, one.tau)


def test_memory_checkpoint_problems_are_named(tmp_path):
    folder = tmp_path / "m"
    net = student_net(4, [8])
    export_memory(net, folder, 4, "m")
    desc = json.loads((folder / "actor.json").read_text())
    cases = (
        ({"stack": 3}, "obs_dim 132"),
        ({"stack": 0}, "stack must be"),
        ({"stack": 1.5}, "stack"),
        ({"inputs": ["wind"]}, "inputs must be"),
        ({"inputs": ["delay"]}, "and 1 inputs have 133"),
    )
    for change, match in cases:
        bad = tmp_path / f"bad{len(list(tmp_path.iterdir()))}"
        shutil.copytree(folder, bad)
        (bad / "actor.json").write_text(json.dumps(desc | change))
        with pytest.raises(CheckpointError, match=match):
            load_policy(str(bad), parallel_env("paper", action_type="acceleration"))
    pol = load_policy(str(folder), parallel_env("paper", action_type="acceleration"))
    x = np.random.default_rng(0).normal(size=(3, 4 * 33)).astype(np.float32)
    with torch.no_grad():
        expect = net(torch.as_tensor(x)).clamp(-1, 1).numpy()
    np.testing.assert_allclose(pol.actor(x), expect, atol=1e-5)  # the exported weights are the network's


def test_memory_policy_beats_the_bioinspired_controller_under_delay():
    """The result the memory policy is for, locked on one episode of the robustness study's setting."""
    sc = make_scenario("paper", init_pos_noise=1.0, init_att_noise=0.05).replace(conditions=DELAY)
    env = parallel_env(sc, action_type="acceleration", env_version=V)
    from agents import BioinspiredSMC
    from auv_formation_env.metrics import episode_metrics

    bio_env = parallel_env(sc, env_version=V)
    mem = episode_metrics(rollout(env, load_policy("memory", env), seed=0), t0=10.0)
    bio = episode_metrics(rollout(bio_env, BioinspiredSMC(bio_env), seed=0), t0=10.0)
    assert mem["formation_pos_rms"] < bio["formation_pos_rms"]


def test_memory_checkpoint_is_small_and_recorded():
    folder = CHECKPOINTS / "memory"
    sel = json.loads((folder / "selected.json").read_text())
    meta = json.loads((folder / sel["seed_folder"] / "meta.json").read_text())
    assert meta["algo"] == "dagger" and meta["stack"] > 1 and "command" in meta
    assert (folder / sel["seed_folder"] / "actor.safetensors").stat().st_size < 2 * 2**20


def test_extra_inputs_are_the_agents_own_link_weights_and_the_nominal_delay():
    env = parallel_env("ring6_hexagon_helix", conditions={"delay_steps": 5})
    obs, _ = env.reset(seed=0)
    x = extra_inputs(np.stack([obs[a] for a in env.agents]), ("delay", "degree", "pinning"), 5)
    np.testing.assert_allclose(x[:, 0], 0.5)  # 5 steps / 10
    np.testing.assert_allclose(x[:, 1], 2.0)  # a ring: two neighbours of weight 1 each
    np.testing.assert_allclose(x[:, 2], [1, 0, 0, 1, 0, 0])  # agents 0 and 3 pinned
    with pytest.raises(ValueError, match="unknown inputs"):
        MemoryPolicy(None, parallel_env("paper", action_type="acceleration"), 2, inputs=("wind",))
