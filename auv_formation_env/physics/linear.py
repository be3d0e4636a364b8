"""The vehicle model linearised about a straight cruise: the open-loop modes a controller has to hold.

A vehicle cruising at surge speed ``u`` through still water (no thrust needed to hold the state's
derivative in the (phi, theta, v, w, p, q, r) directions: the force enters additively, so the Jacobian
of the state's derivative does not depend on it). docs/model.md ("Open-loop modes at cruise") has the
figures for the BlueROV2 Heavy.
"""

from __future__ import annotations

import numpy as np

from .dynamics import state_derivative
from .vehicle import VehicleParams

#: state indices of the longitudinal (theta, w, q) and the lateral (phi, v, p, r) subsystems
PITCH_STATES = (4, 8, 10)
LATERAL_STATES = (3, 7, 9, 11)


def cruise_jacobian(v: VehicleParams, surge: float, states: tuple[int, ...], h: float = 1e-6) -> np.ndarray:
    """d x_dot / d x restricted to ``states`` (of the 12 of (eta, nu)) at a straight cruise at ``surge``
    [m/s] through still water, by central differences."""
    x0 = np.zeros(12)
    x0[6] = surge
    idx = list(states)
    jac = np.zeros((len(idx), len(idx)))
    for a, i in enumerate(idx):
        up, down = x0.copy(), x0.copy()
        up[i] += h
        down[i] -= h
        f = [state_derivative(x[:6], x[6:], np.zeros(6), v.packed())[idx] for x in (up, down)]
        jac[:, a] = (f[0] - f[1]) / (2 * h)
    return jac


def pitch_mode(v: VehicleParams, surge: float) -> float:
    """The largest growth rate [1/s] of the (theta, w, q) dynamics at ``surge``: positive where the Munk
    moment of surge and heave beats the restoring moment and the damping, so pitch diverges."""
    return float(np.linalg.eigvals(cruise_jacobian(v, surge, PITCH_STATES)).real.max())


def yaw_sway_mode(v: VehicleParams, surge: float) -> float:
    """The largest growth rate [1/s] of the (phi, v, p, r) dynamics at ``surge``: the Munk yaw moment of
    sway against surge, which nothing holds where the vehicle has no linear sway or yaw damping (the
    BlueROV2's identified set): it grows in proportion to the speed."""
    return float(np.linalg.eigvals(cruise_jacobian(v, surge, LATERAL_STATES)).real.max())
