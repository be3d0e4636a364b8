"""Random scenarios: a seeded distribution over fleets, graphs, formations and references.

A policy meant to work on any fleet has to be trained (and validated) on many;
:class:`ScenarioDistribution` draws them. Each draw is an ordinary scenario
description (the dict format of :meth:`Scenario.from_dict`), so a drawn scenario
can be written to a file, shown, and rebuilt exactly; the same ``seed`` gives the
same scenarios on every machine (one ``numpy`` generator, draws in a fixed order).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .._fields import check_int, check_keys, check_real, short
from ..physics.t200 import check_voltage
from ..physics.vehicle import VEHICLE_PRESETS, WATER_DENSITY, VehicleParams
from .formation import FORMATION_PRESETS
from .graph import GRAPH_PRESETS
from .scenario import Scenario
from .trajectory import TRAJECTORIES

#: formation presets that exist only for one fleet size
_FIXED_N = {"square": 4, "tetrahedron": 4, "octahedron": 6, "cube": 8}


def _pair(value: Any, where: str, low: float = 0.0) -> tuple[float, float]:
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(f"ScenarioDistribution: {where} must be a pair (low, high) of numbers, got {short(value)}")
    lo, hi = (check_real(v, f"ScenarioDistribution: {where}[{k}]") for k, v in enumerate(value))
    if not low <= lo <= hi:
        raise ValueError(f"ScenarioDistribution: {where} must satisfy {low:g} <= low <= high, got {short(value)}")
    return lo, hi


def _names(value: Any, known: Any, where: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, (tuple, list)) or not value:
        raise ValueError(f"ScenarioDistribution: {where} must be a non-empty list of names, got {short(value)}")
    bad = [v for v in value if v not in known]
    if bad:
        raise ValueError(f"ScenarioDistribution: {where} has unknown names {bad}; known are {sorted(known)}")
    return tuple(value)


@dataclass(frozen=True)
class ScenarioDistribution:
    """Uniform draws over fleet size, graph, formation, spacing, reference and initial spread.

    Attributes:
        n_agents: (min, max) fleet size, inclusive.
        graphs: graph presets to draw from (``random`` is a random connected graph).
        second_pin: probability that a second agent (other than agent 0) is pinned.
        formations: formation presets; those with a fixed size (square, tetrahedron:
            4, octahedron: 6, cube: 8) are drawn only for that N.
        spacing: (min, max) neighbour spacing of the formation [m].
        trajectories: reference kinds (``paper`` is the paper's curve, unscaled).
        speed: (min, max) reference speed [m/s] of the other kinds.
        radius: (min, max) radius of circles and helices [m].
        climb: (min, max) climb rate of a helix [m/s] (sign drawn too).
        init_pos_noise, init_att_noise: (min, max) of the scenario's initial
            pose spread around the slots [m] / [rad].
        duration: episode length of every drawn scenario [s].
        mass_scale, inertia_scale: (min, max) factors on the paper vehicle's rigid-body mass and
            principal inertia, drawn per vehicle (each vehicle's own model is the nominal one: the
            controllers know it). ``(1, 1)`` (the default) keeps the paper's vehicle and draws
            nothing, so the draws of a distribution without them are unchanged.
        vehicle: the vehicle preset every vehicle is (``"paper"``, or a file of
            ``physics/vehicles/``, e.g. ``"bluerov2_heavy"``).
        voltage: (min, max) supply voltage [V] of each vehicle's T200 thrusters, drawn per vehicle
            (a vehicle with thrusters; None: the preset's own).
        water: the water every vehicle of a draw is in, one name drawn per scenario (``"fresh"``,
            ``"sea"``; empty: the preset's own).
        current: (min, max) speed [m/s] of a steady horizontal current from a uniformly drawn heading.
        current_variation: (min, max) stationary standard deviation [m/s] of its Gauss-Markov variation.
        model_uncertainty: (min, max) of ``conditions.model_uncertainty``: each plant's parameters
            scaled at each reset, the vehicle kept trimmed (the controllers keep the nominal model).
        max_water_speed: the reference's speed plus the current's at most this [m/s] (the vehicle's
            envelope through the water): a faster reference is slowed to it; None: no cap.
        fixed: scenario fields every draw takes as they are (e.g. ``dt``, ``tau_max``, ``disturbance``).

        The draws of the last six come after every other draw, and only where a field is not its
        default, so a distribution without them draws what it always drew.
    """

    n_agents: tuple[int, int] = (3, 8)
    graphs: tuple[str, ...] = GRAPH_PRESETS
    second_pin: float = 0.3
    formations: tuple[str, ...] = FORMATION_PRESETS
    spacing: tuple[float, float] = (5.0, 12.0)
    trajectories: tuple[str, ...] = ("paper", "line", "helix", "circle", "lawnmower", "waypoints")
    speed: tuple[float, float] = (0.5, 2.5)
    radius: tuple[float, float] = (15.0, 40.0)
    climb: tuple[float, float] = (0.0, 0.3)
    init_pos_noise: tuple[float, float] = (0.0, 3.0)
    init_att_noise: tuple[float, float] = (0.0, 0.1)
    duration: float = 40.0
    mass_scale: tuple[float, float] = (1.0, 1.0)
    inertia_scale: tuple[float, float] = (1.0, 1.0)
    vehicle: str = "paper"
    voltage: tuple[float, float] | None = None
    water: tuple[str, ...] = ()
    current: tuple[float, float] = (0.0, 0.0)
    current_variation: tuple[float, float] = (0.0, 0.0)
    model_uncertainty: tuple[float, float] = (0.0, 0.0)
    max_water_speed: float | None = None
    fixed: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.n_agents
        if not isinstance(n, (tuple, list)) or len(n) != 2:
            raise ValueError(f"ScenarioDistribution: n_agents must be a pair (min, max) of integers, got {short(n)}")
        lo = check_int(n[0], "ScenarioDistribution: n_agents[0]", 1, 64)
        n = (lo, check_int(n[1], "ScenarioDistribution: n_agents[1]", lo, 64))
        object.__setattr__(self, "n_agents", n)
        object.__setattr__(self, "graphs", _names(self.graphs, GRAPH_PRESETS, "graphs"))
        object.__setattr__(self, "formations", _names(self.formations, FORMATION_PRESETS, "formations"))
        object.__setattr__(self, "trajectories", _names(self.trajectories, TRAJECTORIES, "trajectories"))
        if not any(self._formations_for(k) for k in range(n[0], n[1] + 1)):
            raise ValueError(f"ScenarioDistribution: no formation in {self.formations} fits N in {self.n_agents}")
        for name in ("spacing", "speed", "radius", "mass_scale", "inertia_scale"):
            lo, _ = _pair(getattr(self, name), name)
            if lo <= 0:
                raise ValueError(f"ScenarioDistribution: {name} must be > 0, got {short(getattr(self, name))}")
        for name in ("mass_scale", "inertia_scale"):
            object.__setattr__(self, name, _pair(getattr(self, name), name))
            if getattr(self, name)[1] > 10.0:
                raise ValueError(
                    f"ScenarioDistribution: {name} must stay within (0, 10], got {short(getattr(self, name))}"
                )
        for name in ("climb", "init_pos_noise", "init_att_noise"):
            object.__setattr__(self, name, _pair(getattr(self, name), name))
        if self.init_att_noise[1] >= 1.0:
            raise ValueError("ScenarioDistribution: init_att_noise must stay below 1 rad (the pitch limit is 1.4)")
        self._check_vehicle_fields()
        check_real(self.second_pin, "ScenarioDistribution: second_pin (a probability)", 0.0, 1.0)
        if check_real(self.duration, "ScenarioDistribution: duration", 0.0, 3600.0) == 0:
            raise ValueError("ScenarioDistribution: duration must be > 0 s")

    def _check_vehicle_fields(self) -> None:
        if not isinstance(self.vehicle, str) or self.vehicle not in VEHICLE_PRESETS:
            raise ValueError(
                f"ScenarioDistribution: vehicle must be a vehicle preset {sorted(VEHICLE_PRESETS)}, got {short(self.vehicle)}"
            )
        if self.vehicle != "paper" and (self.mass_scale != (1.0, 1.0) or self.inertia_scale != (1.0, 1.0)):
            raise ValueError("ScenarioDistribution: mass_scale and inertia_scale scale the paper's vehicle only")
        if self.voltage is not None:
            lo, hi = _pair(self.voltage, "voltage")
            object.__setattr__(self, "voltage", (check_voltage(lo, "ScenarioDistribution: voltage[0]"),
                                                 check_voltage(hi, "ScenarioDistribution: voltage[1]")))  # fmt: skip
            if not VehicleParams.preset(self.vehicle).n_thrusters:
                raise ValueError(f"ScenarioDistribution: voltage needs a vehicle with thrusters, not {self.vehicle!r}")
        if self.water:
            object.__setattr__(self, "water", _names(self.water, WATER_DENSITY, "water"))
        for name, top in (("current", 5.0), ("current_variation", 2.0), ("model_uncertainty", 0.5)):
            lo, hi = _pair(getattr(self, name), name)
            if hi > top:
                raise ValueError(
                    f"ScenarioDistribution: {name} must stay within [0, {top:g}], got {short(getattr(self, name))}"
                )
            object.__setattr__(self, name, (lo, hi))
        if self.max_water_speed is not None:
            top = check_real(self.max_water_speed, "ScenarioDistribution: max_water_speed", 0.0, 100.0)
            if top <= self.current[1]:
                raise ValueError(f"ScenarioDistribution: max_water_speed ({top:g}) must exceed the strongest current")
        if not isinstance(self.fixed, dict):
            raise ValueError(f"ScenarioDistribution: fixed must be a table of scenario fields, got {short(self.fixed)}")

    def _formations_for(self, n: int) -> list[str]:
        return [f for f in self.formations if _FIXED_N.get(f, n) == n and not (f in ("polygon", "circle") and n < 3)]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ScenarioDistribution:
        """From a table of its fields (a training config's ``[scenarios.distribution]``)."""
        if not isinstance(data, dict):
            raise ValueError(f"ScenarioDistribution: expected a table of fields, got {type(data).__name__}")
        check_keys(data, [f.name for f in fields(cls)], "ScenarioDistribution")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    def _vehicle_draws(self, rng: np.random.Generator, n: int, out: dict[str, Any]) -> None:
        """The vehicle, its water and voltage, the current and the model uncertainty (drawn last)."""
        if self.vehicle != "paper" or self.voltage is not None or self.water:
            water = str(rng.choice(self.water)) if self.water else None
            vehicles = []
            for _ in range(n):
                v: dict[str, Any] = {"preset": self.vehicle}
                if water is not None:
                    v["water"] = water
                if self.voltage is not None:
                    v["voltage"] = round(float(rng.uniform(*self.voltage)), 2)
                vehicles.append(v)
            out["vehicles"] = vehicles
        conditions: dict[str, Any] = {}
        if self.current != (0.0, 0.0):
            speed, heading = float(rng.uniform(*self.current)), float(rng.uniform(-np.pi, np.pi))
            conditions["current"] = [round(speed * np.cos(heading), 4), round(speed * np.sin(heading), 4), 0.0]
        if self.current_variation != (0.0, 0.0):
            conditions["current_variation"] = round(float(rng.uniform(*self.current_variation)), 4)
        if self.model_uncertainty != (0.0, 0.0):
            conditions["model_uncertainty"] = round(float(rng.uniform(*self.model_uncertainty)), 4)
        if conditions:
            out["conditions"] = conditions
        if self.max_water_speed is not None:
            self._cap_speed(
                out["trajectory"], self.max_water_speed - float(np.linalg.norm(conditions.get("current", 0.0)))
            )

    @staticmethod
    def _cap_speed(trajectory: dict[str, Any], top: float) -> None:
        """Slow a drawn reference to ``top`` [m/s] (a line's velocity keeps its direction)."""
        if trajectory["kind"] == "line":
            v = np.asarray(trajectory["velocity"], dtype=float)
            speed = float(np.linalg.norm(v))
            if speed > top:
                trajectory["velocity"] = [round(float(x), 4) for x in v * (top / speed)]
        elif "speed" in trajectory and trajectory["speed"] > top:
            trajectory["speed"] = round(top, 3)

    # ------------------------------------------------------------------
    def sample_dict(self, rng: np.random.Generator, name: str = "sampled") -> dict[str, Any]:
        """One scenario description (the :meth:`Scenario.from_dict` format), drawn from ``rng``."""
        n = int(rng.integers(self.n_agents[0], self.n_agents[1] + 1))
        while not self._formations_for(n):  # a size no listed formation fits: draw again
            n = int(rng.integers(self.n_agents[0], self.n_agents[1] + 1))
        graph = str(rng.choice(self.graphs))
        if n == 1:
            graph = "path"  # a lone vehicle: no edges, whichever preset was drawn (the draw is still consumed)
        pinned = [0]
        if n > 1 and rng.random() < self.second_pin:
            pinned.append(int(rng.integers(1, n)))
        g: dict[str, Any] = {"preset": graph, "pinned": pinned}
        if graph == "random":
            g |= {"seed": int(rng.integers(0, 2**31 - 1)), "extra_edge_prob": float(rng.uniform(0.1, 0.4))}
        formation = str(rng.choice(self._formations_for(n)))
        spacing = float(rng.uniform(*self.spacing))
        out = {
            "name": name,
            "n_agents": n,
            "graph": g,
            "formation": {"preset": formation, "spacing": round(spacing, 3)},
            "trajectory": self._trajectory(rng),
            "duration": float(self.duration),
            "init_pos_noise": round(float(rng.uniform(*self.init_pos_noise)), 3),
            "init_att_noise": round(float(rng.uniform(*self.init_att_noise)), 4),
        }
        if self.mass_scale != (1.0, 1.0) or self.inertia_scale != (1.0, 1.0):  # (drawn last: earlier draws unchanged)
            paper = VehicleParams.paper()
            out["vehicles"] = [
                {
                    "mass": round(paper.mass * float(rng.uniform(*self.mass_scale)), 3),
                    "inertia": [round(i * float(rng.uniform(*self.inertia_scale)), 3) for i in paper.inertia],
                }
                for _ in range(n)
            ]
        self._vehicle_draws(rng, n, out)
        return {**out, **self.fixed}

    def _trajectory(self, rng: np.random.Generator) -> dict[str, Any]:
        kind = str(rng.choice(self.trajectories))
        speed = round(float(rng.uniform(*self.speed)), 3)
        depth = round(float(rng.uniform(5.0, 30.0)), 2)
        if kind == "paper":
            return {"kind": "paper"}
        if kind == "line":
            heading = rng.uniform(-np.pi, np.pi)
            dive = rng.uniform(-0.15, 0.15)  # mostly level transits
            v = speed * np.array([np.cos(heading) * np.cos(dive), np.sin(heading) * np.cos(dive), np.sin(dive)])
            return {"kind": "line", "start": [0.0, 0.0, depth], "velocity": [round(float(x), 4) for x in v]}
        if kind in ("helix", "circle"):
            radius = round(float(rng.uniform(*self.radius)), 2)
            out: dict[str, Any] = {"kind": kind, "radius": radius, "speed": speed, "center": [0.0, 0.0, depth]}
            if kind == "helix":
                out["climb"] = round(float(rng.uniform(*self.climb) * rng.choice([-1.0, 1.0])), 4)
            return out
        if kind == "lawnmower":
            return {
                "kind": "lawnmower",
                "start": [0.0, 0.0, depth],
                "leg_length": round(float(rng.uniform(30.0, 80.0)), 2),
                "spacing": round(float(rng.uniform(10.0, 30.0)), 2),
                "speed": speed,
            }
        # waypoints: 3 to 5 points, legs of 20-50 m in a random direction, gentle depth changes
        pts = [np.array([0.0, 0.0, depth])]
        heading = rng.uniform(-np.pi, np.pi)
        for _ in range(int(rng.integers(2, 5))):
            heading += rng.uniform(-1.2, 1.2)
            leg = rng.uniform(20.0, 50.0)
            step = np.array([leg * np.cos(heading), leg * np.sin(heading), rng.uniform(-5.0, 5.0)])
            pts.append(pts[-1] + step)
        return {"kind": "waypoints", "waypoints": [[round(float(c), 2) for c in p] for p in pts], "speed": speed}

    def sample(self, rng: np.random.Generator, name: str = "sampled") -> Scenario:
        """One scenario drawn from ``rng``."""
        return Scenario.from_dict(self.sample_dict(rng, name))

    def sample_many(self, count: int, seed: int, prefix: str = "sampled", label: int | None = None) -> list[Scenario]:
        """``count`` scenarios from one seed, named ``{prefix}_{label}_{k}`` (``label`` defaults to the seed;
        the same list on every machine)."""
        if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count <= 10_000:
            raise ValueError(
                f"ScenarioDistribution.sample_many: count must be an integer in [0, 10000], got {short(count)}"
            )
        rng = np.random.default_rng(seed)
        tag = seed if label is None else label
        return [self.sample(rng, f"{prefix}_{tag}_{k}") for k in range(count)]
