"""Benchmark task splits: deterministic, prefix-stable, disjoint, the extrapolation split outside the
training ranges, every task a valid scenario, bad input named at the boundary."""

import numpy as np
import pytest

from auv_formation_env import SPLIT_NAMES, parallel_env, task_split
from auv_formation_env.scenarios.splits import (
    BLUEROV2_EXTRAPOLATION,
    BLUEROV2_IN_RANGE,
    EXTRAPOLATION,
    IN_RANGE,
    VEHICLE_SPLITS,
)


def _speed(sc):
    t = sc.trajectory.to_dict()
    if t["kind"] == "line":
        return float(np.linalg.norm(t["velocity"]))
    return t.get("speed")


def test_same_arguments_same_tasks_and_prefix_stable():
    a, b = task_split("test", 12), task_split("test", 12)
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b]
    assert [s.to_dict() for s in task_split("test", 5)] == [s.to_dict() for s in a[:5]]
    assert [s.name for s in a[:2]] == ["test_0_0", "test_0_1"]
    assert [s.to_dict() for s in task_split("test", 4, seed=1)] != [s.to_dict() for s in a[:4]]


def test_splits_are_disjoint_draws():
    seen = {}
    for name in SPLIT_NAMES:
        for sc in task_split(name, 30):
            d = sc.to_dict()
            d.pop("name")
            key = repr(d)
            assert key not in seen, f"{sc.name} repeats {seen[key]}"
            seen[key] = sc.name


def test_the_splits_vary_what_a_formation_task_varies():
    tasks = task_split("train", 60)
    assert len({s.trajectory.kind for s in tasks}) == 6
    assert {s.n_agents for s in tasks} <= set(range(1, 9)) and len({s.n_agents for s in tasks}) >= 6
    masses = [v.mass for s in tasks for v in s.vehicles]
    assert 0.8 * 20.0 - 1e-9 <= min(masses) and max(masses) <= 1.25 * 20.0 + 1e-9 and np.std(masses) > 1.0
    lines = [s for s in tasks if s.trajectory.kind == "line"]
    headings = {round(float(np.arctan2(*s.trajectory.to_dict()["velocity"][1::-1])), 1) for s in lines}
    assert len(headings) >= 5  # lines in many directions, not one reference


def test_extrapolation_lies_outside_the_training_ranges():
    assert EXTRAPOLATION.n_agents[0] > IN_RANGE.n_agents[1]
    assert EXTRAPOLATION.speed[0] >= IN_RANGE.speed[1] and EXTRAPOLATION.radius[1] <= IN_RANGE.radius[0]
    assert EXTRAPOLATION.mass_scale[0] >= IN_RANGE.mass_scale[1]
    assert EXTRAPOLATION.init_pos_noise[0] >= IN_RANGE.init_pos_noise[1]
    for sc in task_split("test_extrapolation", 20):
        assert 9 <= sc.n_agents <= 12
        assert sc.trajectory.kind != "paper" and _speed(sc) >= 2.0 - 1e-6
        assert all(v.mass >= 1.25 * 20.0 - 1e-9 for v in sc.vehicles)


def test_every_task_runs():
    for name in SPLIT_NAMES:
        for sc in task_split(name, 3):
            env = parallel_env(sc.replace(duration=0.5))
            obs, _ = env.reset(seed=0)
            while env.agents:
                obs, _, term, _, _ = env.step({a: np.zeros(6, np.float32) for a in env.agents})
            assert not any(term.values()) and all(np.isfinite(o).all() for o in obs.values())


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("training", 3), "task_split: name must be one of"),
        (("test", -1), "task_split: n must be"),
        (("test", 2.5), "task_split: n must be"),
        (("test", True), "task_split: n must be"),
        (("test", 3, -2), "task_split: seed must be"),
        (("test", 3, 10**7), "task_split: seed must be"),
        (("test", 3, 0, "bluerov2"), "task_split: vehicle must be one of \\['paper', 'bluerov2_heavy'\\]"),
    ],
)
def test_bad_arguments_are_named(args, match):
    with pytest.raises(ValueError, match=match):
        task_split(*args)


# --- the BlueROV2 Heavy's splits ---------------------------------------------------------------------
def _rov(name, n):
    return task_split(name, n, vehicle="bluerov2_heavy")


def test_bluerov2_splits_are_deterministic_disjoint_and_apart_from_the_papers():
    a = _rov("test", 6)
    assert [s.to_dict() for s in a] == [s.to_dict() for s in _rov("test", 6)]
    assert [s.to_dict() for s in _rov("test", 2)] == [s.to_dict() for s in a[:2]]
    assert [s.name for s in a[:2]] == ["bluerov2_test_0_0", "bluerov2_test_0_1"]
    bases = [base for splits in VEHICLE_SPLITS.values() for _, base in splits.values()]
    assert len(set(bases)) == len(bases) and all(b % 1_000_000 == 0 for b in bases)  # no stream shared
    seen = {}
    for name in SPLIT_NAMES:
        for sc in _rov(name, 20):
            d = sc.to_dict()
            d.pop("name")
            assert repr(d) not in seen, f"{sc.name} repeats {seen[repr(d)]}"
            seen[repr(d)] = sc.name


def test_bluerov2_tasks_draw_what_the_vehicle_meets():
    """2-8 BlueROV2 Heavy vehicles with thrusters, at most 0.7 m/s, currents of 0-0.3 m/s from every
    heading with a variation, 14.8-16 V, fresh and sea water, a trimmed model uncertainty, 50 Hz."""
    tasks = _rov("train", 40)
    assert {s.n_agents for s in tasks} <= set(range(2, 9)) and len({s.n_agents for s in tasks}) >= 5
    assert len({s.trajectory.kind for s in tasks}) == 5 and all(_speed(s) <= 0.7 + 1e-6 for s in tasks)
    assert all(_speed(s) + np.linalg.norm(s.conditions.current) <= 0.8 + 1e-3 for s in tasks)  # the envelope
    assert all(s.dt == 0.02 and s.tau_max == 130.0 and s.vehicles[0].n_thrusters == 8 for s in tasks)
    current = np.array([s.conditions.current for s in tasks])
    speed = np.linalg.norm(current, axis=1)
    assert speed.max() <= 0.3 + 1e-3 and speed.min() < 0.05 and speed.max() > 0.25 and np.all(current[:, 2] == 0)
    heading = np.arctan2(current[:, 1], current[:, 0])
    assert np.histogram(heading, bins=4, range=(-np.pi, np.pi))[0].min() >= 4  # every quarter of the compass
    assert all(
        0 <= s.conditions.current_variation <= 0.05 and 0 <= s.conditions.model_uncertainty <= 0.1 for s in tasks
    )
    forward = {round(t.max_forward, 6) for s in tasks for v in s.vehicles for t in v.thrusters}
    t200 = __import__("auv_formation_env.physics.t200", fromlist=["t200_limits"])
    lo, hi = t200.t200_limits(14.8)[0], t200.t200_limits(16.0)[0]
    assert min(forward) >= lo - 1e-6 and max(forward) <= hi + 1e-6 and len(forward) > 20  # per-vehicle voltages
    buoyancy = {round(v.buoyancy, 3) for s in tasks for v in s.vehicles}
    assert len(buoyancy) == 2  # fresh and sea water


def test_bluerov2_extrapolation_lies_outside_the_training_ranges():
    x, r = BLUEROV2_EXTRAPOLATION, BLUEROV2_IN_RANGE
    assert x.n_agents[0] > r.n_agents[1] and x.speed[0] >= r.speed[1] and x.radius[1] <= r.radius[0]
    assert (
        x.current[0] >= r.current[1]
        and x.voltage[1] <= r.voltage[0]
        and x.model_uncertainty[0] >= r.model_uncertainty[1]
    )
    for sc in _rov("test_extrapolation", 8):
        assert 9 <= sc.n_agents <= 12 and _speed(sc) >= 0.7 - 1e-6
        assert np.linalg.norm(sc.conditions.current) >= 0.3 - 1e-3


def test_every_bluerov2_task_runs_and_its_controllers_take_the_vehicles_gains():
    from agents import BioinspiredSMC
    from agents.smc import VEHICLE_GAINS

    for name in SPLIT_NAMES:
        for sc in _rov(name, 2):
            env = parallel_env(sc.replace(duration=0.5))
            assert BioinspiredSMC(env).B == VEHICLE_GAINS["bluerov2_heavy"]["bioinspired"]["B"]
            obs, _ = env.reset(seed=0)
            while env.agents:
                obs, _, term, _, _ = env.step({a: np.zeros(6, np.float32) for a in env.agents})
            assert not any(term.values()) and all(np.isfinite(o).all() for o in obs.values())
            assert parallel_env(sc, action_type="thrusters").task.action_dim == 8


def test_a_scenario_file_may_give_a_vehicles_water_and_voltage():
    """(0.16 refused ``water`` and ``voltage`` in a scenario file's vehicle table as unknown keys.)"""
    from auv_formation_env import Scenario

    sc = _rov("train", 1)[0]
    d = sc.to_dict()
    d["vehicles"] = [{"preset": "bluerov2_heavy", "water": "sea", "voltage": 15.0}] * sc.n_agents
    assert Scenario.from_dict(d).vehicles[0].n_thrusters == 8
    d["vehicles"][0] = {"preset": "bluerov2_heavy", "voltag": 15.0}
    with pytest.raises(ValueError, match=r"vehicles\[0\]\.voltag \(did you mean 'voltage'\?\)"):
        Scenario.from_dict(d)
