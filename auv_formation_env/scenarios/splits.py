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

#: Split name -> (distribution, base of its seed stream). The bases are far apart, so no split's draws
#: overlap another's for any ``seed`` below 1,000,000.
SPLITS: dict[str, tuple[ScenarioDistribution, int]] = {
    "train": (IN_RANGE, 0),
    "validation": (IN_RANGE, 1_000_000),
    "test": (IN_RANGE, 2_000_000),
    "test_extrapolation": (EXTRAPOLATION, 3_000_000),
}
SPLIT_NAMES: tuple[str, ...] = tuple(SPLITS)


def task_split(name: str, n: int, seed: int = 0) -> list[Scenario]:
    """``n`` deterministic scenarios of split ``name`` (one of :data:`SPLIT_NAMES`).

    The same ``(name, n, seed)`` gives the same scenarios on every machine, and the first ``n`` of a
    longer list are the same scenarios (one generator, drawn in order). Each is named
    ``{name}_{seed}_{k}`` and is an ordinary :class:`Scenario` (``to_dict`` writes it out).
    """
    if not isinstance(name, str) or name not in SPLITS:
        raise ValueError(f"task_split: name must be one of {list(SPLIT_NAMES)}, got {short(name)}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 1_000_000:
        raise ValueError(f"task_split: seed must be an integer in [0, 1000000), got {short(seed)}")
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 10_000:
        raise ValueError(f"task_split: n must be an integer in [0, 10000], got {short(n)}")
    dist, base = SPLITS[name]
    # named by the user's seed, not the stream's (each scenario is built and checked once)
    return dist.sample_many(n, base + seed, prefix=name, label=seed)
