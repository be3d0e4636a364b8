"""The task ladder: rungs an algorithm can be scored on, from one vehicle on a line to the paper in rough sea.

Each rung is a scenario preset plus the env options that make it learnable from the reward alone
(the version-2 reward, 20 Hz decisions, the acceleration action level at a task-sized scale) and the
training-start mix that covers its evaluation states. The evaluation episode of a rung is the env that
:meth:`Rung.parallel_env` builds (the scenario's own start, with its seeded spread); the training env
adds :attr:`Rung.train_start`. Every rung is registered for ``gymnasium.make`` under :attr:`Rung.gym_id`
(the latest env version, 3) and under :attr:`Rung.earlier_gym_ids` (version 2, on which the ladder's
shipped policies were trained: ``AUVFormationPaper20Hz-v2`` and the like).

``LADDER`` lists the rungs from easiest to hardest at the acceleration level, then the BlueROV2 fleets
at the thrusters level; docs/rl.md gives the from-scratch recipe and results, docs/benchmark.md those
of the thrusters rungs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .._fields import short

#: The decision period and action scale every rung shares (docs/rl.md, "The task ladder"): 20 Hz
#: decisions, a body acceleration of up to 4 m/s^2 and 1 rad/s^2. At 2 m/s^2 a privileged PD on each
#: vehicle's own formation error still tracks the paper's reference to 7 cm, but a law on the local
#: consensus errors alone does not (the fleet's lag reaches the followers only through the chain):
#: 0.6 m at best among the gains tried, against 0.2 m at 4 m/s^2.
RUNG_OPTIONS: dict[str, Any] = {
    "dt": 0.05,
    "substeps": 5,
    "action_type": "acceleration",
    "accel_max": (4.0, 4.0, 4.0, 1.0, 1.0, 1.0),
    "env_version": 3,
}

#: The BlueROV2 rungs: the vehicle's own inputs, one command per thruster (a fraction of its forward or
#: reverse limit; nothing turns a wanted motion into force), each through a 0.1 s first-order filter that
#: is observed (the motor's 0.15 s lag follows it). Their targets are the better reference controller's
#: steady RMS on the preset, flown through the same allocation, lag and limits (about 0.14 m each).
THRUSTER_RUNG: dict[str, Any] = {"action_type": "thrusters", "action_mode": "filter", "action_tau": 0.1}

#: Training starts of every rung: a quarter from the scenario's own start, half on the slots moving with
#: the reference at a random time, a quarter at rest up to 10 m off the slots (a curriculum in one mix:
#: the near starts teach the steady state, the others the transients).
TRAIN_START: dict[str, float] = {"scenario": 0.25, "near": 0.5, "offset": 0.25, "time_range": 20.0}


@dataclass(frozen=True)
class Rung:
    """One rung of the ladder.

    Attributes:
        name: the rung's short name (``LADDER_NAMES``).
        scenario: the scenario preset it runs.
        gym_id: its ``gymnasium.make`` id (the latest env version).
        target: the steady formation RMS [m] a from-scratch policy should reach on held-out episodes.
        description: one line for tables.
        options: env options over :data:`RUNG_OPTIONS` (scenario-field overrides included).
    """

    name: str
    scenario: str
    gym_id: str
    target: float
    description: str
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def env_options(self) -> dict[str, Any]:
        """Every env option of the rung's evaluation env (the rung's defaults; a copy). A rung at another
        action level than the acceleration level has no acceleration scale."""
        opts = {**RUNG_OPTIONS, **self.options}
        if opts["action_type"] != "acceleration":
            del opts["accel_max"]
        return opts

    @property
    def earlier_gym_ids(self) -> dict[str, dict[str, Any]]:
        """The rung's ids of earlier env versions, each with the options it adds (``...-v2``: version 2, the
        0.6-0.16 releases' rungs, which the ladder's shipped checkpoints were trained on)."""
        return {self.gym_id.removesuffix("-v3") + "-v2": {"env_version": 2}}

    @property
    def gym_ids(self) -> dict[str, dict[str, Any]]:
        """Every id the rung is registered under, each with the options it adds to :attr:`env_options`."""
        return {self.gym_id: {}, **self.earlier_gym_ids}

    @property
    def action_type(self) -> str:
        """The rung's action level (``"acceleration"``, or ``"thrusters"`` on the BlueROV2 rungs)."""
        return str(self.env_options["action_type"])

    @property
    def train_start(self) -> dict[str, float]:
        """The start mix the from-scratch recipe trains with (``start=`` of the training env)."""
        return dict(TRAIN_START)

    def parallel_env(self, **overrides: Any) -> Any:
        """The rung's PettingZoo ParallelEnv (evaluation starts unless ``start=`` is given)."""
        from .parallel_env import parallel_env

        return parallel_env(self.scenario, **{**self.env_options, **overrides})


LADDER: tuple[Rung, ...] = (
    Rung(
        "single_line",
        "ladder1_single_line",
        "AUVFormationSingleLine-v3",
        0.1,
        "1 AUV holds its slot on a straight line at 1 m/s (2 m initial spread)",
    ),
    Rung(
        "single_paper",
        "ladder2_single_paper",
        "AUVFormationSinglePaper-v3",
        0.1,
        "1 AUV on the paper's reference from the paper's first pose (3 m spread)",
    ),
    Rung(
        "square_line",
        "ladder3_square_line",
        "AUVFormationSquareLine-v3",
        0.3,
        "the paper's 4-AUV square and graph on a straight line at 1 m/s (2 m spread)",
    ),
    Rung(
        "paper",
        "paper",
        "AUVFormationPaper20Hz-v3",
        0.5,
        "the paper's scenario at 20 Hz, initial poses spread 3 m and 0.1 rad",
        {"init_pos_noise": 3.0, "init_att_noise": 0.1},
    ),
    Rung(
        "paper_rough_sea",
        "paper_rough_sea",
        "AUVFormationPaperRoughSea20Hz-v3",
        0.5,
        "the paper's scenario under every imperfect condition, at 20 Hz, 3 m spread",
        {"init_pos_noise": 3.0, "init_att_noise": 0.1},
    ),
    Rung(
        "bluerov2_lawnmower",
        "square4_bluerov2_lawnmower",
        "AUVFormationBlueROV2Lawnmower20Hz-v3",
        0.15,
        "4 BlueROV2 Heavy on a lawnmower survey, flown through their 8 thrusters each (0.15 s lag, limits)",
        THRUSTER_RUNG,
    ),
    Rung(
        "bluerov2_helix",
        "ring6_bluerov2_helix",
        "AUVFormationBlueROV2Helix20Hz-v3",
        0.15,
        "6 BlueROV2 Heavy on a climbing helix, ring graph, flown through their 8 thrusters each",
        THRUSTER_RUNG,
    ),
)

LADDER_NAMES: tuple[str, ...] = tuple(r.name for r in LADDER)
#: The rungs at the acceleration level (the ladder study's, baselines/configs/scratch/<rung>.toml).
ACCELERATION_RUNGS: tuple[str, ...] = tuple(r.name for r in LADDER if r.action_type == "acceleration")


def rung(name: str) -> Rung:
    """The rung called ``name`` (one of :data:`LADDER_NAMES`)."""
    for r in LADDER:
        if r.name == name:
            return r
    raise ValueError(f"unknown ladder rung {short(name)}; the rungs are {', '.join(LADDER_NAMES)}")
