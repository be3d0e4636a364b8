"""The boundary: sizes bounded before allocation, numbers range-checked, types and files named, no NaN out."""

import os
import time

import numpy as np
import pytest

from auv_formation_env import parallel_env, termination_reason
from auv_formation_env._fields import LIMITS, FieldError
from auv_formation_env.envs.task import FormationTask
from auv_formation_env.scenarios.scenario import Scenario

BASE = {
    "n_agents": 3,
    "graph": {"preset": "path"},
    "formation": {"preset": "line"},
    "trajectory": {"kind": "line", "start": [0.0, 0.0, 10.0], "velocity": [1.0, 0.0, 0.0]},
}


def _spec(**changes):
    return {**BASE, **changes}


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"n_agents": 10**9}, "n_agents = 1000000000 is above the limit 256"),
        ({"conditions": {"delay_steps": 10**9}}, "delay_steps = 1000000000 is above the limit 1000"),
        ({"substeps": 10**9}, "substeps = 1000000000 is above the limit 100"),
        ({"substeps": 10**20}, "substeps = 100000000000000000000 is above the limit 100"),
        ({"substeps": True}, "substeps: expected an integer, got bool"),
        ({"duration": 1e6, "dt": 1e-4}, "control steps is above the limit"),
        (
            {"trajectory": {"kind": "waypoints", "waypoints": [[float(k), 0.0, 0.0] for k in range(10_001)]}},
            "2 <= M <= 10000",
        ),  # fmt: skip
    ],
)
def test_sizes_are_bounded_before_anything_is_allocated(changes, match):
    start = time.perf_counter()
    with pytest.raises(ValueError, match=match):
        Scenario.from_dict(_spec(**changes))
    assert time.perf_counter() - start < 5.0  # refused at once, not after allocating or looping


def test_batch_memory_is_estimated_from_fleets_agents_and_delay():
    sc = Scenario.from_dict(_spec(n_agents=200, graph={"preset": "complete"}, conditions={"delay_steps": 1000}))
    with pytest.raises(ValueError, match=r"would need ~\d+\.\d GiB; the limit is 4 GiB"):
        FormationTask(sc, num_envs=64)
    with pytest.raises(ValueError, match="num_envs = 1000000 is above the limit 65536"):
        FormationTask(Scenario.from_dict(BASE), num_envs=10**6)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"dt": 1e-320}, "dt = 1e-320 s is below the limit"),
        ({"duration": 1e308}, r"duration = 1e\+308 is outside"),
        ({"init_pos_noise": 1e308}, r"init_pos_noise = 1e\+308 is outside \[0, 10000\]"),
        ({"trajectory": {"kind": "paper", "rate": 1e308}}, r"trajectory.rate = 1e\+308 is outside"),
        ({"graph": {"edges": [[0, float("inf")], [1, 2]], "pinned": [0]}}, r"graph.edges\[0\]\[1\].*got float inf"),
        ({"graph": {"edges": [[0, 1.5], [1, 2]], "pinned": [0]}}, r"graph.edges\[0\]\[1\].*expected an integer"),
        ({"graph": {"preset": "path", "pinned": [1.0]}}, "graph.pinned .agent index.: expected an integer"),
        ({"initial_nu": [[1e150] * 6] * 3}, "initial_nu: a value 1e.150 is beyond the limit 1000"),
        ({"tau_max": 2**70}, "tau_max = 1180591620717411303424 is outside"),
    ],
)
def test_numbers_are_range_checked_including_overflow(changes, match):
    with pytest.raises(ValueError, match=match):
        Scenario.from_dict(_spec(**changes))


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"formation": {"offsets": [[0, 0, 0], None, [1, 1, 1]]}}, r"formation.offsets: expected numbers, got list"),
        ({"vehicles": {"mass": None}}, "VehicleParams.mass: expected a number, got NoneType"),
        ({"trajectory": {"kind": "line", "velocity": None}}, "trajectory.velocity: expected numbers, got NoneType"),
        ({"trajectory": {"kind": []}}, r"trajectory: unknown kind \[\]"),
        ({"disturbance": {"amplitude": [[1.0] * 6] * 2}}, "disturbance's fields .* do not fit 3 agents"),
        (
            {"vehicles": [{"mass": 20.0}, {"mass": "heavy"}, {}]},
            r"vehicles\[1\]: VehicleParams.mass: expected a number",
        ),
        ({"graph": {"preset": ["path"]}}, "graph.preset must be a str"),
    ],
)
def test_wrong_types_name_their_field(changes, match):
    with pytest.raises(ValueError, match=match) as exc:
        Scenario.from_dict(_spec(**changes))
    for numpy_phrase in ("setting an array element", "ufunc", "unhashable", "cannot unpack", "broadcast"):
        assert numpy_phrase not in str(exc.value)


def test_a_field_error_is_both_value_and_type_error():
    with pytest.raises(FieldError) as exc:
        Scenario.from_dict(_spec(substeps="2"))
    assert isinstance(exc.value, ValueError) and isinstance(exc.value, TypeError)


def test_bad_files_name_the_file_and_the_problem(tmp_path):
    cases = {
        "latin1.toml": (b'name = "caf\xe9"\n', "not UTF-8 text"),
        "dup.yaml": (b"n_agents: 3\nn_agents: 4\n", "duplicate key 'n_agents'"),
        "deep.yaml": (b"x: " + b"[" * 5000 + b"]" * 5000 + b"\n", "cannot be parsed|nested too deeply"),
        "big.yaml": (b"# padding\n" * 120_000, "bytes is above the limit"),
    }
    for name, (content, match) in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(ValueError, match=match) as exc:
            Scenario.from_file(tmp_path / name)
        assert name in str(exc.value)
    (tmp_path / "folder.toml").mkdir()
    with pytest.raises(ValueError, match="folder.toml.*not a regular file"):
        Scenario.from_file(tmp_path / "folder.toml")
    if hasattr(os, "mkfifo"):
        os.mkfifo(tmp_path / "pipe.yaml")
        with pytest.raises(ValueError, match="pipe.yaml.*not a regular file"):  # and no blocking read
            Scenario.from_file(tmp_path / "pipe.yaml")


def test_no_nan_reaches_infos_or_state_after_a_non_finite_state():
    for level in ("force", "acceleration"):
        env = parallel_env("paper", action_type=level)
        env.reset(seed=0)
        env.task.sim.nu[0, 1, :] = np.nan  # what a blown-up integration leaves behind
        obs, rew, term, _, infos = env.step({a: np.zeros(6, np.float32) for a in env.agents})
        assert all(term.values())
        assert termination_reason(infos["auv_0"]["termination_code"]) == "non_finite_state"
        for info in infos.values():
            for key in ("e1", "e1_dot", "formation_error", "tau"):
                assert np.isfinite(info[key]).all(), (level, key)
        assert all(np.isfinite(o).all() for o in obs.values()) and all(np.isfinite(r) for r in rew.values())
        assert np.isfinite(env.state()).all()


def test_position_limit_is_measured_from_the_reference():
    far = _spec(trajectory={"kind": "line", "start": [20_000.0, 0.0, 10.0], "velocity": [1.5, 0.0, 0.0]})
    env = parallel_env(Scenario.from_dict(far))
    env.reset(seed=0)
    for _ in range(50):  # a survey 20 km out runs: the vehicles are on their slots
        _, _, term, _, _ = env.step({a: np.zeros(6, np.float32) for a in env.agents})
        assert not any(term.values())
    tight = Scenario.from_dict({**far, "position_limit": 5.0, "initial_eta": [[20_010.0, 0, 10, 0, 0, 0]] * 3})
    env = parallel_env(tight)
    env.reset(seed=0)
    _, _, term, _, infos = env.step({a: np.zeros(6, np.float32) for a in env.agents})
    assert all(term.values()) and termination_reason(infos["auv_0"]["termination_code"]) == "state_exploded"
    assert Scenario.from_dict(far).to_dict()["position_limit"] == 1e4
    with pytest.raises(ValueError, match="position_limit must be a positive number"):
        Scenario.from_dict({**far, "position_limit": 0.0})


def test_every_limit_is_in_the_limits_table():
    """Every limit of the package and of the checkpoint reader has a row of the limits table (the scenario
    page) with its value."""
    from baselines import actor

    readme = (__import__("pathlib").Path(__file__).parent.parent / "docs" / "scenarios.md").read_text()
    table = readme.split("| limit | value | bounds |", 1)[1].split("\n\n", 1)[0]
    rows = {"file_bytes": "file size", "batch_bytes": "batch memory", "magnitude": "magnitude", "dt_min": "magnitude",
            "episode_steps": "episode steps", "waypoints": "waypoints"}  # fmt: skip
    for name, (value, _) in LIMITS.items():
        shown = {"file_bytes": "1 MiB", "batch_bytes": "4 GiB", "magnitude": "1e9", "dt_min": "1e-5",
                 "reward_weight": "1e6"}.get(name, f"{int(value):,}")  # fmt: skip
        row = next((ln for ln in table.splitlines() if rows.get(name, f"`{name}`") in ln), "")
        assert shown in row, (name, row)
    for label, value in (
        ("checkpoint JSON", "1 MiB" if actor.MAX_JSON_BYTES == 1 << 20 else None),
        ("safetensors header", f"{actor.MAX_HEADER_BYTES:,} bytes"),
        ("actor layers", f"{actor.MAX_LAYERS}"),
        ("actor width", f"{actor.MAX_WIDTH:,}"),
        ("actor weights file", f"{actor.MAX_FILE_BYTES >> 20} MiB"),
        ("observation history", f"{actor.MAX_STACK}"),
    ):
        row = next((ln for ln in table.splitlines() if ln.startswith(f"| {label} |")), "")
        assert value and value in row, (label, row)
