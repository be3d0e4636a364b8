"""Bad input gets a clear error at the boundary."""

import gymnasium as gym
import numpy as np
import pytest

from auv_formation_env import CommGraph, Formation, Scenario, VehicleParams, parallel_env
from auv_formation_env.envs.sb3_vec_env import FormationVecEnv


def live_env():
    env = parallel_env()
    env.reset(seed=0)
    return env


def zeros(env):
    return {a: np.zeros(6) for a in env.agents}


@pytest.mark.parametrize(
    "adjacency, pinning, match",
    [
        (np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]]), [1, 0, 0], "disconnected"),
        (np.array([[0, 1], [1, 0]]), [0, 0], "no agent is pinned"),
        (np.array([[0, -1], [-1, 0]]), [1, 0], "negative weight"),
        (np.array([[0, 1], [0, 0]]), [1, 0], "symmetric"),
        (np.array([[1, 1], [1, 0]]), [1, 0], "self-loop"),
        (np.array([[0, 1, 1], [1, 0, 1]]), [1, 0], "square"),
        (np.array([[0, 1], [1, 0]]), [1, 0, 0], "one gain per agent"),
        (np.array([[0, np.nan], [np.nan, 0]]), [1, 0], "non-finite"),
        (np.array([[0, 1], [1, 0]]), [-1, 1], ">= 0"),
    ],
)
def test_bad_graph(adjacency, pinning, match):
    with pytest.raises(ValueError, match=match):
        CommGraph(adjacency, pinning)


def test_formation_graph_mismatch():
    with pytest.raises(ValueError, match="formation has 3 offsets but the graph has 4"):
        Scenario.paper(formation=Formation.polygon(3))


def test_bad_formation_shape():
    with pytest.raises(ValueError, match="offsets must be"):
        Formation(np.zeros((4, 2)))


def test_inconsistent_deltas():
    with pytest.raises(ValueError, match="contradicts"):
        Formation.from_deltas(3, {(0, 1): [1, 0, 0], (1, 2): [1, 0, 0], (0, 2): [5, 0, 0]})


def test_bad_vehicle():
    with pytest.raises(ValueError, match="mass"):
        VehicleParams(mass=-1)
    with pytest.raises(ValueError, match="Fossen's sign convention"):
        VehicleParams(damping_lin=(8, 10, 9))
    with pytest.raises(ValueError, match="inertia_reading"):
        VehicleParams(inertia_reading="other")


def test_bad_scenario_fields():
    with pytest.raises(ValueError, match="dt"):
        Scenario.paper(dt=-0.01)
    with pytest.raises(ValueError, match="initial_eta"):
        Scenario.paper(initial_eta=np.zeros((3, 6)))
    with pytest.raises(ValueError, match="pitch"):
        Scenario.paper(initial_eta=np.full((4, 6), 1.6))
    with pytest.raises(ValueError, match="unknown scenario preset 'nope'; known presets are"):
        parallel_env("nope")
    with pytest.raises(TypeError, match="unexpected keyword argument 'not_a_field'"):
        parallel_env(not_a_field=1)


@pytest.mark.parametrize(
    "make, owner",
    [
        (lambda **kw: parallel_env(**kw), "AUVFormationParallelEnv"),
        (lambda **kw: gym.make("AUVFormation-v2", **kw), "AUVFormationEnv"),
        (lambda **kw: gym.make_vec("AUVFormation-v2", 2, vectorization_mode="vector_entry_point", **kw),
         "AUVFormationVectorEnv"),
        (lambda **kw: FormationVecEnv(num_fleets=1, **kw), "FormationVecEnv"),
    ],
)  # fmt: skip
def test_unknown_options_are_worded_as_python_words_them(make, owner):
    """Python's own wording (TorchRL's GymEnv recognises it and retries without frameskip), the closest
    valid option, every unknown key at once, and every valid option, front-end keywords included."""
    with pytest.raises(TypeError, match=rf"{owner}\(\) got an unexpected keyword argument 'frameskip'") as err:
        make(frameskip=4)
    assert "reward_weights" in str(err.value) and "start_time_range" in str(err.value) and "dt" in str(err.value)
    with pytest.raises(TypeError, match=r"'action_typ' \(did you mean 'action_type'\?\); also unknown: 'zzz'"):
        make(action_typ="force", zzz=1)


def test_wrong_action_shape():
    env = live_env()
    acts = zeros(env)
    acts["auv_2"] = np.zeros(5)
    with pytest.raises(ValueError, match="auv_2"):
        env.step(acts)


def test_missing_and_unknown_agent():
    env = live_env()
    acts = zeros(env)
    del acts["auv_1"]
    with pytest.raises(ValueError, match=r"missing \['auv_1'\]"):
        env.step(acts)
    acts = zeros(env)
    acts["auv_9"] = np.zeros(6)
    with pytest.raises(ValueError, match=r"unknown \['auv_9'\]"):
        env.step(acts)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action(bad):
    env = live_env()
    acts = zeros(env)
    acts["auv_3"] = np.array([0, 0, bad, 0, 0, 0])
    with pytest.raises(ValueError, match="auv_3.*non-finite"):
        env.step(acts)


def test_gym_bad_actions():
    env = gym.make("AUVFormation-v2").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(23))
    a = np.zeros(24)
    a[4] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        env.step(a)


def test_bad_reward_weights_and_render_mode():
    with pytest.raises(ValueError, match="unknown key"):
        parallel_env(reward_weights={"nope": 1.0})
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env(render_mode="video")


@pytest.mark.parametrize("spelling", ["SAME_STEP", "SameStep", "same_step", "samestep"])
def test_autoreset_mode_in_any_of_gymnasiums_spellings(spelling):
    from gymnasium.vector import AutoresetMode

    venv = gym.make_vec("AUVFormation-v2", 2, vectorization_mode="vector_entry_point", autoreset_mode=spelling)
    assert venv.unwrapped.autoreset_mode == AutoresetMode.SAME_STEP
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        gym.make_vec("AUVFormation-v2", 2, vectorization_mode="vector_entry_point", autoreset_mode="same step later")


def test_step_before_reset_says_no_episode_has_started():
    env = parallel_env()
    with pytest.raises(RuntimeError, match="before reset\\(\\): no episode has started"):
        env.step({a: np.zeros(6, np.float32) for a in env.possible_agents})


@pytest.mark.parametrize(
    ("trajectory", "match"),
    [
        ({"kind": "lawnmower", "leg_length": 5e-324, "spacing": 5e-324, "speed": 1e9}, "leg or turn of no time"),
        ({"kind": "lawnmower", "leg_length": 60.0, "spacing": 1e-320, "speed": 1e8}, "leg or turn"),
        ({"kind": "waypoints", "waypoints": [[0, 0, 0], [10, 0, 0], [20, 5, 0]], "speed": 1e-320}, "times overflow"),
        ({"kind": "waypoints", "waypoints": [[0, 0, 0], [10, 0, 0]], "times": [0.0, float("inf")]}, "times must be"),
    ],
)
def test_degenerate_references_are_named_not_divided_by_zero(trajectory, match):
    """Fuzz findings: a ZeroDivisionError from the trajectory kernel, SciPy's 'x must contain only finite values'."""
    from auv_formation_env import Scenario

    d = Scenario.paper().to_dict()
    d["trajectory"] = trajectory
    with pytest.raises(ValueError, match=match):
        Scenario.from_dict(d)


def test_size_and_depth_limits_name_the_field():
    from auv_formation_env import Scenario

    d = Scenario.paper().to_dict()
    nest: dict = {"a": 1}
    for _ in range(40):
        nest = {"a": nest}
    d["conditions"] = nest
    with pytest.raises(ValueError, match=r"nested deeper than 32 levels \(in conditions\.a\)"):
        Scenario.from_dict(d)
    d = Scenario.paper().to_dict()
    d["initial_eta"] = [[0.0] * 6] * 3 + [[0] * 100_001]
    with pytest.raises(ValueError, match=r"more than 100000 values \(in initial_eta\)"):
        Scenario.from_dict(d)


@pytest.mark.parametrize("suffix", [".toml", ".yaml"])
def test_a_huge_integer_in_a_file_is_named_in_our_words(tmp_path, suffix):
    from auv_formation_env import Scenario

    path = tmp_path / f"s{suffix}"
    path.write_text(("duration = " if suffix == ".toml" else "duration: ") + "9" * 5000 + "\n")
    with pytest.raises(ValueError, match="an integer of more than 4300 digits") as info:
        Scenario.from_file(path)
    assert "set_int_max_str_digits" not in str(info.value)


def test_vecenv_get_attr_and_env_method_name_a_missing_attribute():
    from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

    venv = FormationVecEnv(num_fleets=1)
    assert venv.get_attr("num_fleets") == [1] * venv.num_envs
    with pytest.raises(AttributeError, match="FormationVecEnv.get_attr: the sub-environments have no attribute 'nope'"):
        venv.get_attr("nope")
    with pytest.raises(AttributeError, match="FormationVecEnv.env_method: .* no attribute 'nope'"):
        venv.env_method("nope")
    with pytest.raises(TypeError, match="is an attribute, not a method"):
        venv.env_method("num_fleets")


def test_drawing_without_matplotlib_says_which_extra_installs_it(monkeypatch):
    import builtins

    from auv_formation_env import parallel_env

    real = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name.split(".")[0] == "matplotlib":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    env = parallel_env("paper", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(ModuleNotFoundError, match=r"auv-formation-env\[plot\]"):
        env.render()
