"""Scenario: everything that defines a formation-tracking task, as one object.

A scenario is pure data (graph, formation, reference, vehicles, disturbance,
initial conditions, timing); the simulator and the environments are built
from it. ``Scenario.paper()`` is the paper's Section IV exactly (MODEL-NOTES §2).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .conditions import Conditions
from .disturbance import SinusoidalDisturbance
from .formation import Formation
from .graph import CommGraph
from .trajectory import PaperTrajectory, Trajectory, trajectory_from_dict
from .vehicle import VehicleParams

PAPER_INITIAL_ETA = np.array(
    [
        [3.0, 3.0, 3.0, 0.3, 0.0, 0.2],
        [2.5, 3.5, 3.0, 0.2, 0.0, 0.25],
        [2.0, 3.0, 3.0, 0.3, 0.0, 0.2],
        [3.0, 3.0, 2.0, 0.3, 0.0, 0.2],
    ]
)


@dataclass(frozen=True, eq=False)
class Scenario:
    """A multi-AUV consensus formation-tracking task.

    Attributes:
        graph: communication graph and pinning (checked against Assumption 1).
        formation: offsets c_i of each agent from the formation centre.
        trajectory: reference of the formation centre (virtual leader).
        vehicles: one parameter set per agent (the plant; also the controllers'
            nominal model unless ``nominal_vehicles`` is given).
        disturbance: d_i(t), body frame.
        initial_eta, initial_nu: [N, 6] initial poses and body velocities.
        init_pos_noise, init_att_noise: half-widths of uniform noise added to
            the initial positions [m] / attitudes [rad] at each reset (drawn from
            the env's seeded generator). 0 = deterministic (the paper).
        duration: episode length [s] (truncation).
        dt: control period h [s]; the action is held over it.
        substeps: RK4 steps per control period.
        tau_max: actuator saturation per component [N or N m].
        nominal_vehicles: the model the controllers believe (None = ``vehicles``).
        conditions: imperfect conditions (model uncertainty, current, random
            loads, measurement noise, delay, packet loss, rate limits); all off
            by default, see :mod:`auv_formation_env.conditions`.
        name: label for tables and figures.
    """

    graph: CommGraph
    formation: Formation
    trajectory: Trajectory = field(default_factory=PaperTrajectory)
    vehicles: tuple[VehicleParams, ...] = ()
    disturbance: SinusoidalDisturbance = field(default_factory=SinusoidalDisturbance.paper)
    initial_eta: np.ndarray | None = None
    initial_nu: np.ndarray | None = None
    init_pos_noise: float = 0.0
    init_att_noise: float = 0.0
    duration: float = 20.0
    dt: float = 0.01
    substeps: int = 1
    tau_max: float = 300.0
    nominal_vehicles: tuple[VehicleParams, ...] | None = None
    conditions: Conditions = field(default_factory=Conditions)
    name: str = "custom"

    def __post_init__(self) -> None:
        n = self.graph.n_agents
        if self.formation.n_agents != n:
            raise ValueError(
                f"Scenario: the formation has {self.formation.n_agents} offsets but the graph has {n} agents"
            )
        vehicles = self.vehicles or (VehicleParams.paper(),) * n
        if isinstance(vehicles, VehicleParams):
            vehicles = (vehicles,) * n
        vehicles = tuple(vehicles)
        if len(vehicles) != n:
            raise ValueError(f"Scenario: {len(vehicles)} vehicle parameter sets for {n} agents")
        object.__setattr__(self, "vehicles", vehicles)
        if self.nominal_vehicles is not None:
            nom = tuple(self.nominal_vehicles)
            if len(nom) != n:
                raise ValueError(f"Scenario: {len(nom)} nominal vehicle parameter sets for {n} agents")
            object.__setattr__(self, "nominal_vehicles", nom)
        for name in ("initial_eta", "initial_nu"):
            val = getattr(self, name)
            arr = np.zeros((n, 6)) if val is None else np.array(val, dtype=float)
            if arr.shape != (n, 6):
                raise ValueError(f"Scenario: {name} must be [{n}, 6], got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"Scenario: {name} must be finite")
            if name == "initial_eta" and np.any(np.abs(arr[:, 4]) >= np.pi / 2):
                raise ValueError("Scenario: initial pitch |theta| must be below pi/2 (Euler-angle singularity)")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("duration", "dt", "tau_max"):
            val = getattr(self, name)
            if not isinstance(val, (int, float)) or not np.isfinite(val) or val <= 0:
                raise ValueError(f"Scenario: {name} must be a positive number, got {val!r}")
        if self.dt > self.duration:
            raise ValueError(f"Scenario: dt ({self.dt}) is longer than the duration ({self.duration})")
        if not isinstance(self.substeps, int) or self.substeps < 1:
            raise ValueError(f"Scenario: substeps must be an integer >= 1, got {self.substeps!r}")
        for name in ("init_pos_noise", "init_att_noise"):
            val = getattr(self, name)
            if not isinstance(val, (int, float)) or not np.isfinite(val) or val < 0:
                raise ValueError(f"Scenario: {name} must be a number >= 0, got {val!r}")

    # ------------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return self.graph.n_agents

    @property
    def max_steps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def nominal(self) -> tuple[VehicleParams, ...]:
        """The model a controller uses (``nominal_vehicles`` or the plant's)."""
        return self.nominal_vehicles or self.vehicles

    def replace(self, **changes: Any) -> Scenario:
        return replace(self, **changes)

    # ------------------------------------------------------------------
    @classmethod
    def paper(cls, inertia_reading: str = "fossen", **changes: Any) -> Scenario:
        """The paper's Section IV: 4 AUVs, path graph 1-2-3-4, AUV 1 pinned, 10 m square."""
        base = cls(
            graph=CommGraph.path(4, pinned=(0,)),
            formation=Formation.paper_square(),
            trajectory=PaperTrajectory(),
            vehicles=(VehicleParams.paper(inertia_reading),) * 4,  # type: ignore[arg-type]
            disturbance=SinusoidalDisturbance.paper(),
            initial_eta=PAPER_INITIAL_ETA,
            initial_nu=np.zeros((4, 6)),
            duration=20.0,
            dt=0.01,
            tau_max=300.0,
            name="paper",
        )
        return base.replace(**changes) if changes else base

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "name": self.name,
            "graph": self.graph.to_dict(),
            "formation": self.formation.to_dict(),
            "trajectory": self.trajectory.to_dict(),
            "vehicles": [v.to_dict() for v in self.vehicles],
            "disturbance": self.disturbance.to_dict(),
            "initial_eta": self.initial_eta.tolist(),
            "initial_nu": self.initial_nu.tolist(),
            "init_pos_noise": self.init_pos_noise,
            "init_att_noise": self.init_att_noise,
            "duration": self.duration,
            "dt": self.dt,
            "substeps": self.substeps,
            "tau_max": self.tau_max,
        }
        if self.nominal_vehicles is not None:
            d["nominal_vehicles"] = [v.to_dict() for v in self.nominal_vehicles]
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        known = {
            "name",
            "graph",
            "formation",
            "trajectory",
            "vehicles",
            "disturbance",
            "initial_eta",
            "initial_nu",
            "init_pos_noise",
            "init_att_noise",
            "duration",
            "dt",
            "substeps",
            "tau_max",
            "nominal_vehicles",
        }
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"Scenario: unknown key(s) {sorted(unknown)}; known keys are {sorted(known)}")
        for req in ("graph", "formation"):
            if req not in data:
                raise ValueError(f"Scenario: missing required key {req!r}")
        g = data["graph"]
        n = len(g["pinning"])
        kw: dict[str, Any] = dict(data)
        kw["graph"] = CommGraph.from_edges(n, [tuple(e) for e in g["edges"]], g["pinning"])
        kw["formation"] = Formation(np.asarray(data["formation"]["offsets"]))
        if "trajectory" in data:
            kw["trajectory"] = trajectory_from_dict(data["trajectory"])
        for key in ("vehicles", "nominal_vehicles"):
            if data.get(key) is not None:
                kw[key] = tuple(VehicleParams.from_dict(v) for v in data[key])
        if "disturbance" in data:
            kw["disturbance"] = SinusoidalDisturbance(**data["disturbance"])
        return cls(**kw)


PRESETS = {"paper": Scenario.paper}


def make_scenario(scenario: str | Scenario | dict[str, Any] | None = "paper", **changes: Any) -> Scenario:
    """Resolve a preset name, a dict or a Scenario, then apply field ``changes``."""
    if scenario is None:
        scenario = "paper"
    if isinstance(scenario, str):
        if scenario not in PRESETS:
            raise ValueError(f"unknown scenario preset {scenario!r}; known presets are {sorted(PRESETS)}")
        sc = PRESETS[scenario]()
    elif isinstance(scenario, dict):
        sc = Scenario.from_dict(scenario)
    elif isinstance(scenario, Scenario):
        sc = scenario
    else:
        raise TypeError(f"scenario must be a preset name, a dict or a Scenario, got {type(scenario).__name__}")
    if changes:
        fields = set(Scenario.__dataclass_fields__)
        unknown = set(changes) - fields
        if unknown:
            raise TypeError(f"unknown scenario option(s) {sorted(unknown)}; known options are {sorted(fields)}")
        sc = sc.replace(**changes)
    return sc
