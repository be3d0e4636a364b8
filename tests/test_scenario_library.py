"""Scenario description: presets, files, round trips, and every way to misconfigure one."""

import itertools

import gymnasium as gym
import numpy as np
import pytest

import auv_formation_env  # noqa: F401  (registers the Gymnasium id)
from auv_formation_env import Formation, Scenario, parallel_env
from auv_formation_env.scenarios.conditions import Conditions
from auv_formation_env.scenarios.scenario import PRESETS, make_scenario
from auv_formation_env.scenarios.trajectory import TRAJECTORIES, Lawnmower, WaypointPath, trajectory_from_dict

SPEC = """
name = "mini"
n_agents = 5
duration = 3.0
init_pos_noise = 0.5

[graph]
preset = "ring"
pinned = [0, 2]

[formation]
preset = "polygon"
spacing = 4.0

[trajectory]
kind = "line"
velocity = [1.0, 0.5, 0.0]

[conditions]
packet_loss = 0.1
"""


def base_spec() -> dict:
    return {
        "n_agents": 4,
        "graph": {"preset": "path", "pinned": [0]},
        "formation": {"preset": "square", "spacing": 10.0},
        "trajectory": {"kind": "paper"},
    }


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_round_trips_exactly(name):
    sc = make_scenario(name)
    d = sc.to_dict()
    again = Scenario.from_dict(d)
    assert again.to_dict() == d
    np.testing.assert_array_equal(again.graph.adjacency, sc.graph.adjacency)
    np.testing.assert_array_equal(again.formation.offsets, sc.formation.offsets)
    np.testing.assert_array_equal(again.initial_eta, sc.initial_eta)
    assert again.conditions == sc.conditions
    t = np.linspace(0, sc.duration, 7)
    for a, b in zip(again.trajectory(t), sc.trajectory(t), strict=True):
        np.testing.assert_array_equal(a, b)


def test_toml_yaml_and_envs_accept_files(tmp_path):
    path = tmp_path / "mini.toml"
    path.write_text(SPEC)
    sc = Scenario.from_file(path)
    assert (sc.name, sc.n_agents, sc.conditions.packet_loss) == ("mini", 5, 0.1)
    np.testing.assert_array_equal(sc.graph.pinning, [1, 0, 1, 0, 0])
    sc.to_file(tmp_path / "mini.yaml")
    assert Scenario.from_file(tmp_path / "mini.yaml").to_dict() == sc.to_dict()
    for spec in (str(path), path, sc, "ring6_hexagon_helix"):
        env = parallel_env(scenario=spec)
        obs, _ = env.reset(seed=0)
        assert len(obs) == env.unwrapped.scenario.n_agents
        genv = gym.make("AUVFormation-v2", scenario=spec)
        o, _ = genv.reset(seed=0)
        assert o.shape == genv.observation_space.shape


def test_graph_presets_and_weighted_edges():
    for preset, edges in (("path", 4), ("ring", 5), ("star", 4), ("complete", 10)):
        d = base_spec() | {"n_agents": 5, "graph": {"preset": preset, "pinned": [1]}, "formation": {"preset": "line"}}
        g = Scenario.from_dict(d).graph
        assert len(g.edges()) == edges and g.pinning[1] == 1
    a = Scenario.from_dict(base_spec() | {"graph": {"preset": "random", "seed": 7, "pinned": [0]}}).graph
    b = Scenario.from_dict(base_spec() | {"graph": {"preset": "random", "seed": 7, "pinned": [0]}}).graph
    np.testing.assert_array_equal(a.adjacency, b.adjacency)
    w = Scenario.from_dict(
        base_spec() | {"graph": {"edges": [[0, 1, 0.5], [1, 2], [2, 3, 2.0]], "pinning": [2, 0, 0, 0]}}
    )
    assert w.graph.adjacency[0, 1] == 0.5 and w.graph.adjacency[2, 3] == 2.0 and w.graph.pinning[0] == 2


@pytest.mark.parametrize(
    "preset,n",
    [
        ("square", 4),
        ("polygon", 6),
        ("circle", 5),
        ("line", 3),
        ("wedge", 5),
        ("tetrahedron", 4),
        ("octahedron", 6),
        ("cube", 8),
    ],
)
def test_formation_presets_have_the_spacing(preset, n):
    c = Formation.preset(preset, n, spacing=7.0).offsets[:, :3]
    d = np.linalg.norm(c[:, None] - c[None], axis=-1)[np.triu_indices(n, 1)]
    assert d.min() == pytest.approx(7.0, rel=1e-9) if preset != "wedge" else d.min() >= 7.0 - 1e-9
    if preset in ("tetrahedron", "octahedron", "cube"):
        assert np.ptp(c[:, 2]) > 0  # really 3-D
    np.testing.assert_allclose(c.mean(axis=0), 0.0, atol=1e-12)


@pytest.mark.parametrize("kind", sorted(TRAJECTORIES))
def test_trajectory_derivatives_are_analytic(kind):
    traj = trajectory_from_dict({"kind": kind})
    t = np.linspace(0.05, 90, 4001)
    h = 1e-5
    p, v, a = traj(t)
    fd_v = (traj(t + h)[0] - traj(t - h)[0]) / (2 * h)
    fd_a = (traj(t + h)[1] - traj(t - h)[1]) / (2 * h)
    # the lawnmower's acceleration jumps where a leg meets a turn: compare away from those instants
    smooth = np.all(np.abs(fd_a - a) < 1e-3, axis=-1)
    assert smooth.mean() > 0.99
    np.testing.assert_allclose(fd_v, v, atol=1e-5)
    np.testing.assert_allclose(fd_a[smooth], a[smooth], atol=1e-4)


def test_lawnmower_geometry():
    lm = Lawnmower(start=(0, 0, 5), leg_length=40, spacing=10, speed=2)
    t = np.linspace(0, 300, 30001)
    p, v, a = lm(t)
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 2.0, atol=1e-12)  # constant speed
    assert p[:, 0].min() >= -5 - 1e-9 and p[:, 0].max() <= 45 + 1e-9  # turns of radius 5 beyond the legs
    np.testing.assert_allclose(p[:, 2], 5.0)
    assert np.all(np.diff(p[:, 1]) >= -1e-12)  # always progressing across the survey area


def test_waypoint_path_passes_waypoints_at_rest_ends():
    w = [[0, 0, 0], [10, 5, 2], [20, 0, 4]]
    wp = WaypointPath(waypoints=tuple(map(tuple, w)), times=(0.0, 8.0, 20.0))
    p, v, _ = wp(np.array([0.0, 8.0, 20.0, 30.0]))
    np.testing.assert_allclose(p[:3, :3], w, atol=1e-12)
    np.testing.assert_allclose(v[[0, 2, 3], :3], 0.0, atol=1e-12)  # clamped, then holding the last point
    np.testing.assert_allclose(p[3, :3], w[-1], atol=1e-12)


def test_per_agent_vehicles_and_initial_poses():
    spec = base_spec() | {"vehicles": [{"mass": 20.0}, {"mass": 25.0}, {"mass": 30.0}, {"mass": 35.0}]}
    sc = Scenario.from_dict(spec)
    assert [v.mass for v in sc.vehicles] == [20.0, 25.0, 30.0, 35.0]
    # default: each vehicle at its place in the formation at t = 0
    np.testing.assert_allclose(sc.initial_eta, sc.trajectory(0.0)[0][None] + sc.formation.offsets)
    # randomised within the ranges, from the env's seed
    env = parallel_env(sc.replace(init_pos_noise=2.0, init_att_noise=0.1))
    starts = []
    for seed in (0, 0, 1):
        env.reset(seed=seed)
        starts.append(env.unwrapped.task.sim.eta[0].copy())
    np.testing.assert_array_equal(starts[0], starts[1])
    assert not np.allclose(starts[0], starts[2])
    dev = starts[2] - sc.initial_eta
    assert np.abs(dev[:, :3]).max() <= 2.0 and np.abs(dev[:, 3:]).max() <= 0.1


# ---------------------------------------------------------------------------
# bad input: one case each, the error names the field and the problem
# ---------------------------------------------------------------------------
BAD = {
    "unknown key": ({"colour": "red"}, "unknown key.*colour"),
    "unknown graph key": ({"graph": {"preset": "path", "pinned": [0], "wieght": 1}}, "unknown key.*graph.wieght"),
    "unknown trajectory key": ({"trajectory": {"kind": "helix", "radius": 5, "sped": 1}}, "unknown key.*sped"),
    "unknown conditions key": (
        {"conditions": {"delay": 2}},
        "unknown key.*conditions.delay .did you mean .delay_steps",
    ),
    "wrong type": ({"duration": "long"}, "duration: expected a number, got str"),
    "wrong type in graph": ({"graph": {"edges": "0-1", "pinning": [1, 0, 0, 0]}}, "graph.edges must be a list"),
    "wrong n_agents type": ({"n_agents": "four"}, "n_agents: expected an integer, got str"),
    "negative weight": (
        {"graph": {"edges": [[0, 1, -1.0], [1, 2], [2, 3]], "pinning": [1, 0, 0, 0]}},
        "negative",
    ),
    "disconnected graph": ({"graph": {"edges": [[0, 1], [2, 3]], "pinning": [1, 0, 0, 0]}}, "disconnected"),
    "no pinned agent": ({"graph": {"preset": "path", "pinned": []}}, "pinn"),
    "edges without pinning": ({"graph": {"edges": [[0, 1], [1, 2], [2, 3]]}}, "an edge list needs pinned"),
    "pinned and pinning": ({"graph": {"preset": "path", "pinned": [0], "pinning": [1, 0, 0, 0]}}, "not both"),
    "offsets do not match N": (
        {"formation": {"offsets": [[0, 0, 0], [1, 0, 0]]}},
        "formation.offsets has 2 rows for 4",
    ),
    "preset does not match N": ({"formation": {"preset": "cube"}}, "'cube' has 8 agents, the scenario has 4"),
    "unknown graph preset": ({"graph": {"preset": "mesh", "pinned": [0]}}, "unknown preset 'mesh'; known presets are"),
    "unknown formation preset": ({"formation": {"preset": "blob"}}, "unknown preset 'blob'; known presets are"),
    "unknown trajectory kind": ({"trajectory": {"kind": "spiral"}}, "unknown kind 'spiral'; known kinds are"),
    "bad condition value": ({"conditions": {"packet_loss": 1.5}}, "packet_loss is a probability"),
    "negative condition": ({"conditions": {"noise_position": -0.1}}, "noise_position must be >= 0"),
    "fractional delay": ({"conditions": {"delay_steps": 1.5}}, "delay_steps: expected an integer"),
    "bad initial pose": ({"initial_eta": "random"}, "initial_eta is an .N, 6. array or 'formation'"),
    "missing formation": (None, "missing required key 'formation'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_misconfigured_scenario_names_the_problem(case):
    change, match = BAD[case]
    spec = base_spec()
    if change is None:
        del spec["formation"]
    else:
        spec.update(change)
    with pytest.raises(ValueError, match=match):
        Scenario.from_dict(spec)


def test_unknown_preset_lists_known_ones():
    with pytest.raises(ValueError, match=r"unknown scenario preset 'nope'; known presets are \[.*ring6_hexagon_helix"):
        parallel_env("nope")


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="scenario file not found: .*absent.toml"):
        parallel_env(str(tmp_path / "absent.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = = 3")
    with pytest.raises(ValueError, match="bad.toml.*cannot be parsed"):
        Scenario.from_file(bad)
    wrong = tmp_path / "field.yaml"
    wrong.write_text("graph: {preset: path, pinned: [0]}\nformation: {preset: line}\nn_agents: 3\ndt: -1\n")
    with pytest.raises(ValueError, match="field.yaml.*dt must be a positive number"):
        Scenario.from_file(wrong)
    txt = tmp_path / "s.txt"
    txt.write_text("")
    with pytest.raises(ValueError, match="use a .toml, .yaml or .yml file"):
        Scenario.from_file(txt)


def test_conditions_dataclass_is_validated_directly():
    with pytest.raises(ValueError, match=r"current \(Earth frame, m/s\) must have shape \[3\]"):
        Conditions(current=(0.1, 0.2))
    with pytest.raises(ValueError, match="current_time_constant must be > 0"):
        Conditions(current_time_constant=0.0)
    with pytest.raises(ValueError, match="model_uncertainty is a fraction"):
        Conditions(model_uncertainty=1.0)
    with pytest.raises(ValueError, match="conditions must be a Conditions"):
        Scenario.paper(conditions={"delay_steps": 1})


def test_all_condition_combinations_construct():
    fields = ["model_uncertainty", "current_variation", "random_force", "noise_position", "delay_steps", "packet_loss"]
    vals = {
        "model_uncertainty": 0.1,
        "current_variation": 0.05,
        "random_force": 1.0,
        "noise_position": 0.01,
        "delay_steps": 2,
        "packet_loss": 0.2,
    }
    for k in range(len(fields) + 1):
        for combo in itertools.combinations(fields, k):
            c = Conditions(**{f: vals[f] for f in combo})
            assert c.is_ideal == (k == 0)
            assert Conditions.from_dict(c.to_dict()) == c


def test_conditions_as_a_table_of_overrides():
    """Training configs pass [env.conditions] as a plain table."""
    pytest.importorskip("stable_baselines3")
    from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

    venv = FormationVecEnv(num_fleets=2, conditions={"packet_loss": 0.2, "delay_steps": 1}, seed=0)
    assert venv.scenario.conditions == Conditions(packet_loss=0.2, delay_steps=1)
    with pytest.raises(ValueError, match="Conditions: unknown key"):
        parallel_env(conditions={"lag": 1})


def test_readme_scenario_reference_is_a_valid_file(tmp_path):
    """The scenario page's file reference parses and builds (so the documentation cannot drift)."""
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "scenarios.md").read_text()
    block = text.split("## Scenario-file reference", 1)[1].split("```toml", 1)[1].split("```", 1)[0]
    path = tmp_path / "reference.toml"
    path.write_text(block)
    sc = Scenario.from_file(path)
    assert (sc.name, sc.n_agents, sc.trajectory.kind, sc.formation.n_agents) == ("my_mission", 6, "helix", 6)
    assert sc.vehicles[0].mass == 22.0 and sc.conditions.packet_loss == 0.1
    np.testing.assert_array_equal(np.flatnonzero(sc.graph.pinning), [0, 3])


def test_non_finite_reference_is_refused_and_never_observed():
    from auv_formation_env import Helix, PaperTrajectory

    with pytest.raises(ValueError, match="radius must be > 0"):
        Helix(radius=0.0)
    with pytest.raises(ValueError, match="non-finite or out-of-range reference pose at t = 0"):
        Scenario.paper(trajectory=PaperTrajectory(amplitude=float("nan")))

    class Broken(PaperTrajectory):  # a user trajectory that breaks down after the checked horizon
        def position(self, t):
            p, v, a = super().position(t)
            return np.where(t[..., None] > 25.0, np.nan, p), v, a

    with pytest.raises(ValueError, match="non-finite or out-of-range reference pose at t = 25.05"):
        Scenario.paper(trajectory=Broken(), duration=30.0)
    # within a 20 s scenario it passes the check; run it past its horizon by hand
    task = parallel_env(Scenario.paper(trajectory=Broken())).unwrapped.task
    task.reset(seeds=[0])
    task.sim.t[:] = 25.5
    res = task.step(np.zeros((1, 4, 6)))
    assert res.termination_code[0] == 2 and np.isfinite(res.obs).all() and np.isfinite(res.reward).all()


def test_every_key_and_condition_is_documented():
    """Every scenario-file key, section key, trajectory field and condition appears in the scenario page's reference."""
    from pathlib import Path

    from auv_formation_env.scenarios.scenario import _KNOWN_KEYS

    text = (Path(__file__).parents[1] / "docs" / "scenarios.md").read_text()
    ref = text.split("## Scenario-file reference", 1)[1].split("## Imperfect conditions", 1)[0]
    cond = text.split("## Imperfect conditions", 1)[1].split("\n## ", 1)[0]
    missing = [k for k in sorted(_KNOWN_KEYS) if k not in ref]
    missing += [
        k
        for k in ("preset", "pinned", "pinning", "seed", "extra_edge_prob", "edges", "spacing", "offsets")
        if k not in ref
    ]
    for cls in TRAJECTORIES.values():
        missing += [f"{cls.kind}.{f}" for f in cls.__dataclass_fields__ if not f.startswith("_") and f not in ref]
    missing += [f"conditions.{f}" for f in Conditions.__dataclass_fields__ if f"`{f}`" not in cond]
    assert not missing, missing


def test_a_file_with_several_typos_names_every_one_at_once(tmp_path):
    path = tmp_path / "typos.toml"
    path.write_text(
        'durationn = 30\n[graph]\npreset = "path"\npined = [0]\n[formation]\npreset = "line"\n'
        '[trajectory]\nkind = "helix"\nradus = 5\n[conditions]\npacket_los = 0.1\n'
    )
    with pytest.raises(ValueError) as exc:
        Scenario.from_file(path)
    msg = str(exc.value)
    for part in (
        "durationn (did you mean 'duration'?)",
        "graph.pined (did you mean 'pinned'?)",
        "trajectory.radus (did you mean 'radius'?)",
        "conditions.packet_los (did you mean 'packet_loss'?)",
    ):
        assert part in msg, (part, msg)
