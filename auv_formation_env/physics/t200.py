"""The Blue Robotics T200 thruster's thrust against its command and its supply voltage.

The numbers are the maker's public performance data (``vehicles/t200_thrust.csv``): the thrust's
magnitude in kgf against the ESC's PWM input, 1100-1900 microseconds in 4 us steps, at 10, 12, 14, 16,
18 and 20 V. :func:`t200_thrust` reads it as a normalised command ``c`` in [-1, 1] (PWM = 1500 + 400 c),
linearly between the table's points and between its voltages.

How the simulator uses it (docs/model.md, thrusters): the allocation commands each thruster's *thrust*,
as an autopilot that linearises its ESCs with this curve does, so the curve's shape between its ends
does not enter the dynamics; the supply voltage does, through the limits: ``vehicles = {preset =
"bluerov2_heavy", voltage = 14.8}`` gives every T200 the thrust that full forward and full reverse
produce at 14.8 V (:func:`t200_limits`). The preset's own limits are the 16 V figures of the data sheet
(5.25 kgf forward, 4.1 kgf reverse), with which its damping was identified; a 4-cell lithium pack's
nominal voltage is 14.8 V (:data:`NOMINAL_VOLTAGE`) and it sags below that as it discharges.

The same data give the electrical power each command draws at the ESC's input (``vehicles/t200_power.csv``:
the supply voltage times the measured current, static bollard conditions). :func:`t200_power` reads it
against the thrust a thruster gives, and :func:`t200_voltage` finds the supply voltage at which a T200's
full forward thrust is a given limit, so that an episode's thrust gives its energy
(:func:`auv_formation_env.metrics.thruster_energy`; docs/model.md, "The T200's power").
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .._fields import check_real, real_array, short

#: newtons per kilogram-force
KGF = 9.80665
#: a 4-cell lithium pack's nominal voltage [V]
NOMINAL_VOLTAGE = 14.8
#: the supply voltages of the published curves [V]
VOLTAGES = (10.0, 12.0, 14.0, 16.0, 18.0, 20.0)
DATA = Path(__file__).parent / "vehicles" / "t200_thrust.csv"
POWER_DATA = Path(__file__).parent / "vehicles" / "t200_power.csv"


@lru_cache(maxsize=1)
def _table() -> tuple[np.ndarray, np.ndarray]:
    """(commands [201], signed thrust [6 voltages, 201] in N): reverse thrust negative."""
    raw = np.loadtxt(DATA, delimiter=",", comments="#", skiprows=3)
    command = (raw[:, 0] - 1500.0) / 400.0
    thrust = raw[:, 1:].T * KGF * np.where(command < 0, -1.0, 1.0)
    return command, thrust


def check_voltage(value: Any, where: str = "voltage") -> float:
    """A supply voltage within the published curves' range, 10-20 V."""
    return check_real(value, f"{where} (the T200's supply voltage, V)", minimum=VOLTAGES[0], maximum=VOLTAGES[-1])


def t200_thrust(command: Any, voltage: float = NOMINAL_VOLTAGE) -> np.ndarray:
    """The thrust [N] of normalised commands in [-1, 1] at ``voltage`` (negative: reverse thrust).

    The ESC's dead band (about +-25 us around 1500) gives no thrust; full reverse gives less than full
    forward (4.07 against 5.25 kgf at 16 V).
    """
    c = real_array(command, "T200 command")
    if np.any(np.abs(c) > 1.0):
        raise ValueError(f"T200 command must lie in [-1, 1] (PWM 1100-1900 us), got values up to {np.abs(c).max():g}")
    grid, thrust = _table()
    return np.interp(c, grid, _blend(thrust, check_voltage(voltage)))


def t200_limits(voltage: float = NOMINAL_VOLTAGE) -> tuple[float, float]:
    """(max_forward, max_reverse) [N] at ``voltage``: the thrust at full forward and full reverse."""
    fwd, rev = t200_thrust(np.array([1.0, -1.0]), voltage)
    return float(fwd), float(-rev)


@lru_cache(maxsize=1)
def _power_table() -> np.ndarray:
    """Electrical power [6 voltages, 201 commands] in W, on :func:`_table`'s command grid."""
    raw = np.loadtxt(POWER_DATA, delimiter=",", comments="#", skiprows=3)
    grid, _ = _table()
    if raw.shape != (grid.size, 1 + len(VOLTAGES)) or not np.allclose((raw[:, 0] - 1500.0) / 400.0, grid):
        raise ValueError(f"{POWER_DATA.name}: its PWM grid is not the thrust table's")
    return raw[:, 1:].T


def _blend(rows: np.ndarray, v: float) -> np.ndarray:
    """``rows`` [6 voltages, ...] linearly between the two published voltages around ``v``."""
    k = min(int(np.searchsorted(VOLTAGES, v, side="right")) - 1, len(VOLTAGES) - 2)
    w = (v - VOLTAGES[k]) / (VOLTAGES[k + 1] - VOLTAGES[k])
    return (1.0 - w) * rows[k] + w * rows[k + 1]


def t200_power(thrust: Any, voltage: float = NOMINAL_VOLTAGE) -> np.ndarray:
    """The electrical power [W] a T200 draws while giving ``thrust`` [N] (negative: reverse) at ``voltage``.

    Each thrust is mapped back to the command that gives it at that voltage (forward and reverse apart,
    each made monotone from the dead band outwards, where the measured curve wobbles by a few grams), and
    the power is the published power at that command, both curves taken between the two nearest published
    voltages as :func:`t200_thrust` does. A thrust beyond the limits draws the full command's power; the
    dead band draws none. Static bollard figures: a thruster moving through the water draws somewhat
    less for the same thrust, so this is an upper estimate for a vehicle under way.
    """
    f = real_array(thrust, "T200 thrust")
    v = check_voltage(voltage)
    grid, table = _table()
    curve, power = _blend(table, v), _blend(_power_table(), v)
    out = np.zeros(f.shape)
    for sign in (1.0, -1.0):
        side = grid * sign > 0  # outwards from neutral: increasing |command|
        order = np.flatnonzero(side)[:: int(sign)]
        magnitude = np.maximum.accumulate(np.abs(curve[order]))
        drawn = np.maximum.accumulate(power[order])
        mask = f * sign > 0
        out[mask] = np.interp(np.abs(f[mask]), magnitude, drawn, left=0.0)
    return out


def t200_voltage(max_forward: Any) -> np.ndarray:
    """The supply voltage [V] at which a T200's full forward thrust is ``max_forward`` [N] (the inverse of
    :func:`t200_limits`'s first figure over the published 10-20 V): what a vehicle's thruster limits say
    its pack gives. A limit outside the published range is refused."""
    fwd = _table()[1][:, -1]  # full forward (the grid's last command) at each published voltage
    f = real_array(max_forward, "T200 max_forward")
    if np.any(f < fwd[0] - 1e-9) or np.any(f > fwd[-1] + 1e-9):
        raise ValueError(
            f"T200 max_forward must lie within the published full-forward thrust, {fwd[0]:.2f}-{fwd[-1]:.2f} N "
            f"(10-20 V), got {short(float(f.min()))}-{short(float(f.max()))} N: not a T200 at a published voltage"
        )
    return np.interp(f, fwd, VOLTAGES)
