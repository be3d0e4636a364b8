"""Benchmark task splits: deterministic train / validation / test scenarios, and an extrapolation test.

A learned controller is only as general as the tasks it is judged on. Changing the start poses of one
scenario is not a held-out task: a policy trained on one reference follows that reference and nothing
else. :func:`task_split` gives every learned method and every controller the same tasks, drawn over
everything a formation task varies (docs/benchmark.md):

* the reference: its kind (the paper's curve, lines, circles, helices, lawnmower surveys, waypoint
  splines), heading, speed and curvature (radius);
* the formation's shape and size (spacing), the fleet size N and the communication graph;
* the vehicles' mass and inertia (each vehicle its own, known to its controller as its nominal model);
* the initial spread around the slots.

``"train"``, ``"validation"`` and ``"test"`` are disjoint draws of one distribution (:data:`IN_RANGE`,
separate seed streams); ``"test_extrapolation"`` draws from :data:`EXTRAPOLATION`, whose ranges lie
outside the training ranges (larger fleets, faster and tighter references, heavier vehicles, wider
spreads). A protocol trains on ``"train"``, selects checkpoints on ``"validation"`` and reports both test
splits; nothing is ever tuned on a test split.

``task_split(name, n, vehicle="bluerov2_heavy")`` gives the same four splits for fleets of BlueROV2
Heavy vehicles flown through their thrusters (:data:`BLUEROV2_IN_RANGE`, :data:`BLUEROV2_EXTRAPOLATION`):
2 to 8 vehicles at the vehicle's own scale and speeds (at most 0.7 m/s in range), a steady current
from any heading with a Gauss-Markov variation, the supply voltage, fresh or sea water and a trimmed
model uncertainty drawn per task; the extrapolation split has more vehicles, faster and tighter
references, stronger currents, a sagging battery and more uncertainty. Their tasks are named
``bluerov2_{name}_{seed}_{k}``.
"""

from __future__ import annotations

from dataclasses import replace

from .._fields import short
from .sampling import ScenarioDistribution
from .scenario import Scenario

#: The training distribution; validation and test draw from it too (other seed streams).
IN_RANGE = ScenarioDistribution(
    n_agents=(1, 8),
    second_pin=0.3,
    spacing=(4.0, 10.0),
    trajectories=("paper", "line", "helix", "circle", "lawnmower", "waypoints"),
    speed=(0.5, 2.0),
    radius=(15.0, 40.0),
    climb=(0.0, 0.3),
    init_pos_noise=(0.0, 3.0),
    init_att_noise=(0.0, 0.1),
    duration=40.0,
    mass_scale=(0.8, 1.25),
    inertia_scale=(0.8, 1.25),
)

#: The extrapolation test: every varied range outside :data:`IN_RANGE`'s (the paper's curve, which has
#: no speed of its own, is left out); the second pin's probability and the duration are the same.
EXTRAPOLATION = replace(
    IN_RANGE,
    n_agents=(9, 12),
    spacing=(10.0, 14.0),
    trajectories=("line", "helix", "circle", "lawnmower", "waypoints"),
    speed=(2.0, 3.0),
    radius=(8.0, 15.0),
    climb=(0.3, 0.5),
    init_pos_noise=(3.0, 5.0),
    init_att_noise=(0.1, 0.2),
    mass_scale=(1.25, 1.5),
    inertia_scale=(1.25, 1.5),
)

#: The BlueROV2 Heavy's training distribution (validation and test draw from it too): the vehicle's own
#: scale (the presets' 3 m spacing, 0.5 m/s, radii of 15 m, 50 Hz, 130 N, their disturbance), its
#: envelope (0.7 m/s at most: a third of the thrust goes to drag at 0.5 m/s, so about 0.85 m/s through
#: the water is its limit; a reference that a current would push past 0.8 m/s is slowed), currents up
#: to 0.3 m/s.
BLUEROV2_IN_RANGE = ScenarioDistribution(
    n_agents=(2, 8),
    second_pin=0.3,
    spacing=(2.0, 5.0),
    trajectories=("line", "helix", "circle", "lawnmower", "waypoints"),
    speed=(0.2, 0.7),
    radius=(8.0, 20.0),
    climb=(0.0, 0.05),
    init_pos_noise=(0.0, 0.5),
    init_att_noise=(0.0, 0.05),
    duration=60.0,
    vehicle="bluerov2_heavy",
    voltage=(14.8, 16.0),
    water=("fresh", "sea"),
    current=(0.0, 0.3),
    current_variation=(0.0, 0.05),
    model_uncertainty=(0.0, 0.1),
    max_water_speed=0.8,
    fixed={
        "dt": 0.02,
        "tau_max": 130.0,
        "disturbance": {
            "amplitude": [2.0, 2.0, 2.0, 0.05, 0.05, 0.05],
            "omega": 1.0,
            "phase": [0.0, 1.5708, 0.0, 0.0, 1.5708, 0.0],
        },
    },  # fmt: skip
)

#: The BlueROV2 extrapolation test: beyond each varied range (a 14-14.8 V battery is a sagging one), the
#: reference not slowed for the current: faster through the water than the vehicle's envelope.
BLUEROV2_EXTRAPOLATION = replace(
    BLUEROV2_IN_RANGE,
    n_agents=(9, 12),
    spacing=(5.0, 7.0),
    speed=(0.7, 0.85),
    radius=(5.0, 8.0),
    climb=(0.05, 0.1),
    init_pos_noise=(0.5, 1.0),
    init_att_noise=(0.05, 0.1),
    voltage=(14.0, 14.8),
    current=(0.3, 0.4),
    current_variation=(0.05, 0.1),
    model_uncertainty=(0.1, 0.2),
    max_water_speed=None,
)


def _streams(
    in_range: ScenarioDistribution, extrapolation: ScenarioDistribution, base: int
) -> dict[str, tuple[ScenarioDistribution, int]]:
    """Split name -> (distribution, base of its seed stream): the three in-range splits and the
    extrapolation split on streams 1,000,000 apart from ``base``, so that no split's draws overlap
    another's for any ``seed`` below 1,000,000."""
    return {
        "train": (in_range, base),
        "validation": (in_range, base + 1_000_000),
        "test": (in_range, base + 2_000_000),
        "test_extrapolation": (extrapolation, base + 3_000_000),
    }


#: The paper vehicle's splits (the benchmark's).
SPLITS: dict[str, tuple[ScenarioDistribution, int]] = _streams(IN_RANGE, EXTRAPOLATION, 0)
SPLIT_NAMES: tuple[str, ...] = tuple(SPLITS)
#: The vehicles ``task_split`` draws for, each with its splits (the same names; other seed streams).
VEHICLE_SPLITS: dict[str, dict[str, tuple[ScenarioDistribution, int]]] = {
    "paper": SPLITS,
    "bluerov2_heavy": _streams(BLUEROV2_IN_RANGE, BLUEROV2_EXTRAPOLATION, 4_000_000),
}


def task_split(name: str, n: int, seed: int = 0, vehicle: str = "paper") -> list[Scenario]:
    """``n`` deterministic scenarios of split ``name`` (one of :data:`SPLIT_NAMES`) for ``vehicle``
    (``"paper"``: the benchmark's, or ``"bluerov2_heavy"``: :data:`VEHICLE_SPLITS`).

    The same ``(name, n, seed, vehicle)`` gives the same scenarios on every machine, and the first ``n``
    of a longer list are the same scenarios (one generator, drawn in order). Each is named
    ``{name}_{seed}_{k}`` (``bluerov2_{name}_{seed}_{k}``) and is an ordinary :class:`Scenario`
    (``to_dict`` writes it out).
    """
    if not isinstance(vehicle, str) or vehicle not in VEHICLE_SPLITS:
        raise ValueError(f"task_split: vehicle must be one of {list(VEHICLE_SPLITS)}, got {short(vehicle)}")
    if not isinstance(name, str) or name not in SPLITS:
        raise ValueError(f"task_split: name must be one of {list(SPLIT_NAMES)}, got {short(name)}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 1_000_000:
        raise ValueError(f"task_split: seed must be an integer in [0, 1000000), got {short(seed)}")
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 10_000:
        raise ValueError(f"task_split: n must be an integer in [0, 10000], got {short(n)}")
    dist, base = VEHICLE_SPLITS[vehicle][name]
    prefix = name if vehicle == "paper" else f"bluerov2_{name}"
    # named by the user's seed, not the stream's (each scenario is built and checked once)
    return dist.sample_many(n, base + seed, prefix=prefix, label=seed)
