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
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .._fields import check_real, real_array

#: newtons per kilogram-force
KGF = 9.80665
#: a 4-cell lithium pack's nominal voltage [V]
NOMINAL_VOLTAGE = 14.8
#: the supply voltages of the published curves [V]
VOLTAGES = (10.0, 12.0, 14.0, 16.0, 18.0, 20.0)
DATA = Path(__file__).parent / "vehicles" / "t200_thrust.csv"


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
    v = check_voltage(voltage)
    grid, thrust = _table()
    k = min(int(np.searchsorted(VOLTAGES, v, side="right")) - 1, len(VOLTAGES) - 2)
    w = (v - VOLTAGES[k]) / (VOLTAGES[k + 1] - VOLTAGES[k])
    curve = (1.0 - w) * thrust[k] + w * thrust[k + 1]
    return np.interp(c, grid, curve)


def t200_limits(voltage: float = NOMINAL_VOLTAGE) -> tuple[float, float]:
    """(max_forward, max_reverse) [N] at ``voltage``: the thrust at full forward and full reverse."""
    fwd, rev = t200_thrust(np.array([1.0, -1.0]), voltage)
    return float(fwd), float(-rev)
