"""Environmental disturbances d_i(t) (body frame, force/moment).

A disturbance is ``bias + amplitude * sin(omega t + phase)`` per DOF and per
agent. That family holds the paper's disturbance exactly
(``2.5 sin t, 2.5 cos t, ...``; cos t = sin(t + pi/2)) and any constant or
single-tone load, and it is evaluated inside the integrator at every RK4
stage time (no per-step hold, no Python callback in the hot loop).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._fields import real_array


@dataclass(frozen=True, eq=False)
class SinusoidalDisturbance:
    """Per-agent, per-DOF sinusoid. Each field broadcasts to [N, 6]."""

    amplitude: Any = 0.0
    omega: Any = 1.0
    phase: Any = 0.0
    bias: Any = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase", "bias"):
            arr = real_array(getattr(self, name), f"SinusoidalDisturbance.{name}")
            if arr.ndim > 2 or (arr.ndim >= 1 and arr.shape[-1] not in (1, 6)):
                raise ValueError(
                    f"SinusoidalDisturbance.{name}: expected a scalar, 6 values or [N, 6], got shape {arr.shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"SinusoidalDisturbance.{name} must be finite")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def paper(cls) -> SinusoidalDisturbance:
        """d = (2.5 sin t, 2.5 cos t, 2.5 sin t, 0.5 sin t, 0.5 cos t, 0.5 sin t)."""
        h = np.pi / 2
        return cls(amplitude=[2.5, 2.5, 2.5, 0.5, 0.5, 0.5], omega=1.0, phase=[0, h, 0, 0, h, 0])

    @classmethod
    def none(cls) -> SinusoidalDisturbance:
        return cls(amplitude=0.0)

    def table(self, n_agents: int) -> np.ndarray:
        """[N, 4, 6] (amplitude, omega, phase, bias) for the simulator kernel."""
        rows = [np.broadcast_to(getattr(self, k), (n_agents, 6)) for k in ("amplitude", "omega", "phase", "bias")]
        return np.ascontiguousarray(np.stack(rows, axis=1))

    def __call__(self, t: Any, n_agents: int) -> np.ndarray:
        """d(t) as [..., N, 6] (for plotting and tests)."""
        tab = self.table(n_agents)
        t = np.asarray(t, dtype=float)[..., None, None]
        return tab[:, 3] + tab[:, 0] * np.sin(tab[:, 1] * t + tab[:, 2])

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k).tolist() for k in ("amplitude", "omega", "phase", "bias")}
