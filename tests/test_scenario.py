"""The paper preset holds exactly the numbers of docs/model.md §2."""

import numpy as np

from auv_formation_env import CommGraph, Formation, Scenario, parallel_env
from auv_formation_env.envs.kernel import split_observation


def test_paper_preset_numbers():
    sc = Scenario.paper()
    assert sc.n_agents == 4 and sc.dt == 0.01 and sc.duration == 20.0 and sc.max_steps == 2000
    assert sc.tau_max == 300.0
    np.testing.assert_array_equal(sc.graph.adjacency, [[0, 1, 0, 0], [1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0]])
    np.testing.assert_array_equal(sc.graph.pinning, [1, 0, 0, 0])
    c = sc.formation.offsets
    np.testing.assert_array_equal(sc.formation.delta(0, 1), [0, 10, 0, 0, 0, 0])
    np.testing.assert_array_equal(sc.formation.delta(1, 2), [-10, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(sc.formation.delta(2, 3), [0, -10, 0, 0, 0, 0])
    np.testing.assert_array_equal(c[:, :2], [[-5, 5], [-5, -5], [5, -5], [5, 5]])
    np.testing.assert_array_equal(
        sc.initial_eta,
        [[3, 3, 3, 0.3, 0, 0.2], [2.5, 3.5, 3, 0.2, 0, 0.25], [2, 3, 3, 0.3, 0, 0.2], [3, 3, 2, 0.3, 0, 0.2]],
    )
    np.testing.assert_array_equal(sc.initial_nu, 0)
    t = np.array([0.0, 0.7, 3.0])
    pose, vel, acc = sc.trajectory(t)
    np.testing.assert_allclose(pose[:, :3], np.stack([30 - 30 * np.exp(-t), 5 * t, 2 * t], 1))
    np.testing.assert_allclose(vel[:, :3], np.stack([30 * np.exp(-t), 5 + 0 * t, 2 + 0 * t], 1))
    np.testing.assert_allclose(acc[:, :3], np.stack([-30 * np.exp(-t), 0 * t, 0 * t], 1))
    np.testing.assert_array_equal(pose[:, 3:], 0)
    d = sc.disturbance(t, 4)[:, 0]
    s, co = np.sin(t), np.cos(t)
    np.testing.assert_allclose(d, np.stack([2.5 * s, 2.5 * co, 2.5 * s, 0.5 * s, 0.5 * co, 0.5 * s], 1), atol=1e-15)
    v = sc.vehicles[0]
    assert v.mass == 20 and v.inertia == (20, 30, 35)
    assert v.damping_lin == (-8, -10, -9) and v.damping_rot == (-0.2, -0.25, -0.15)
    assert v.added_mass_lin == (-7, -8, -6) and v.added_mass_rot == (-20, -30, -35)
    assert all(x == v for x in sc.vehicles)


def test_trajectory_derivatives_analytic():
    from auv_formation_env import Helix, PaperTrajectory, StraightLine

    t = np.linspace(0.1, 10, 50)
    h = 1e-5
    for traj in (PaperTrajectory(), StraightLine(velocity=(1, 2, 3)), Helix(radius=7, speed=3, climb=0.5)):
        p, v, a = traj(t)
        np.testing.assert_allclose((traj(t + h)[0] - traj(t - h)[0]) / (2 * h), v, atol=1e-6)
        np.testing.assert_allclose((traj(t + h)[1] - traj(t - h)[1]) / (2 * h), a, atol=1e-6)


def test_dict_roundtrip():
    sc = Scenario.paper()
    again = Scenario.from_dict(sc.to_dict())
    assert again.to_dict() == sc.to_dict()


def test_observation_is_neighbour_local():
    """Moving a non-neighbour changes nothing an agent observes except via shared e1 (one hop)."""
    env = parallel_env()
    env.reset(seed=0)
    task = env.unwrapped.task
    base = task.obs.copy()
    task.sim.eta[0, 3, :3] += 5.0  # agent 3 (neighbour of 2 only)
    after = task.observe()
    # agent 0 is two hops from 3: its observation is unchanged
    np.testing.assert_array_equal(after[0, 0], base[0, 0])
    # agent 1 sees agent 3 only through agent 2's shared e1
    p0, p1 = split_observation(base[0, 1], 2), split_observation(after[0, 1], 2)
    np.testing.assert_array_equal(p0["neighbours"]["rel_pose"], p1["neighbours"]["rel_pose"])
    assert not np.array_equal(p0["neighbours"]["e1"][1], p1["neighbours"]["e1"][1])
    np.testing.assert_array_equal(p0["e1"], p1["e1"])


def test_split_observation_names():
    env = parallel_env()
    obs, _ = env.reset(seed=0)
    parts = env.unwrapped.split_observation(obs["auv_0"])
    sc = env.unwrapped.scenario
    np.testing.assert_allclose(parts["eta"], sc.initial_eta[0], rtol=1e-6)
    assert parts["pinning"] == 1.0
    assert parts["neighbours"]["mask"].tolist() == [1.0, 0.0]
    other = env.unwrapped.split_observation(obs["auv_2"])
    assert other["pinning"] == 0.0 and np.all(other["ref_pose"] == 0)
    np.testing.assert_allclose(other["neighbours"]["rel_pose"][0], sc.initial_eta[1] - sc.initial_eta[2], atol=1e-6)


def test_other_graph_sizes():
    sc = Scenario(graph=CommGraph.star(6), formation=Formation.polygon(6))
    env = parallel_env(sc)
    obs, _ = env.reset(seed=0)
    assert env.observation_space("auv_0").shape == (43 + 20 * 5,)
    assert len(obs) == 6


def test_a_vehicle_table_inside_a_scenario_may_start_from_a_preset():
    """docs/scenarios.md's form ``vehicles = {preset = "bluerov2_heavy", ...}`` in a scenario dict (it was
    refused as an unknown key ``vehicles.preset``)."""
    from auv_formation_env import Scenario

    d = Scenario.paper().to_dict()
    d["vehicles"] = {"preset": "bluerov2_heavy", "mass": 12.0}
    sc = Scenario.from_dict(d)
    assert all(v.mass == 12.0 and v.n_thrusters == 8 for v in sc.vehicles)
    d["vehicles"] = [{"preset": "bluerov2_heavy"}] * 3 + [{"preset": "bluerov2_heavy", "mass": 14.0}]
    sc = Scenario.from_dict(d)
    assert [v.mass for v in sc.vehicles] == [sc.vehicles[0].mass] * 3 + [14.0] and sc.vehicles[0].mass != 14.0


def test_an_empty_vehicle_list_is_refused_not_read_as_the_default():
    import pytest

    from auv_formation_env import make_scenario

    with pytest.raises(ValueError, match="vehicles is an empty list"):
        make_scenario("paper", vehicles=[])
