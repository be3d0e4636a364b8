"""Scenario: everything that defines a formation-tracking task, as one object.

A scenario is pure data (graph, formation, reference, vehicles, disturbance,
initial conditions, timing); the simulator and the environments are built
from it. ``Scenario.paper()`` is the paper's Section IV exactly (docs/model.md §2).
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .._fields import (
    FieldError,
    check_description_size,
    check_int,
    check_keys,
    check_real,
    closest,
    limit,
    read_at_most,
    real_array,
    short,
    stat_regular_file,
)
from ..physics.disturbance import SinusoidalDisturbance
from ..physics.vehicle import VehicleParams
from .conditions import Conditions
from .formation import Formation
from .graph import GRAPH_PRESETS, CommGraph, pinned_gains
from .trajectory import PaperTrajectory, Trajectory, check_reference, trajectory_from_dict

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
            by default, see :mod:`auv_formation_env.scenarios.conditions`.
        position_limit: a vehicle farther than this [m] from the reference centre
            eta^d(t) on any axis ends the episode (``state_exploded``). Measured from
            the reference, so a survey far from the origin is not cut short.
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
    position_limit: float = 1e4
    name: str = "custom"

    def __post_init__(self) -> None:
        for name, typ in (
            ("graph", CommGraph),
            ("formation", Formation),
            ("trajectory", Trajectory),
            ("disturbance", SinusoidalDisturbance),
            ("conditions", Conditions),
        ):
            if not isinstance(getattr(self, name), typ):
                raise ValueError(f"Scenario: {name} must be a {typ.__name__}, got {type(getattr(self, name)).__name__}")
        if not isinstance(self.name, str):
            raise ValueError(f"Scenario: name must be a string, got {short(self.name)}")
        n = self.graph.n_agents
        if self.formation.n_agents != n:
            raise ValueError(
                f"Scenario: the formation has {self.formation.n_agents} offsets but the graph has {n} agents"
            )
        vehicles = _coerce_vehicles(self.vehicles, n, "vehicles")
        object.__setattr__(self, "vehicles", vehicles or (VehicleParams.paper(),) * n)
        object.__setattr__(self, "nominal_vehicles", _coerce_vehicles(self.nominal_vehicles, n, "nominal_vehicles"))
        counts = [v.n_thrusters for v in self.vehicles]
        if len(set(counts)) > 1:
            raise ValueError(
                f"Scenario: vehicles: every vehicle needs the same number of thrusters (or none), got {counts}"
            )
        for name in ("duration", "dt", "tau_max", "position_limit"):
            if check_real(getattr(self, name), f"Scenario: {name}") <= 0:
                raise ValueError(f"Scenario: {name} must be a positive number, got {short(getattr(self, name))}")
        if self.dt < limit("dt_min"):
            raise ValueError(f"Scenario: dt = {short(self.dt)} s is below the limit {limit('dt_min'):g} s")
        if self.dt > self.duration:
            raise ValueError(f"Scenario: dt ({self.dt}) is longer than the duration ({self.duration})")
        if self.duration / self.dt > limit("episode_steps"):
            raise ValueError(
                f"Scenario: duration / dt = {self.duration / self.dt:.3g} control steps is above the limit "
                f"{limit('episode_steps'):g} (shorten the episode or lengthen dt)"
            )
        check_int(self.substeps, "Scenario: substeps", 1, limit("substeps"))
        self.conditions.actuator_delay_substeps(self.dt, self.substeps)  # (refuses one that rounds to none)
        check_real(self.init_pos_noise, "Scenario: init_pos_noise", 0.0, 1e4)
        check_real(self.init_att_noise, "Scenario: init_att_noise", 0.0, 1.0)
        for name in ("initial_eta", "initial_nu"):
            val = getattr(self, name)
            where = f"Scenario: {name}"
            if val is None and name == "initial_eta":
                # default: every vehicle at its place in the formation at t = 0
                with np.errstate(all="ignore"):  # a non-finite reference is named below
                    ref0 = np.asarray(self.trajectory(0.0)[0], dtype=float)
                val = ref0[None, :] + self.formation.offsets
                where = "Scenario: initial_eta (the formation offsets around the trajectory at t = 0)"
            # a body velocity beyond the velocity limit (1000 m/s, rad/s) would end the episode at once
            top = 1e3 if name == "initial_nu" else None
            arr = np.zeros((n, 6)) if val is None else real_array(val, where, shape=(n, 6), maximum=top)
            if name == "initial_eta" and np.any(np.abs(arr[:, 4]) >= np.pi / 2):
                i = int(np.flatnonzero(np.abs(arr[:, 4]) >= np.pi / 2)[0])
                raise ValueError(
                    f"{where}: the pitch |theta| of agent {i} must be below pi/2 (Euler-angle singularity), "
                    f"got {arr[i, 4]:g}"
                )
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        try:
            self.disturbance.table(n)
        except ValueError:
            shapes = {k: list(np.shape(getattr(self.disturbance, k))) for k in ("amplitude", "omega", "phase", "bias")}
            raise ValueError(f"Scenario: the disturbance's fields {shapes} do not fit {n} agents x 6 DOF") from None
        check_reference(self.trajectory, self.duration, "Scenario")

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
            "position_limit": self.position_limit,
        }
        if self.nominal_vehicles is not None:
            d["nominal_vehicles"] = [v.to_dict() for v in self.nominal_vehicles]
        d["conditions"] = self.conditions.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """Build a scenario from its description (the format of :meth:`to_dict` and of scenario files).

        Every section may be written out in full (as :meth:`to_dict` does) or by
        preset; see the README's scenario-file reference. Errors name the field.
        """
        if not isinstance(data, dict):
            raise ValueError(f"Scenario: expected a table of fields, got {type(data).__name__}")
        check_description_size(data)
        unknown = unknown_keys(data)
        if unknown:  # every typo of a file at once, each with its closest valid key
            raise ValueError(f"Scenario: unknown key(s): {'; '.join(unknown)}")
        for req in ("graph", "formation"):
            if req not in data:
                raise ValueError(f"Scenario: missing required key {short(req)}")
        n = _n_agents(data)
        kw: dict[str, Any] = {k: v for k, v in data.items() if k != "n_agents"}
        kw["graph"] = _graph_from(data["graph"], n)
        kw["formation"] = _formation_from(data["formation"], n)
        if "trajectory" in data:
            _expect(data["trajectory"], dict, "trajectory")
            kw["trajectory"] = trajectory_from_dict(data["trajectory"])
        for key in ("vehicles", "nominal_vehicles"):
            if data.get(key) is not None:
                kw[key] = _vehicles_from(data[key], n, key)
        if "disturbance" in data:
            kw["disturbance"] = _disturbance_from(data["disturbance"])
        if "conditions" in data:
            kw["conditions"] = Conditions.from_dict(data["conditions"])
        if isinstance(data.get("initial_eta"), str):
            if data["initial_eta"] != "formation":
                raise ValueError(
                    f"Scenario: initial_eta is an [N, 6] array or 'formation', got {short(data['initial_eta'])}"
                )
            kw["initial_eta"] = None
        return cls(**kw)  # __post_init__ checks the remaining fields

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> Scenario:
        """Read a scenario file: TOML (``.toml``) or YAML (``.yaml``/``.yml``), same fields as :meth:`from_dict`."""
        p = Path(path)
        name = short(str(p), 200)
        suffix = p.suffix.lower()
        if suffix not in (".toml", ".yaml", ".yml"):
            raise ValueError(
                f"scenario file {name}: use a .toml, .yaml or .yml file (got {short(suffix or 'no suffix')})"
            )
        try:
            st = stat_regular_file(p)
        except FileNotFoundError:
            raise FileNotFoundError(f"scenario file not found: {name}") from None
        except ValueError as exc:
            raise ValueError(f"scenario file {name}: {exc}") from None
        size, most = st.st_size, int(limit("file_bytes"))
        if size == 0:  # (an empty scenario is no scenario; a kernel pseudo-file reports 0 and may block)
            raise ValueError(f"scenario file {name}: empty (or a kernel pseudo-file, which is never read)")
        if size > most:
            raise ValueError(
                f"scenario file {name}: {size} bytes is above the limit {most:g} bytes "
                "(a scenario is a few hundred bytes; large arrays belong in code)"
            )
        try:
            raw = read_at_most(p, most)
        except ValueError as exc:
            raise ValueError(f"scenario file {name}: {exc}") from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"scenario file {name}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
        try:
            data = tomllib.loads(text) if suffix == ".toml" else _load_yaml(text)
        except RecursionError:
            raise ValueError(f"scenario file {name}: nested too deeply to parse") from None
        except (tomllib.TOMLDecodeError, ValueError) as exc:
            if "integer string conversion" in str(exc):  # Python's own limit, in its own words: say what it is
                raise ValueError(
                    f"scenario file {name}: an integer of more than 4300 digits (no field takes a number that large)"
                ) from None
            raise ValueError(f"scenario file {name} cannot be parsed: {short(str(exc), 300)}") from None
        try:
            sc = cls.from_dict(data)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"scenario file {name}: {exc}") from None
        except RecursionError:
            raise ValueError(f"scenario file {name}: nested too deeply") from None
        return sc if "name" in data else sc.replace(name=p.stem)

    def to_file(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`to_dict` as YAML (``.yaml``/``.yml``) or JSON (anything else; JSON is valid YAML)."""
        p = Path(path)
        if p.suffix.lower() in (".yaml", ".yml"):
            import yaml

            p.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        else:
            p.write_text(json.dumps(self.to_dict(), indent=1))


def _load_yaml(text: str) -> Any:
    """YAML with the C loader where PyYAML has it (the pure-Python one takes tens of seconds on megabytes),
    safe (no object construction), and refusing duplicate keys (YAML would keep the last one silently)."""
    import yaml

    base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

    class _Loader(base):  # type: ignore[misc, valid-type]
        pass

    def _mapping(loader: Any, node: Any, deep: bool = False) -> dict[Any, Any]:
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError:
                raise ValueError(f"line {key_node.start_mark.line + 1}: a key must be a plain value") from None
            if key in out:
                raise ValueError(f"line {key_node.start_mark.line + 1}: duplicate key {short(key)}")
            out[key] = loader.construct_object(value_node, deep=deep)
        return out

    _Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise ValueError(str(exc)) from None


_KNOWN_KEYS = {
    "name",
    "n_agents",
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
    "conditions",
    "position_limit",
}


_GRAPH_KEYS = ("preset", "edges", "pinned", "pinning", "seed", "extra_edge_prob")
_FORMATION_KEYS = ("preset", "spacing", "offsets")


def _unknown_in(table: Any, known: Any, where: str) -> list[str]:
    """'where.key' (with the closest known key) for each key of ``table`` that ``known`` lacks."""
    import difflib

    if not isinstance(table, dict):
        return []  # (a wrong type is named when the section is built)
    valid = sorted(str(k) for k in known)
    out = []
    for key in sorted(table, key=str):
        if key not in known:
            close = difflib.get_close_matches(str(key), valid, n=1)
            hint = f" (did you mean {short(close[0])}?)" if close else ""
            name = key if isinstance(key, str) else repr(key)
            out.append(f"{where}{name[:80]}{hint}")
    return out


def unknown_keys(data: dict[str, Any]) -> list[str]:
    """Every unknown key of a scenario description, in every section, named by its path: a file with
    several typos is told about all of them at once."""
    from .trajectory import TRAJECTORIES

    out = _unknown_in(data, _KNOWN_KEYS, "")
    out += _unknown_in(data.get("graph"), _GRAPH_KEYS, "graph.")
    out += _unknown_in(data.get("formation"), _FORMATION_KEYS, "formation.")
    traj = data.get("trajectory")
    if isinstance(traj, dict) and isinstance(traj.get("kind"), str) and traj["kind"] in TRAJECTORIES:
        fields = [f for f in TRAJECTORIES[traj["kind"]].__dataclass_fields__ if not f.startswith("_")]
        out += _unknown_in(traj, ["kind", *fields], "trajectory.")
    for key in ("vehicles", "nominal_vehicles"):
        v = data.get(key)
        for k, table in enumerate(v if isinstance(v, list) else [v]):
            where = f"{key}[{k}]." if isinstance(v, list) else f"{key}."
            out += _unknown_in(table, (*VehicleParams.__dataclass_fields__, "preset", "water", "voltage"), where)
    out += _unknown_in(data.get("disturbance"), SinusoidalDisturbance.__dataclass_fields__, "disturbance.")
    out += _unknown_in(data.get("conditions"), Conditions.__dataclass_fields__, "conditions.")
    return out


def _expect(value: Any, types: type | tuple[type, ...], where: str) -> None:
    """``value`` is one of ``types`` (a bool is not an int here)."""
    types = types if isinstance(types, tuple) else (types,)
    if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
        names = " or ".join(t.__name__ for t in types)
        raise ValueError(f"{where} must be a {names}, got {type(value).__name__} {short(value)}")


def _n_agents(data: dict[str, Any]) -> int:
    """N from ``n_agents`` or from whatever section lists one entry per agent."""
    if "n_agents" in data:
        return check_int(data["n_agents"], "n_agents", 1, limit("n_agents"))
    g, f = data["graph"], data["formation"]
    for where, rows in (
        ("graph.pinning", g.get("pinning") if isinstance(g, dict) else None),
        ("formation.offsets", f.get("offsets") if isinstance(f, dict) else None),
        ("initial_eta", data.get("initial_eta")),
    ):
        if isinstance(rows, list):
            return check_int(len(rows), f"n_agents (the length of {where})", 1, limit("n_agents"))
    raise ValueError("Scenario: give n_agents (the graph and formation are presets, so N cannot be inferred)")


def _graph_from(g: Any, n: int) -> CommGraph:
    _expect(g, dict, "graph")
    check_keys(g, _GRAPH_KEYS, "graph")
    if "pinned" in g and "pinning" in g:
        raise ValueError("graph: give either pinned (agent indices) or pinning (one gain per agent), not both")
    if "pinned" not in g and "pinning" not in g and "preset" not in g:
        raise ValueError("graph: an edge list needs pinned (agent indices) or pinning (one gain per agent)")
    if "pinning" in g:
        _expect(g["pinning"], list, "graph.pinning")
        if len(g["pinning"]) != n:
            raise ValueError(f"graph.pinning has {len(g['pinning'])} gains for {n} agents")
        pinning = real_array(g["pinning"], "graph.pinning")
    else:
        pinned = g.get("pinned", [0])
        _expect(pinned, (list, int), "graph.pinned")
        pinning = pinned_gains(n, pinned)
    if "preset" in g:
        if "edges" in g:
            raise ValueError("graph: give either a preset or edges, not both")
        _expect(g["preset"], str, "graph.preset")
        base = CommGraph.preset(  # checks the name
            g["preset"], n, pinned=[0], seed=g.get("seed", 0), extra_edge_prob=g.get("extra_edge_prob", 0.2)
        )
        return CommGraph(base.adjacency, pinning)
    if "edges" not in g:
        raise ValueError(f"graph: give a preset ({', '.join(GRAPH_PRESETS)}) or an edge list")
    _expect(g["edges"], list, "graph.edges")
    for e in g["edges"]:
        _expect(e, list, "graph.edges[k]")
        if len(e) == 3 and (not isinstance(e[2], (int, float)) or e[2] < 0):
            raise ValueError(f"graph.edges: edge {short(e)} has a negative or non-numeric weight")
    return CommGraph.from_edges(n, [tuple(e) for e in g["edges"]], pinning)


def _formation_from(f: Any, n: int) -> Formation:
    _expect(f, dict, "formation")
    check_keys(f, _FORMATION_KEYS, "formation")
    if ("preset" in f) == ("offsets" in f):
        raise ValueError("formation: give either a preset (with a spacing) or explicit offsets")
    if "preset" in f:
        _expect(f["preset"], str, "formation.preset")
        return Formation.preset(f["preset"], n, f.get("spacing", 10.0))
    _expect(f["offsets"], list, "formation.offsets")
    if len(f["offsets"]) != n:
        raise ValueError(f"formation.offsets has {len(f['offsets'])} rows for {n} agents")
    return Formation(real_array(f["offsets"], "formation.offsets"))


def _disturbance_from(dist: Any) -> SinusoidalDisturbance:
    """A disturbance as a scenario file or an env keyword gives it: "paper", "none" or a table of fields."""
    if dist == "paper" or dist == "none":
        return getattr(SinusoidalDisturbance, dist)()
    if isinstance(dist, str):
        raise ValueError(f"disturbance must be 'paper', 'none' or a table of fields, got {short(dist)}")
    _expect(dist, dict, "disturbance")
    check_keys(dist, SinusoidalDisturbance.__dataclass_fields__, "disturbance")
    return SinusoidalDisturbance(**dist)


def _coerce_vehicles(v: Any, n: int, where: str) -> tuple[VehicleParams, ...] | None:
    """A scenario's vehicles as given to the constructor or a keyword override: None (the default), one
    VehicleParams or one table for every vehicle, 'paper', or one per agent (VehicleParams or tables)."""
    if v is None or (isinstance(v, tuple) and len(v) == 0):  # (the default: the paper's vehicle)
        return None
    if isinstance(v, list) and len(v) == 0:  # an empty list is a mistake, not a request for the default
        raise ValueError(
            f"Scenario: {where} is an empty list; give one vehicle for every agent, one table or preset name for "
            "all of them, or leave it out for the paper's vehicle"
        )
    if isinstance(v, VehicleParams):
        return (v,) * n
    if isinstance(v, (str, dict)):
        return _vehicles_from(v, n, where)
    if isinstance(v, (list, tuple)):
        if v and all(isinstance(x, VehicleParams) for x in v):
            if len(v) != n:
                raise ValueError(
                    f"Scenario: {where} lists {len(v)} VehicleParams for {n} agents (give one for every vehicle, "
                    "or one per agent)"
                )
            return tuple(v)
        return _vehicles_from(list(v), n, where)
    raise FieldError(
        f"Scenario: {where} must be a VehicleParams or a table (every vehicle), 'paper', or a list with one per "
        f"agent, got {type(v).__name__} {short(v)}"
    )


def _vehicles_from(v: Any, n: int, where: str) -> tuple[VehicleParams, ...]:
    """'paper', one table for every vehicle, or a list of N tables (fields default to the paper's vehicle)."""
    if isinstance(v, str):  # a vehicle preset: "paper", "bluerov2_heavy"
        try:
            return (VehicleParams.preset(v),) * n
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
    if isinstance(v, dict):
        return (_vehicle(v, where),) * n
    _expect(v, list, where)
    if len(v) != n:
        raise ValueError(f"{where} lists {len(v)} vehicles for {n} agents")
    out = []
    for k, item in enumerate(v):
        _expect(item, dict, f"{where}[{k}]")
        out.append(_vehicle(item, f"{where}[{k}]"))
    return tuple(out)


def _vehicle(table: dict[str, Any], where: str) -> VehicleParams:
    """One vehicle's table; its errors say which entry of the scenario they are about."""
    try:
        return VehicleParams.from_dict(table)
    except FieldError as exc:
        raise FieldError(f"{where}: {exc}") from None
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


_PRESET_DIR = Path(__file__).parent  # (the preset files sit beside this module)


def _file_preset(path: Path) -> Any:
    return lambda: Scenario.from_file(path)


#: preset name -> factory. "paper" is Section IV; the others are the scenario files shipped in
#: ``auv_formation_env/scenarios/`` (each one also an example of the file format).
PRESETS: dict[str, Any] = {"paper": Scenario.paper} | {
    p.stem: _file_preset(p) for p in sorted(_PRESET_DIR.glob("*.toml"))
}


#: what every env constructor accepts as ``scenario``
ScenarioLike = str | os.PathLike[str] | Scenario | dict[str, Any]


def make_scenario(scenario: ScenarioLike | None = "paper", **changes: Any) -> Scenario:
    """Resolve a preset name, a scenario file path, a dict or a Scenario, then apply field ``changes``."""
    if scenario is None:
        scenario = "paper"
    if isinstance(scenario, os.PathLike) or (
        isinstance(scenario, str)
        and (Path(scenario).suffix.lower() in (".toml", ".yaml", ".yml") or os.sep in scenario)
    ):
        sc = Scenario.from_file(scenario)
    elif isinstance(scenario, str):
        if scenario not in PRESETS:
            close = closest(scenario, PRESETS)
            hint = f"did you mean {close!r}? " if close else ""
            raise ValueError(
                f"unknown scenario preset {short(scenario)}; {hint}known presets are {sorted(PRESETS)} "
                "(or give a .toml/.yaml file path)"
            )
        sc = PRESETS[scenario]()
    elif isinstance(scenario, dict):
        sc = Scenario.from_dict(scenario)
    elif isinstance(scenario, Scenario):
        sc = scenario
    else:
        raise TypeError(
            f"scenario must be a preset name, a file path, a dict or a Scenario, got {type(scenario).__name__}"
        )
    if changes:
        fields = set(Scenario.__dataclass_fields__)
        unknown = set(changes) - fields
        if unknown:
            raise TypeError(f"unknown scenario option(s) {sorted(unknown)}; known options are {sorted(fields)}")
        if isinstance(changes.get("conditions"), dict):  # e.g. an [env.conditions] table of a training config
            changes["conditions"] = Conditions.from_dict(changes["conditions"])
        if isinstance(changes.get("disturbance"), (str, dict)):  # "paper", "none" or a table, as in a file
            changes["disturbance"] = _disturbance_from(changes["disturbance"])
        sc = sc.replace(**changes)
    return sc
