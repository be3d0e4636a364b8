"""Consistency checks of the BlueROV2 Heavy preset against what is known of the real vehicle
(docs/model.md, "Consistency checks"): its top speed, the Munk moment's pitch instability, and the
horizontal thrusters' orientation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linprog

from auv_formation_env.physics.dynamics import state_derivative
from auv_formation_env.physics.linear import pitch_mode, yaw_sway_mode
from auv_formation_env.physics.vehicle import VehicleParams

BLUEROV2 = VehicleParams.preset("bluerov2_heavy")


def capacity(v: VehicleParams, dof: int) -> tuple[float, float]:
    """The largest force (moment) along ``dof`` the thrusters give with the other five DOF at zero,
    both ways (a linear programme over the thrust box)."""
    alloc = v.allocation_matrix()
    bounds = [(-t.max_reverse, t.max_forward) for t in v.thrusters]
    others = np.delete(alloc, dof, axis=0)
    up = linprog(-alloc[dof], A_eq=others, b_eq=np.zeros(5), bounds=bounds)
    down = linprog(alloc[dof], A_eq=others, b_eq=np.zeros(5), bounds=bounds)
    assert up.success and down.success
    return -up.fun, down.fun


def test_top_speed_is_the_identified_damping_against_the_datasheet_thrust():
    """0.91 m/s, not the ~1.5 m/s of the product page: the tank-identified quadratic damping (141 N s^2/m^2)
    against 130 N of surge would need 338 N at 1.5 m/s, 2.6 times what the thrusters give."""
    forward, backward = capacity(BLUEROV2, 0)
    assert forward == pytest.approx(129.7, abs=0.1) and backward == pytest.approx(-129.7, abs=0.1)
    lin, quad = BLUEROV2.damping_diag[0], BLUEROV2.quad_damping[0]
    top = (-lin + np.sqrt(lin**2 + 4 * quad * forward)) / (2 * quad)
    assert top == pytest.approx(0.912, abs=0.002)
    assert lin * 1.5 + quad * 1.5**2 > 2.5 * forward


def test_the_munk_moment_makes_pitch_diverge_above_half_a_metre_per_second_and_only_with_added_mass():
    assert pitch_mode(BLUEROV2, 0.25) < -0.5  # slow: the restoring moment and damping win
    assert 0.0 < pitch_mode(BLUEROV2, 0.5) < 0.2  # the presets' cruise: barely unstable
    assert pitch_mode(BLUEROV2, 0.8) == pytest.approx(0.84, abs=0.02)  # 0.5 m/s into a 0.3 m/s current
    assert pitch_mode(BLUEROV2, -0.8) == pytest.approx(pitch_mode(BLUEROV2, 0.8))  # backwards alike
    no_added_mass = dataclasses.replace(BLUEROV2, added_mass_lin=(0.0, 0.0, 0.0), added_mass_rot=(0.0, 0.0, 0.0))
    assert pitch_mode(no_added_mass, 0.8) < -1.0  # no (Z_wdot - X_udot) u w moment: stable at any speed


def test_the_horizontal_thrusters_mirror_blue_robotics_frame_with_the_same_capacity():
    """The preset (von Benzon et al.'s rotations) has the front pair's forward thrust pointing forward;
    Blue Robotics' frame has the front pair facing backwards and the rear pair forwards, i.e. all four
    negated. Every pure DOF then has the same capacity, its two ways swapped."""
    mirrored = dataclasses.replace(
        BLUEROV2,
        thrusters=tuple(
            dataclasses.replace(t, direction=(-t.direction[0], -t.direction[1], t.direction[2]))
            if t.direction[2] == 0
            else t
            for t in BLUEROV2.thrusters
        ),
    )
    for dof in range(6):
        up, down = capacity(BLUEROV2, dof)
        m_up, m_down = capacity(mirrored, dof)
        assert (m_up, m_down) == pytest.approx((-down, -up), abs=1e-6) or (m_up, m_down) == pytest.approx(
            (up, down), abs=1e-6
        )
    front_pair_only = dataclasses.replace(
        BLUEROV2,
        thrusters=tuple(
            dataclasses.replace(t, direction=(-t.direction[0], -t.direction[1], t.direction[2]))
            if t.direction[2] == 0 and t.position[0] > 0
            else t
            for t in BLUEROV2.thrusters
        ),
    )
    assert capacity(front_pair_only, 0)[0] == pytest.approx(113.7, abs=0.1)  # (not a layout that is symmetric)


def test_sea_water_makes_the_fresh_water_preset_buoyant_and_scales_its_hydrodynamics():
    from auv_formation_env.scenarios.scenario import make_scenario

    sea = VehicleParams.from_dict({"preset": "bluerov2_heavy", "water": "sea"})
    assert BLUEROV2.weight_n - BLUEROV2.buoyancy_n == pytest.approx(0.982, abs=1e-3)  # 1 N heavy in the tank
    assert sea.buoyancy_n - sea.weight_n == pytest.approx(2.31, abs=0.01)  # 2.3 N buoyant at sea
    np.testing.assert_allclose(sea.quad_damping, np.asarray(BLUEROV2.quad_damping) * 1.025)
    np.testing.assert_allclose(sea.added_mass_lin, np.asarray(BLUEROV2.added_mass_lin) * 1.025)
    assert sea.mass == BLUEROV2.mass and sea.inertia == BLUEROV2.inertia and sea.thrusters == BLUEROV2.thrusters
    fresh = VehicleParams.from_dict({"preset": "bluerov2_heavy", "water": "fresh"})
    assert fresh == BLUEROV2
    # in a scenario's vehicle table, a density in kg/m^3 too; a table's own field still wins
    sc = make_scenario(
        "square4_bluerov2_lawnmower", vehicles={"preset": "bluerov2_heavy", "water": 1025.0, "buoyancy": 140.0}
    )
    assert sc.vehicles[0].buoyancy_n == 140.0 and sc.vehicles[0].quad_damping == sea.quad_damping
    with pytest.raises(ValueError, match="water rescales a preset"):
        VehicleParams.from_dict({"mass": 10.0, "water": "sea"})
    with pytest.raises(ValueError, match="water must be one of"):
        VehicleParams.from_dict({"preset": "bluerov2_heavy", "water": "lake"})
    with pytest.raises(ValueError, match="water"):
        VehicleParams.from_dict({"preset": "bluerov2_heavy", "water": 5000.0})


def test_the_t200_curve_reads_blue_robotics_published_points():
    """The table's own points, read back: the 16 V ends are the data sheet's 5.25 kgf forward and 4.07 kgf
    reverse; the dead band gives nothing; 14.8 V lies 40 % of the way from the 14 V curve to the 16 V one."""
    from auv_formation_env.physics.t200 import KGF, t200_limits, t200_thrust

    np.testing.assert_allclose(t200_thrust([1.0, -1.0, 0.0, 0.05], 16.0), [5.25 * KGF, -4.07 * KGF, 0.0, 0.0])
    np.testing.assert_allclose(t200_thrust([1.0, -1.0], 14.0), [4.52 * KGF, -3.52 * KGF])
    np.testing.assert_allclose(t200_thrust([0.5, -0.5], 20.0), [1.92 * KGF, -1.58 * KGF])  # PWM 1700, 1300
    np.testing.assert_allclose(t200_limits(14.8), (4.812 * KGF, 3.74 * KGF), rtol=1e-3)
    # more volts, more thrust: at full command on every curve, and at every command outside the dead band
    # up to 16 V (above it the measured 18 and 20 V curves cross at mid commands)
    volts = (10.0, 12.0, 14.8, 16.0, 18.0, 20.0)
    assert np.all(np.diff([np.abs(t200_thrust([1.0, -1.0], v)) for v in volts], axis=0) > 0)
    c = np.linspace(0.2, 1.0, 9)
    assert np.all(np.diff([t200_thrust(c, v) for v in volts[:4]], axis=0) > 0)
    for bad, match in ((1.5, r"command must lie in \[-1, 1\]"), (float("nan"), "T200 command")):
        with pytest.raises(ValueError, match=match):
            t200_thrust(bad, 16.0)
    for bad in (9.0, 21.0, "16"):
        with pytest.raises(ValueError, match="supply voltage"):
            t200_thrust(0.5, bad)


def test_the_t200_power_reads_blue_robotics_published_points():
    """The power table's own points read back through the thrust that each command gives (Blue Robotics'
    16 V sheet: 381.28 W at full forward, 5.245 kgf; 73.28 W at PWM 1700; 388.77 W at full reverse); none
    in the dead band; more power for more thrust on each side, and for the same thrust in reverse (the
    propeller is less efficient backwards); bad input named."""
    from auv_formation_env.physics.t200 import KGF, t200_power, t200_thrust

    np.testing.assert_allclose(t200_power([0.0, 1.823 * KGF, -4.0694762 * KGF], 16.0), [0.0, 73.28, 388.77], rtol=2e-3)
    c = np.linspace(-1.0, 1.0, 201)
    for v in (10.0, 14.8, 16.0, 20.0):
        f = t200_thrust(c, v)
        p = t200_power(f, v)
        assert p[100] == 0.0 and np.all(p >= 0.0) and np.all(np.isfinite(p))
        for side in (f > 0, f < 0):  # more thrust, more power, on each side (the curve in c wobbles a little)
            order = np.argsort(np.abs(f[side]))
            assert np.all(np.diff(p[side][order]) >= 0.0)
    for f in (5.0, 10.0, 20.0, 30.0):
        assert t200_power(-f, 16.0) > t200_power(f, 16.0)
    assert t200_power(60.0, 16.0) == pytest.approx(t200_power(5.25 * KGF, 16.0))  # beyond the limit: full command
    with pytest.raises(ValueError, match="T200 thrust"):
        t200_power(float("nan"), 16.0)
    with pytest.raises(ValueError, match="supply voltage"):
        t200_power(5.0, 25.0)


def test_a_t200_limit_names_its_supply_voltage():
    from auv_formation_env.physics.t200 import t200_limits, t200_voltage

    volts = np.array([10.0, 12.5, 14.8, 15.32, 16.0, 19.3, 20.0])
    np.testing.assert_allclose(t200_voltage([t200_limits(v)[0] for v in volts]), volts, rtol=1e-12)
    preset = VehicleParams.preset("bluerov2_heavy")
    # the 16 V figures (the preset's 5.25 kgf at g = 9.81)
    assert t200_voltage([t.max_forward for t in preset.thrusters]) == pytest.approx(16.0, abs=0.01)
    with pytest.raises(ValueError, match="not a T200"):
        t200_voltage(70.0)


def test_an_episodes_energy_is_its_thrusters_published_power_over_time():
    """Two vehicles at 16 V and 14.8 V holding 10 N on every thruster for 60 s draw 8 x P(10 N) x 60 s
    each; the steady window's mean power is the same; a thrust array of the wrong shape is named."""
    from types import SimpleNamespace

    from auv_formation_env.metrics import thruster_energy
    from auv_formation_env.physics.t200 import t200_power, t200_voltage

    vehicles = (
        VehicleParams.preset("bluerov2_heavy"),
        VehicleParams.from_dict({"preset": "bluerov2_heavy", "voltage": 14.8}),
    )
    t = np.arange(1, 3001) * 0.02
    ep = SimpleNamespace(t=t, dt=0.02, thrust=np.full((3000, 2, 8), 10.0))
    got = thruster_energy(ep, vehicles)
    volts = [float(t200_voltage(v.thrusters[0].max_forward)) for v in vehicles]  # about 16 and 14.8 V
    per_vehicle = [8 * float(t200_power(10.0, v)) for v in volts]
    assert got["energy_wh"] == pytest.approx(np.mean(per_vehicle) * 60.0 / 3600.0, rel=1e-12)
    assert got["power_w"] == pytest.approx(np.mean(per_vehicle), rel=1e-12)
    with pytest.raises(ValueError, match="2 vehicles for an episode of 3 agents"):
        thruster_energy(SimpleNamespace(t=t, dt=0.02, thrust=np.zeros((3000, 3, 8))), vehicles)
    with pytest.raises(ValueError, match="no thrust"):
        thruster_energy(SimpleNamespace(t=t, dt=0.02, thrust=None), vehicles)


def test_the_preset_at_the_nominal_voltage_has_less_thrust_and_a_lower_top_speed():
    """``voltage = 14.8``: every T200 gets the curve's ends at 14.8 V (47.2 N / 36.7 N, 0.92 of the 16 V
    figures); pure surge falls to 118.6 N and the top speed to 0.87 m/s. Refused without a T200 preset."""
    from auv_formation_env.scenarios.scenario import make_scenario

    nominal = VehicleParams.from_dict({"preset": "bluerov2_heavy", "voltage": 14.8})
    assert [(t.max_forward, t.max_reverse) for t in nominal.thrusters] == [pytest.approx((47.19, 36.68), abs=0.01)] * 8
    forward, _ = capacity(nominal, 0)
    assert forward == pytest.approx(118.6, abs=0.1)
    lin, quad = nominal.damping_diag[0], nominal.quad_damping[0]
    assert (-lin + np.sqrt(lin**2 + 4 * quad * forward)) / (2 * quad) == pytest.approx(0.870, abs=0.002)
    # everything but the limits is the preset; in a scenario's vehicle table too, combined with water
    assert [dataclasses.replace(t, max_forward=1.0, max_reverse=1.0) for t in nominal.thrusters] == [
        dataclasses.replace(t, max_forward=1.0, max_reverse=1.0) for t in BLUEROV2.thrusters
    ]
    assert dataclasses.replace(nominal, thrusters=()) == dataclasses.replace(BLUEROV2, thrusters=())
    sc = make_scenario(
        "square4_bluerov2_lawnmower", vehicles={"preset": "bluerov2_heavy", "voltage": 12, "water": "sea"}
    )
    assert sc.vehicles[0].thrusters[0].max_forward == pytest.approx(3.71 * 9.80665)
    assert sc.vehicles[0].buoyancy_n > sc.vehicles[0].weight_n
    with pytest.raises(ValueError, match="voltage sets the T200"):
        VehicleParams.from_dict({"mass": 10.0, "voltage": 14.8})
    with pytest.raises(ValueError, match="VehicleParams.voltage"):
        VehicleParams.from_dict({"preset": "bluerov2_heavy", "voltage": 48})


def test_the_yaw_sway_mode_grows_in_proportion_to_speed():
    """docs/model.md's table: about 1.11 u [1/s], 0.56 1/s at the presets' 0.5 m/s cruise, eight times the
    pitch mode there; without linear sway and yaw damping the rate is linear in the speed."""
    rates = {u: yaw_sway_mode(BLUEROV2, u) for u in (0.1, 0.25, 0.5, 0.7, 0.9)}
    assert rates[0.5] == pytest.approx(0.556, abs=0.002)
    for u, r in rates.items():
        assert r / u == pytest.approx(rates[0.5] / 0.5, rel=1e-3)
    assert rates[0.5] > 8 * pitch_mode(BLUEROV2, 0.5) > 0
    assert yaw_sway_mode(BLUEROV2, -0.5) == pytest.approx(rates[0.5])


def test_the_nonlinear_vehicle_leaves_straight_cruise_at_the_linearised_rate():
    """A 1e-5 m/s sway perturbation of a 0.5 m/s cruise (the surge thrust holding it) grows in the full
    nonlinear model as exp(0.556 t), until it is no longer small."""
    x = np.zeros(12)
    x[6] = 0.5
    trim = -BLUEROV2.mass_diag * state_derivative(x[:6], x[6:], np.zeros(6), BLUEROV2.packed())[6:]
    x[7] = 1e-5
    h, sizes = 0.01, []

    def f(s: np.ndarray) -> np.ndarray:
        return state_derivative(s[:6], s[6:], trim, BLUEROV2.packed())

    for _ in range(400):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        sizes.append(np.hypot(x[7], x[11]))
    slope = np.polyfit(np.arange(150, 400) * h, np.log(sizes[150:]), 1)[0]
    assert slope == pytest.approx(yaw_sway_mode(BLUEROV2, 0.5), rel=0.02)
