"""Reference trajectories of the formation centre, with analytic derivatives.

Each trajectory maps time ``t`` (any shape) to pose, velocity and acceleration
``[..., 6]`` (x, y, z, phi, theta, psi). Derivatives are analytic because the
controllers feed ``eta_ddot^d`` forward: a finite-difference estimate would add
noise of order ``1/dt^2`` times rounding to every control input.

The built-in kinds are evaluated by one compiled kernel (:func:`_reference_kernel`)
from a packed parameter vector: the reference is evaluated at every control step,
and for one environment numpy's per-call overhead (a dozen small array operations)
cost more than the rest of the step. A user's own kind subclasses
:class:`Trajectory` and implements :meth:`Trajectory.position` in numpy.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numba
import numpy as np

from .._fields import check_keys, check_real, limit, real_array, short

Array = np.ndarray

# kernel codes of the built-in kinds (the packed vector starts with the attitude, 3 values)
_PAPER, _LINE, _HELIX, _LAWNMOWER, _WAYPOINTS = range(5)


@numba.njit(cache=True, nogil=True)
def _reference_kernel(code: int, p: np.ndarray, t: np.ndarray, out: np.ndarray) -> None:
    """out[:, k] = (pose, vel, acc) of the reference at t[k] of the kind ``code`` with packed parameters
    ``p`` (attitude first, then the kind's fields in :meth:`Trajectory._packed` order). The attitude is
    held: its rates are zero."""
    pose, vel, acc = out[0], out[1], out[2]
    for k in range(t.shape[0]):
        tk = t[k]
        for j in range(3):
            pose[k, 3 + j] = p[j]
            vel[k, 3 + j] = 0.0
            acc[k, 3 + j] = 0.0
            acc[k, j] = 0.0
        if code == _PAPER:  # amplitude A, rate k, velocity (vy, vz)
            amp, rate, vy, vz = p[3], p[4], p[5], p[6]
            e = math.exp(-rate * tk)
            pose[k, 0], pose[k, 1], pose[k, 2] = amp * (1.0 - e), vy * tk, vz * tk
            vel[k, 0], vel[k, 1], vel[k, 2] = amp * rate * e, vy, vz
            acc[k, 0] = -amp * rate**2 * e
        elif code == _LINE:  # start (3), velocity (3)
            for j in range(3):
                pose[k, j] = p[3 + j] + p[6 + j] * tk
                vel[k, j] = p[6 + j]
        elif code == _HELIX:  # radius, speed, climb, center (3)
            r, climb = p[3], p[5]
            w = p[4] / r
            c, s = math.cos(w * tk), math.sin(w * tk)
            pose[k, 0], pose[k, 1], pose[k, 2] = p[6] + r * c, p[7] + r * s, p[8] + climb * tk
            vel[k, 0], vel[k, 1], vel[k, 2] = -r * w * s, r * w * c, climb
            acc[k, 0], acc[k, 1] = -r * w * w * c, -r * w * w * s
        elif code == _LAWNMOWER:  # start (3), leg_length, spacing, speed
            x0, y0, z0, L, v = p[3], p[4], p[5], p[6], p[8]
            r = p[7] / 2
            period = L + math.pi * r
            s = v * tk
            n = math.floor(s / period)
            u = s - n * period
            d = 1.0 if n % 2 == 0 else -1.0  # even legs head +x, odd legs -x
            xs = x0 if d > 0 else x0 + L  # where the leg starts
            yk = y0 + n * p[7]
            pose[k, 2], vel[k, 2] = z0, 0.0
            if u < L:
                pose[k, 0], pose[k, 1] = xs + d * u, yk
                vel[k, 0], vel[k, 1] = d * v, 0.0
            else:  # the half turn about (leg end, yk + r); the acceleration jumps to v^2 / r
                phi = min(max((u - L) / r, 0.0), math.pi)
                sp, cp = math.sin(phi), math.cos(phi)
                pose[k, 0], pose[k, 1] = xs + d * L + d * r * sp, yk + r - r * cp
                vel[k, 0], vel[k, 1] = d * v * cp, v * sp
                acc[k, 0], acc[k, 1] = -d * v * v / r * sp, v * v / r * cp
        else:  # waypoints: M knots x[M], then the spline's coefficients c[4, M - 1, 3] (SciPy's PPoly order)
            m = int(p[3])
            x = p[4 : 4 + m]
            c = p[4 + m : 4 + m + 12 * (m - 1)].reshape((4, m - 1, 3))
            inside = 0.0 <= tk <= x[m - 1]  # (0 <= t <= t_end; before the first knot: extrapolated)
            tc = min(max(tk, 0.0), x[m - 1])
            i = 0
            while i < m - 2 and tc >= x[i + 1]:
                i += 1
            h = tc - x[i]
            for j in range(3):
                c0, c1, c2, c3 = c[0, i, j], c[1, i, j], c[2, i, j], c[3, i, j]
                pose[k, j] = ((c0 * h + c1) * h + c2) * h + c3
                vel[k, j] = ((3.0 * c0 * h + 2.0 * c1) * h + c2) if inside else 0.0
                acc[k, j] = (6.0 * c0 * h + 2.0 * c1) if inside else 0.0


class Trajectory:
    """Base class of the reference trajectories.

    A user's own kind subclasses it and implements :meth:`position` (numpy, any shape of ``t``); the
    built-in kinds set ``_code`` and :meth:`_packed` and are evaluated by the compiled kernel (a subclass
    of a built-in kind that overrides :meth:`position` is evaluated through its override).
    """

    kind: ClassVar[str] = ""
    _code: ClassVar[int] = -1  # the compiled kernel's kind code (-1: evaluate position() in numpy)
    _kernel: ClassVar[int] = -1  # the built-in ancestor's code (its position() under an override)
    attitude: tuple[float, float, float]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "_code" in cls.__dict__:
            cls._kernel = cls._code
        elif "position" in cls.__dict__:
            cls._code = -1

    def _packed(self) -> tuple[float, ...]:
        """The kind's fields after the attitude, in the kernel's order (built-in kinds)."""
        raise NotImplementedError

    def _params(self) -> np.ndarray:
        try:
            return self.__dict__["_packed_params"]
        except KeyError:
            p = None
        if p is None:
            p = np.array([*self.attitude, *self._packed()], dtype=float)
            object.__setattr__(self, "_packed_params", p)  # (frozen dataclasses: cached once)
        return p

    def _evaluate(self, t: Array, code: int) -> tuple[Array, Array, Array]:
        if t.ndim == 1 and t.flags.c_contiguous:  # (the simulator's clocks [B]: once a step)
            out = np.empty((3, t.shape[0], 6))
            _reference_kernel(code, self._params(), t, out)
            return out[0], out[1], out[2]
        out = np.empty((3, t.size, 6))
        _reference_kernel(code, self._params(), np.ascontiguousarray(t).reshape(-1), out)
        shape = t.shape + (6,)
        return out[0].reshape(shape), out[1].reshape(shape), out[2].reshape(shape)

    def position(self, t: Array) -> tuple[Array, Array, Array]:
        """(p, v, a) of x, y, z at ``t``, each [..., 3]: a user's kind implements this."""
        if self._kernel < 0:
            raise NotImplementedError(f"{type(self).__name__} must implement position(t)")
        return tuple(part[..., :3] for part in self._evaluate(np.asarray(t, dtype=float), self._kernel))  # type: ignore[return-value]

    def __call__(self, t: Any) -> tuple[Array, Array, Array]:
        """(eta^d, eta_dot^d, eta_ddot^d) at ``t``, each [..., 6]."""
        if type(t) is not np.ndarray or t.dtype != np.float64:
            t = np.asarray(t, dtype=float)
        if self._code >= 0:
            return self._evaluate(t, self._code)
        p, v, a = self.position(t)
        att = np.broadcast_to(np.asarray(self.attitude, dtype=float), t.shape + (3,))
        z = np.zeros(t.shape + (3,))
        return (
            np.concatenate([p, att], -1),
            np.concatenate([v, z], -1),
            np.concatenate([a, z], -1),
        )

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        return {"kind": self.kind, **{k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}}


@dataclass(frozen=True)
class PaperTrajectory(Trajectory):
    """eta_1^d(t) = [30 - 30 e^-t, 5 t, 2 t] (paper, Section IV), scaled by the fields."""

    kind: ClassVar[str] = "paper"
    amplitude: float = 30.0
    rate: float = 1.0
    velocity: tuple[float, float] = (5.0, 2.0)
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)

    _code: ClassVar[int] = _PAPER

    def _packed(self) -> tuple[float, ...]:
        return (self.amplitude, self.rate, *self.velocity)


@dataclass(frozen=True)
class StraightLine(Trajectory):
    """p(t) = start + velocity t."""

    kind: ClassVar[str] = "line"
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity: tuple[float, float, float] = (1.0, 0.0, 0.0)
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)

    _code: ClassVar[int] = _LINE

    def _packed(self) -> tuple[float, ...]:
        return (*self.start, *self.velocity)


@dataclass(frozen=True)
class Helix(Trajectory):
    """Circle of ``radius`` in the horizontal plane at ``speed`` (m/s), climbing at ``climb`` (m/s).

    ``climb = 0`` is a horizontal circle.
    """

    kind: ClassVar[str] = "helix"
    radius: float = 20.0
    speed: float = 2.0
    climb: float = 0.0
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ValueError(f"trajectory {short(self.kind)}: radius must be > 0, got {short(self.radius)}")

    _code: ClassVar[int] = _HELIX

    def _packed(self) -> tuple[float, ...]:
        return (self.radius, self.speed, self.climb, *self.center)


@dataclass(frozen=True)
class Circle(Helix):
    """Horizontal circle (a helix that does not climb)."""

    kind: ClassVar[str] = "circle"
    climb: float = field(default=0.0)


@dataclass(frozen=True)
class Lawnmower(Trajectory):
    """Survey pattern at constant ``speed``: legs of ``leg_length`` along +x/-x, ``spacing`` apart in +y,
    joined by half circles of radius spacing / 2, at depth ``start[2]``. Starts at ``start`` heading +x.

    Velocity is continuous; the acceleration jumps to the centripetal ``speed^2 / r`` at
    the start of each turn (as a real survey path does).
    """

    kind: ClassVar[str] = "lawnmower"
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    leg_length: float = 60.0
    spacing: float = 20.0
    speed: float = 1.5
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("leg_length", "spacing", "speed"):
            if not getattr(self, name) > 0:
                raise ValueError(f"trajectory 'lawnmower': {name} must be > 0, got {short(getattr(self, name))}")
        # a leg and a turn must each take a positive, finite time (a 5e-324 m leg at 1e9 m/s takes none)
        for name, length in (("leg_length", self.leg_length), ("spacing", 0.5 * np.pi * self.spacing)):
            duration = length / self.speed
            if not (np.isfinite(duration) and duration > 0 and np.isfinite(self.speed / length)):
                raise ValueError(
                    f"trajectory 'lawnmower': {name} {short(getattr(self, name))} at speed {short(self.speed)} "
                    "gives a leg or turn of no time or of unbounded time; use lengths and a speed of ordinary size"
                )

    _code: ClassVar[int] = _LAWNMOWER

    def _packed(self) -> tuple[float, ...]:
        return (*self.start, self.leg_length, self.spacing, self.speed)


@dataclass(frozen=True)
class WaypointPath(Trajectory):
    """C2 cubic spline through ``waypoints`` [M, 3], at rest at both ends (clamped), then holding the last one.

    Times are ``times`` if given, else from the chord lengths at mean ``speed``.
    SciPy's ``CubicSpline`` builds it: a tested solver of the spline system whose
    piecewise polynomials give exact velocity and acceleration.
    """

    kind: ClassVar[str] = "waypoints"
    waypoints: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0), (40.0, 20.0, 5.0), (80.0, 0.0, 10.0))
    speed: float = 1.5
    times: tuple[float, ...] | None = None
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicSpline

        w = np.asarray(self.waypoints, dtype=float)
        if w.ndim != 2 or w.shape[1] != 3 or w.shape[0] < 2 or not np.all(np.isfinite(w)):
            raise ValueError(
                f"trajectory 'waypoints': waypoints must be [M >= 2, 3] finite values, got {short(self.waypoints)}"
            )
        object.__setattr__(self, "waypoints", tuple(tuple(float(c) for c in row) for row in w))
        if self.times is None:
            if not self.speed > 0:
                raise ValueError(f"trajectory 'waypoints': speed must be > 0, got {short(self.speed)}")
            with np.errstate(over="ignore", invalid="ignore"):
                tk = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(w, axis=0), axis=1))]) / self.speed
            if not np.all(np.isfinite(tk)):
                raise ValueError(
                    f"trajectory 'waypoints': at speed {short(self.speed)} the path's times overflow (give a speed "
                    "of ordinary size)"
                )
            if np.any(np.diff(tk) <= 0):
                raise ValueError("trajectory 'waypoints': consecutive waypoints must differ")
        else:
            tk = np.asarray(self.times, dtype=float)
            if tk.shape != (w.shape[0],) or not np.all(np.isfinite(tk)) or np.any(np.diff(tk) <= 0):
                raise ValueError("trajectory 'waypoints': times must be increasing, one per waypoint")
            object.__setattr__(self, "times", tuple(float(x) for x in tk))
        object.__setattr__(self, "_spline", CubicSpline(tk, w, bc_type="clamped"))

    _code: ClassVar[int] = _WAYPOINTS

    def _packed(self) -> tuple[float, ...]:
        sp = self._spline  # type: ignore[attr-defined]
        return (len(sp.x), *sp.x, *np.ascontiguousarray(sp.c, dtype=float).reshape(-1))

    def to_dict(self) -> dict[str, Any]:
        d = {"kind": self.kind, "waypoints": [list(w) for w in self.waypoints], "speed": self.speed}
        if self.times is not None:
            d["times"] = list(self.times)
        d["attitude"] = list(self.attitude)
        return d


def check_reference(trajectory: Trajectory, t_end: float, where: str) -> None:
    """Refuse, naming ``where``, a trajectory whose pose, velocity or acceleration is non-finite or beyond
    the magnitude limit anywhere on [0, t_end] (201 points): the env reads it at every step."""
    t = np.linspace(0.0, t_end, 201)
    with np.errstate(all="ignore"):  # an overflow shows up as a non-finite value, named below
        ref = trajectory(t)
    for part, arr in zip(("pose", "velocity", "acceleration"), ref, strict=True):
        bad = ~np.all(np.isfinite(arr) & (np.abs(arr) <= limit("magnitude")), axis=-1)
        if bad.any():
            raise ValueError(
                f"{where}: the trajectory ({trajectory.kind}) gives a non-finite or out-of-range "
                f"reference {part} at t = {t[bad][0]:g} s"
            )


TRAJECTORIES: dict[str, type[Trajectory]] = {
    c.kind: c for c in (PaperTrajectory, StraightLine, Helix, Circle, Lawnmower, WaypointPath)
}


def trajectory_from_dict(data: dict[str, Any]) -> Trajectory:
    """A trajectory from its table: every field checked (a number, a fixed-length vector, or the waypoint
    list, within the package's limits) and named in the error, before the dataclass sees it."""
    data = dict(data)
    if "kind" not in data:
        raise ValueError(f"trajectory: missing required key 'kind' (one of {sorted(TRAJECTORIES)})")
    kind = data.pop("kind")
    if not isinstance(kind, str) or kind not in TRAJECTORIES:
        raise ValueError(f"trajectory: unknown kind {short(kind)}; known kinds are {sorted(TRAJECTORIES)}")
    cls = TRAJECTORIES[kind]
    known = {f.name: f for f in dataclasses.fields(cls) if not f.name.startswith("_")}
    check_keys(data, known, f"trajectory {short(kind)}")
    kw: dict[str, Any] = {}
    for key, value in data.items():
        where = f"trajectory.{key}"
        default = known[key].default
        if key == "waypoints":
            w = real_array(value, where)
            if w.ndim != 2 or w.shape[1] != 3 or not 2 <= w.shape[0] <= limit("waypoints"):
                raise ValueError(
                    f"{where} must be [M, 3] with 2 <= M <= {limit('waypoints'):g}, got shape {list(w.shape)}"
                )
            kw[key] = tuple(tuple(float(c) for c in row) for row in w)
        elif key == "times":
            kw[key] = None if value is None else tuple(float(x) for x in real_array(value, where).reshape(-1))
        elif isinstance(default, tuple):
            kw[key] = tuple(float(x) for x in real_array(value, where, shape=(len(default),)))
        else:
            kw[key] = check_real(value, where)
    try:
        return cls(**kw)
    except TypeError as exc:  # a wrong type inside the dataclass arithmetic
        raise ValueError(f"trajectory {short(kind)}: {exc}") from None
