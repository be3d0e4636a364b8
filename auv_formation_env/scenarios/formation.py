"""Formations as offsets ``c_i`` from the formation centre.

The paper specifies relative postures ``Delta_ij``; specifying each agent's
offset from the centre (the virtual leader) instead is equivalent whenever the
``Delta_ij`` are consistent, and it can never be inconsistent:
``Delta_ij = c_i - c_j`` and each vehicle's own reference is ``eta^d + c_i``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._fields import check_real, real_array, short


@dataclass(frozen=True, eq=False)
class Formation:
    """Per-agent offsets ``c_i`` [N, 6] (position x, y, z and attitude) from the centre.

    ``offsets`` may be given as [N, 3] (positions; attitude offsets zero).
    """

    offsets: np.ndarray

    def __post_init__(self) -> None:
        c = real_array(self.offsets, "Formation: offsets")
        if c.ndim != 2 or c.shape[1] not in (3, 6) or c.shape[0] < 1:
            raise ValueError(f"Formation: offsets must be [N, 3] or [N, 6] (one row per agent), got shape {c.shape}")
        if not np.all(np.isfinite(c)):
            raise ValueError("Formation: offsets must be finite")
        if c.shape[1] == 3:
            c = np.concatenate([c, np.zeros((c.shape[0], 3))], axis=1)
        c.setflags(write=False)
        object.__setattr__(self, "offsets", c)

    @property
    def n_agents(self) -> int:
        return self.offsets.shape[0]

    def delta(self, i: int, j: int) -> np.ndarray:
        """Desired relative posture Delta_ij = c_i - c_j."""
        return self.offsets[i] - self.offsets[j]

    @classmethod
    def from_deltas(cls, n: int, deltas: dict[tuple[int, int], Any], root: int = 0) -> Formation:
        """Offsets from pairwise ``Delta_ij`` along a spanning set; centred at their mean.

        Raises ValueError if the given deltas contradict each other or do not
        connect every agent.
        """
        c: dict[int, np.ndarray] = {root: np.zeros(6)}
        items = {key: _pad6(d) for key, d in deltas.items()}
        changed = True
        while changed:
            changed = False
            for (i, j), d in items.items():
                if j in c and i not in c:
                    c[i] = c[j] + d
                    changed = True
                elif i in c and j not in c:
                    c[j] = c[i] - d
                    changed = True
        if len(c) != n:
            raise ValueError(
                f"Formation: deltas do not connect all {n} agents (missing {sorted(set(range(n)) - set(c))})"
            )
        for (i, j), d in items.items():
            if not np.allclose(c[i] - c[j], d):
                raise ValueError(f"Formation: Delta_{i}{j} = {d.tolist()} contradicts the other deltas")
        off = np.stack([c[k] for k in range(n)])
        off[:, :3] -= off[:, :3].mean(axis=0)
        return cls(off)

    # --- presets ---------------------------------------------------------
    @classmethod
    def paper_square(cls) -> Formation:
        """The paper's 10 m square: Delta_12 = (0,10,0), Delta_23 = (-10,0,0), Delta_34 = (0,-10,0)."""
        return cls(np.array([[-5.0, 5, 0], [-5, -5, 0], [5, -5, 0], [5, 5, 0]]))

    @classmethod
    def polygon(cls, n: int, spacing: float = 10.0) -> Formation:
        """Regular n-gon in the horizontal plane with side ``spacing``."""
        if n == 1:
            return cls(np.zeros((1, 3)))
        radius = spacing / (2 * np.sin(np.pi / n)) if n > 2 else spacing / 2
        ang = 2 * np.pi * np.arange(n) / n
        return cls(np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(n)], 1))

    @classmethod
    def line(cls, n: int, spacing: float = 10.0) -> Formation:
        """Agents abreast along y, centred."""
        y = (np.arange(n) - (n - 1) / 2) * spacing
        return cls(np.stack([np.zeros(n), y, np.zeros(n)], 1))

    @classmethod
    def wedge(cls, n: int, spacing: float = 10.0) -> Formation:
        """A V (leader ahead in x, wings trailing), centred."""
        pts = [(0.0, 0.0)]
        for k in range(1, n):
            rank = (k + 1) // 2
            side = 1 if k % 2 else -1
            pts.append((-rank * spacing, side * rank * spacing))
        p = np.array(pts)
        p -= p.mean(axis=0)
        return cls(np.stack([p[:, 0], p[:, 1], np.zeros(n)], 1))

    @classmethod
    def circle(cls, n: int, spacing: float = 10.0) -> Formation:
        """Alias of :meth:`polygon` (agents evenly on a circle, neighbours ``spacing`` apart)."""
        return cls.polygon(n, spacing)

    @classmethod
    def square(cls, n: int = 4, spacing: float = 10.0) -> Formation:
        """4 agents on a square of side ``spacing`` (the paper's shape at spacing 10)."""
        _require_n("square", n, 4)
        return cls(np.array([[-1.0, 1, 0], [-1, -1, 0], [1, -1, 0], [1, 1, 0]]) * spacing / 2)

    @classmethod
    def tetrahedron(cls, n: int = 4, spacing: float = 10.0) -> Formation:
        """3-D: 4 agents on a regular tetrahedron with edge ``spacing``, centred."""
        _require_n("tetrahedron", n, 4)
        v = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
        return cls(v * spacing / (2 * np.sqrt(2)))

    @classmethod
    def octahedron(cls, n: int = 6, spacing: float = 10.0) -> Formation:
        """3-D: 6 agents on a regular octahedron with edge ``spacing``."""
        _require_n("octahedron", n, 6)
        v = np.concatenate([np.eye(3), -np.eye(3)])
        return cls(v * spacing / np.sqrt(2))

    @classmethod
    def cube(cls, n: int = 8, spacing: float = 10.0) -> Formation:
        """3-D: 8 agents on the corners of a cube with edge ``spacing``."""
        _require_n("cube", n, 8)
        v = np.array([[x, y, z] for x in (-1.0, 1) for y in (-1.0, 1) for z in (-1.0, 1)])
        return cls(v * spacing / 2)

    @classmethod
    def preset(cls, name: str, n: int, spacing: float = 10.0) -> Formation:
        """A preset by name (see :data:`FORMATION_PRESETS`)."""
        if not isinstance(name, str) or name not in FORMATION_PRESETS:
            raise ValueError(f"formation: unknown preset {short(name)}; known presets are {sorted(FORMATION_PRESETS)}")
        if check_real(spacing, "formation.spacing", maximum=1e6) <= 0:
            raise ValueError(f"formation.spacing must be a positive number, got {short(spacing)}")
        return getattr(cls, name)(n, float(spacing))

    def to_dict(self) -> dict[str, Any]:
        return {"offsets": self.offsets.tolist()}


#: preset names, each a Formation constructor (n, spacing)
FORMATION_PRESETS = ("square", "line", "wedge", "polygon", "circle", "tetrahedron", "octahedron", "cube")


def _require_n(name: str, n: int, k: int) -> None:
    if n != k:
        raise ValueError(f"Formation '{name}' has {k} agents, the scenario has {n}")


def _pad6(d: Any) -> np.ndarray:
    """A 3-vector (position) or 6-vector (pose) as a pose 6-vector."""
    d = np.asarray(d, dtype=float).reshape(-1)
    if d.shape[0] not in (3, 6):
        raise ValueError(f"Formation: a delta has 3 or 6 values, got {d.shape[0]}")
    out = np.zeros(6)
    out[: d.shape[0]] = d
    return out
