"""Benchmark task splits: deterministic, prefix-stable, disjoint, the extrapolation split outside the
training ranges, every task a valid scenario, bad input named at the boundary."""

import numpy as np
import pytest

from auv_formation_env import SPLIT_NAMES, parallel_env, task_split
from auv_formation_env.scenarios.splits import EXTRAPOLATION, IN_RANGE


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
    ],
)
def test_bad_arguments_are_named(args, match):
    with pytest.raises(ValueError, match=match):
        task_split(*args)
