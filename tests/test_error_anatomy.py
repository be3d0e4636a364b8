"""``studies.error_anatomy``: a position error split into the reference's path frame, and the share of
it that a constant offset per vehicle explains."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from auv_formation_env.scenarios.trajectory import Circle, StraightLine
from studies.error_anatomy import anatomy, main, path_frame_errors


def _episode(t: np.ndarray, xi: np.ndarray, lost: str | None = None) -> SimpleNamespace:
    errors = np.zeros(xi.shape[:2] + (6,))
    errors[..., :3] = xi
    return SimpleNamespace(t=t, formation_error=errors, termination_reason=lost)


def test_a_lag_on_a_circle_is_along_track_whatever_the_heading():
    """On a circle the direction of travel turns; a vehicle a constant 0.4 m behind its slot, 0.1 m to
    starboard of it and 0.2 m above it (z down) reads as those three numbers at every step, and the offset
    explains all of its error."""
    circle = Circle(radius=10.0, speed=0.5, center=(0.0, 0.0, 20.0))
    t = np.arange(0.0, 60.0, 0.05)
    _, vel, _ = circle(t)
    tangent = vel[:, :2] / np.linalg.norm(vel[:, :2], axis=1, keepdims=True)
    starboard = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    xi = np.zeros((t.size, 2, 3))
    xi[..., :2] = (-0.4 * tangent + 0.1 * starboard)[:, None, :]
    xi[..., 2] = -0.2
    e = path_frame_errors(_episode(t, xi), circle)
    np.testing.assert_allclose(e[..., 0], -0.4, atol=1e-12)
    np.testing.assert_allclose(e[..., 1], 0.1, atol=1e-12)
    np.testing.assert_allclose(e[..., 2], -0.2, atol=1e-12)
    a = anatomy(_episode(t, xi), circle)
    assert a["along"] == pytest.approx(-0.4) and a["across"] == pytest.approx(0.1)
    assert a["vertical"] == pytest.approx(-0.2) and a["offset_share"] == pytest.approx(1.0)
    assert a["rms"] == pytest.approx(np.sqrt(0.16 + 0.01 + 0.04))


def test_a_cycle_around_the_slot_has_no_offset_and_a_lost_vehicle_no_window():
    line = StraightLine(start=(0.0, 0.0, 10.0), velocity=(0.0, 0.5, 0.0))
    t = np.arange(0.0, 40.0, 0.05)
    xi = np.zeros((t.size, 3, 3))
    xi[..., 0] = 0.3 * np.sin(2 * np.pi * 2.0 * t)[:, None]  # 2 Hz across the track (travel is along +y)
    a = anatomy(_episode(t, xi), line)
    assert a["offset_share"] < 1e-3 and abs(a["across"]) < 1e-3
    assert a["rms"] == pytest.approx(0.3 / np.sqrt(2), rel=1e-3)
    assert anatomy(_episode(t, xi, lost="state_exploded"), line)["rms"] == np.inf


def test_the_command_refuses_a_bad_task_count():
    with pytest.raises(SystemExit):
        main(["bioinspired", "--tasks", "0"])
