"""Random scenarios: seeded, within the distribution, every draw a valid scenario, bad fields named."""

import numpy as np
import pytest

from auv_formation_env import parallel_env
from auv_formation_env.scenarios.sampling import ScenarioDistribution
from auv_formation_env.scenarios.scenario import Scenario


def test_same_seed_same_scenarios_and_within_the_distribution():
    dist = ScenarioDistribution()
    a, b = dist.sample_many(40, seed=7), dist.sample_many(40, seed=7)
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b]
    assert [s.to_dict() for s in a] != [s.to_dict() for s in dist.sample_many(40, seed=8)]
    assert {s.n_agents for s in a} <= set(range(3, 9)) and len({s.n_agents for s in a}) >= 4
    assert len({s.trajectory.kind for s in a}) >= 5
    for s in a:
        assert s.duration == 40.0 and s.graph.pinning[0] == 1.0
        assert Scenario.from_dict(s.to_dict()).to_dict() == s.to_dict()  # each draw round-trips as data


def test_drawn_scenarios_step_finitely():
    for sc in ScenarioDistribution(duration=1.0).sample_many(6, seed=0):
        env = parallel_env(sc)
        obs, _ = env.reset(seed=0)
        for _ in range(20):
            obs, rew, term, _, _ = env.step({a: np.zeros(6, np.float32) for a in env.agents})
        assert not any(term.values()) and all(np.isfinite(o).all() for o in obs.values())


def test_fixed_size_formations_only_for_their_n():
    dist = ScenarioDistribution(n_agents=(4, 4), formations=("cube", "square"))
    assert {s.formation.n_agents for s in dist.sample_many(10, seed=1)} == {4}
    with pytest.raises(ValueError, match="no formation in .* fits N"):
        ScenarioDistribution(n_agents=(5, 5), formations=("cube",))


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("n_agents", (0, 3), r"n_agents\[0\] must be >= 1"),
        ("n_agents", (5, 3), r"n_agents\[1\] must be >= 5"),
        ("n_agents", (3, 100), r"n_agents\[1\] = 100 is above the limit 64"),
        ("n_agents", (3.0, 5), r"n_agents\[0\]: expected an integer"),
        ("graphs", ("path", "tree"), r"graphs has unknown names \['tree'\]"),
        ("trajectories", "line", "trajectories must be a non-empty list"),
        ("spacing", (5.0,), "spacing must be a pair"),
        ("speed", (2.0, 1.0), "speed must satisfy"),
        ("radius", ("a", 3.0), r"radius\[0\]: expected a number"),
        ("init_att_noise", (0.0, 1.2), "init_att_noise must stay below 1 rad"),
        ("second_pin", 1.5, r"second_pin .a probability. = 1.5 is outside \[0, 1\]"),
        ("duration", 0.0, "duration must be > 0"),
        ("duration", True, "duration: expected a number"),
    ],
)
def test_bad_fields_are_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        ScenarioDistribution(**{field: value})


def test_from_dict_and_bad_count():
    dist = ScenarioDistribution.from_dict({"n_agents": [3, 4], "trajectories": ["line"]})
    assert dist.n_agents == (3, 4) and {s.trajectory.kind for s in dist.sample_many(5, seed=0)} == {"line"}
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['speeds'\]"):
        ScenarioDistribution.from_dict({"speeds": [1, 2]})
    with pytest.raises(ValueError, match="count must be an integer in"):
        dist.sample_many(-1, seed=0)


def test_vehicle_scales_and_lone_vehicles():
    """mass_scale / inertia_scale draw each vehicle's own model within the range (the nominal model is the
    plant's); N = 1 draws a lone pinned vehicle; without the scales no vehicle table is drawn at all."""
    from auv_formation_env.physics.vehicle import VehicleParams

    d = ScenarioDistribution(n_agents=(1, 12), speed=(0.5, 5.0), mass_scale=(0.7, 1.3), inertia_scale=(0.7, 1.3))
    paper = VehicleParams.paper()
    sizes = set()
    for sc in d.sample_many(60, 5):
        sizes.add(sc.n_agents)
        masses = np.array([v.mass for v in sc.vehicles]) / paper.mass
        inertia = np.array([v.inertia for v in sc.vehicles]) / np.array(paper.inertia)
        assert np.all((masses >= 0.7) & (masses <= 1.3)) and np.all((inertia >= 0.69) & (inertia <= 1.31))
        assert sc.nominal == sc.vehicles
        if sc.n_agents == 1:
            assert sc.graph.pinning.tolist() == [1.0]
    assert 1 in sizes and max(sizes) > 8
    assert all(v == paper for sc in ScenarioDistribution().sample_many(5, 5) for v in sc.vehicles)
    with pytest.raises(ValueError, match="mass_scale must be > 0"):
        ScenarioDistribution(mass_scale=(0.0, 1.0))
