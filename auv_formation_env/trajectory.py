"""Reference trajectories of the formation centre, with analytic derivatives.

Each trajectory maps time ``t`` (any shape) to pose, velocity and acceleration
``[..., 6]`` (x, y, z, phi, theta, psi). Derivatives are analytic because the
controllers feed ``eta_ddot^d`` forward: a finite-difference estimate would add
noise of order ``1/dt^2`` times rounding to every control input.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ._fields import check_keys, check_real, limit, real_array

Array = np.ndarray


class Trajectory:
    """Base class: subclasses implement :meth:`position` returning (p, v, a) for x, y, z."""

    kind: ClassVar[str] = ""
    attitude: tuple[float, float, float]

    def position(self, t: Array) -> tuple[Array, Array, Array]:
        raise NotImplementedError

    def __call__(self, t: Any) -> tuple[Array, Array, Array]:
        """(eta^d, eta_dot^d, eta_ddot^d) at ``t``, each [..., 6]."""
        t = np.asarray(t, dtype=float)
        p, v, a = self.position(t)
        att = np.broadcast_to(np.asarray(self.attitude, dtype=float), t.shape + (3,))
        z = np.zeros(t.shape + (3,))
        return (
            np.concatenate([p, att], -1),
            np.concatenate([v, z], -1),
            np.concatenate([a, z], -1),
        )

    def to_dict(self) -> dict[str, Any]:
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}
        return {"kind": self.kind, **d}


def _stack(*cols: Array) -> Array:
    return np.stack(np.broadcast_arrays(*cols), -1)


@dataclass(frozen=True)
class PaperTrajectory(Trajectory):
    """eta_1^d(t) = [30 - 30 e^-t, 5 t, 2 t] (paper, Section IV), scaled by the fields."""

    kind: ClassVar[str] = "paper"
    amplitude: float = 30.0
    rate: float = 1.0
    velocity: tuple[float, float] = (5.0, 2.0)
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def position(self, t: Array) -> tuple[Array, Array, Array]:
        e = np.exp(-self.rate * t)
        vy, vz = self.velocity
        zero = np.zeros_like(t)
        p = _stack(self.amplitude * (1 - e), vy * t, vz * t)
        v = _stack(self.amplitude * self.rate * e, vy + zero, vz + zero)
        a = _stack(-self.amplitude * self.rate**2 * e, zero, zero)
        return p, v, a


@dataclass(frozen=True)
class StraightLine(Trajectory):
    """p(t) = start + velocity t."""

    kind: ClassVar[str] = "line"
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity: tuple[float, float, float] = (1.0, 0.0, 0.0)
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def position(self, t: Array) -> tuple[Array, Array, Array]:
        s, v = np.asarray(self.start), np.asarray(self.velocity)
        tt = t[..., None]
        return s + v * tt, np.broadcast_to(v, tt.shape[:-1] + (3,)).copy(), np.zeros(t.shape + (3,))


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
            raise ValueError(f"trajectory {self.kind!r}: radius must be > 0, got {self.radius!r}")

    def position(self, t: Array) -> tuple[Array, Array, Array]:
        w = self.speed / self.radius
        c, s = np.cos(w * t), np.sin(w * t)
        cx, cy, cz = self.center
        r = self.radius
        p = _stack(cx + r * c, cy + r * s, cz + self.climb * t)
        v = _stack(-r * w * s, r * w * c, self.climb + 0 * t)
        a = _stack(-r * w * w * c, -r * w * w * s, 0 * t)
        return p, v, a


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
                raise ValueError(f"trajectory 'lawnmower': {name} must be > 0, got {getattr(self, name)!r}")

    def position(self, t: Array) -> tuple[Array, Array, Array]:
        with np.errstate(all="ignore"):  # np.where evaluates the branch it then discards (a turn's 1/r)
            return self._position(t)

    def _position(self, t: Array) -> tuple[Array, Array, Array]:
        v, L, r = self.speed, self.leg_length, self.spacing / 2
        x0, y0, z0 = self.start
        period = L + np.pi * r
        s = v * t
        k = np.floor(s / period)
        u = s - k * period
        fwd = np.mod(k, 2) == 0  # even legs head +x, odd legs -x
        d = np.where(fwd, 1.0, -1.0)
        xs = np.where(fwd, x0, x0 + L)  # where the leg starts
        yk = y0 + k * self.spacing
        on_leg = u < L
        phi = np.clip((u - L) / r, 0.0, np.pi)
        sp, cp = np.sin(phi), np.cos(phi)
        zero = np.zeros_like(t)
        # turn centre at (leg end, yk + r); leg end = xs + d L
        px = np.where(on_leg, xs + d * u, xs + d * L + d * r * sp)
        py = np.where(on_leg, yk, yk + r - r * cp)
        vx = np.where(on_leg, d * v, d * v * cp)
        vy = np.where(on_leg, 0.0, v * sp)
        ax = np.where(on_leg, 0.0, -d * v * v / r * sp)
        ay = np.where(on_leg, 0.0, v * v / r * cp)
        return _stack(px, py, z0 + zero), _stack(vx, vy, zero), _stack(ax, ay, zero)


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
                f"trajectory 'waypoints': waypoints must be [M >= 2, 3] finite values, got {self.waypoints!r}"
            )
        object.__setattr__(self, "waypoints", tuple(tuple(float(c) for c in row) for row in w))
        if self.times is None:
            if not self.speed > 0:
                raise ValueError(f"trajectory 'waypoints': speed must be > 0, got {self.speed!r}")
            tk = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(w, axis=0), axis=1))]) / self.speed
            if np.any(np.diff(tk) <= 0):
                raise ValueError("trajectory 'waypoints': consecutive waypoints must differ")
        else:
            tk = np.asarray(self.times, dtype=float)
            if tk.shape != (w.shape[0],) or np.any(np.diff(tk) <= 0):
                raise ValueError("trajectory 'waypoints': times must be increasing, one per waypoint")
            object.__setattr__(self, "times", tuple(float(x) for x in tk))
        object.__setattr__(self, "_spline", CubicSpline(tk, w, bc_type="clamped"))
        object.__setattr__(self, "_t_end", float(tk[-1]))

    def position(self, t: Array) -> tuple[Array, Array, Array]:
        sp = self._spline  # type: ignore[attr-defined]
        tc = np.clip(t, 0.0, self._t_end)  # type: ignore[attr-defined]
        inside = ((t >= 0) & (t <= self._t_end))[..., None]  # type: ignore[attr-defined]
        return sp(tc), np.where(inside, sp(tc, 1), 0.0), np.where(inside, sp(tc, 2), 0.0)

    def to_dict(self) -> dict[str, Any]:
        d = {"kind": self.kind, "waypoints": [list(w) for w in self.waypoints], "speed": self.speed}
        if self.times is not None:
            d["times"] = list(self.times)
        d["attitude"] = list(self.attitude)
        return d


TRAJECTORIES: dict[str, type[Trajectory]] = {
    c.kind: c for c in (PaperTrajectory, StraightLine, Helix, Circle, Lawnmower, WaypointPath)
}


def trajectory_from_dict(data: dict[str, Any]) -> Trajectory:
    """A trajectory from its table: every field checked (a number, a fixed-length vector, or the waypoint
    list, within the package's limits) and named in the error, before the dataclass sees it."""
    data = dict(data)
    kind = data.pop("kind", None)
    if not isinstance(kind, str) or kind not in TRAJECTORIES:
        raise ValueError(f"trajectory: unknown kind {kind!r}; known kinds are {sorted(TRAJECTORIES)}")
    cls = TRAJECTORIES[kind]
    known = {f.name: f for f in dataclasses.fields(cls) if not f.name.startswith("_")}
    check_keys(data, known, f"trajectory {kind!r}")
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
        raise ValueError(f"trajectory {kind!r}: {exc}") from None
