"""Reference trajectories of the formation centre, with analytic derivatives.

Each trajectory maps time ``t`` (any shape) to pose, velocity and acceleration
``[..., 6]`` (x, y, z, phi, theta, psi). Derivatives are analytic because the
controllers feed ``eta_ddot^d`` forward: a finite-difference estimate would add
noise of order ``1/dt^2`` times rounding to every control input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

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


TRAJECTORIES: dict[str, type[Trajectory]] = {c.kind: c for c in (PaperTrajectory, StraightLine, Helix, Circle)}


def trajectory_from_dict(data: dict[str, Any]) -> Trajectory:
    data = dict(data)
    kind = data.pop("kind", None)
    if kind not in TRAJECTORIES:
        raise ValueError(f"trajectory: unknown kind {kind!r}; known kinds are {sorted(TRAJECTORIES)}")
    cls = TRAJECTORIES[kind]
    fields = set(cls.__dataclass_fields__)
    unknown = set(data) - fields
    if unknown:
        raise ValueError(f"trajectory {kind!r}: unknown key(s) {sorted(unknown)}; known keys are {sorted(fields)}")
    return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()})
