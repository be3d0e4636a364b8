"""Restoring forces g(eta) (Fossen 2011, eq. 4.6): the upright pose of a bottom-heavy, neutral vehicle is an
equilibrium; small roll and pitch oscillate with the period the metacentric height gives; without damping
and thrust, kinetic plus potential energy is conserved; the kernel agrees with an independent numpy g(eta);
a neutral vehicle with CG = CB is the paper's, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from auv_formation_env.physics.dynamics import rk4_step, rk4_step_restoring, rotation_matrix, state_derivative
from auv_formation_env.physics.vehicle import G, VehicleParams

BG = 0.02  # [m]: CB 2 cm above the CG (z down)
NO_DAMPING = {"damping_lin": (0.0,) * 3, "damping_rot": (0.0,) * 3}


def _vehicle(**kw):  # noqa: ANN003, ANN202
    return VehicleParams(**{"r_g": (0.0, 0.0, 0.0), "r_b": (0.0, 0.0, -BG), **kw})


def _simulate(v: VehicleParams, eta0, nu0, seconds: float, dt: float = 0.01, substeps: int = 4):  # noqa: ANN001, ANN202
    eta = np.array(eta0, dtype=float).reshape(1, 1, 6)
    nu = np.array(nu0, dtype=float).reshape(1, 1, 6)
    eta_dot = np.zeros((1, 1, 6))
    t = np.zeros(1)
    params = v.packed()[None, None]
    dist = np.zeros((1, 4, 6))
    zeros = np.zeros((1, 1, 6))
    out = [(eta[0, 0].copy(), nu[0, 0].copy())]
    for _ in range(int(round(seconds / dt))):
        kernel = rk4_step_restoring if np.any(params[..., 27:]) else rk4_step
        kernel(eta, nu, eta_dot, t, zeros, params, dist, zeros, np.zeros((1, 3)), dt, substeps)
        t += dt
        out.append((eta[0, 0].copy(), nu[0, 0].copy()))
    return out


def g_numpy(v: VehicleParams, eta: np.ndarray) -> np.ndarray:
    """Fossen (2011) eq. 4.6, written from the book's matrix form: g = -[f_g + f_b; r_g x f_g + r_b x f_b]
    with f_g = R^T (0, 0, W), f_b = -R^T (0, 0, B) (an independent implementation of the kernel's)."""
    R = rotation_matrix(eta[3:])
    fg = R.T @ np.array([0.0, 0.0, v.weight_n])
    fb = -R.T @ np.array([0.0, 0.0, v.buoyancy_n])
    return -np.concatenate([fg + fb, np.cross(v.r_g, fg) + np.cross(v.r_b, fb)])


def test_the_kernel_matches_an_independent_g_eta():
    rng = np.random.default_rng(0)
    v = VehicleParams(weight=200.0, buoyancy=203.0, r_g=(0.01, -0.02, 0.03), r_b=(0.0, 0.01, -0.02))
    free = VehicleParams(**{k: getattr(v, k) for k in ("mass", "inertia", "added_mass_lin", "added_mass_rot")})
    for _ in range(50):
        eta = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-1.2, 1.2, 3)])
        nu = rng.uniform(-1, 1, 6)
        with_g = state_derivative(eta, nu, np.zeros(6), v.packed())[6:]
        without = state_derivative(eta, nu, np.zeros(6), free.packed())[6:]
        # (the same damping and Coriolis terms: the difference is -M^-1 g)
        np.testing.assert_allclose((without - with_g) * v.mass_diag, g_numpy(v, eta), rtol=1e-9, atol=1e-9)


def test_a_neutral_vehicle_with_cg_at_cb_is_the_papers_bit_for_bit():
    assert not np.any(VehicleParams.paper().restoring_coefficients())
    assert not np.any(
        VehicleParams(r_g=(0.0, 0.0, 0.1), r_b=(0.0, 0.0, 0.1), weight=196.2, buoyancy=196.2).packed()[27:28]
    )
    rng = np.random.default_rng(1)
    eta, nu = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
    a = state_derivative(eta, nu, np.ones(6), VehicleParams.paper().packed())
    b = state_derivative(eta, nu, np.ones(6), VehicleParams(weight=20.0 * G, buoyancy=20.0 * G).packed())
    np.testing.assert_array_equal(a, b)


def test_the_upright_pose_of_a_bottom_heavy_neutral_vehicle_is_an_equilibrium():
    v = _vehicle()
    eta = np.zeros(6)
    np.testing.assert_array_equal(state_derivative(eta, np.zeros(6), np.zeros(6), v.packed()), np.zeros(12))
    final_eta, final_nu = _simulate(v, eta, np.zeros(6), 10.0)[-1]
    assert np.abs(final_eta).max() == 0.0 and np.abs(final_nu).max() == 0.0


@pytest.mark.parametrize(("axis", "inertia_index"), [(3, 0), (4, 1)])
def test_small_roll_and_pitch_oscillate_with_the_metacentric_period(axis, inertia_index):
    """Period 2 pi sqrt((I + added inertia) / (W BG)) within 1 %, without damping (small angle: 0.02 rad)."""
    v = _vehicle(**NO_DAMPING)
    eta0 = np.zeros(6)
    eta0[axis] = 0.02
    inertia = v.mass_diag[3 + inertia_index]  # I + added inertia (the "fossen" reading)
    expected = 2 * np.pi * np.sqrt(inertia / (v.weight_n * BG))
    run = _simulate(v, eta0, np.zeros(6), 3 * expected, dt=0.005)
    angle = np.array([e[axis] for e, _ in run])
    t = np.arange(len(angle)) * 0.005
    # downward zero crossings, interpolated
    idx = np.flatnonzero((angle[:-1] > 0) & (angle[1:] <= 0))
    crossings = t[idx] + 0.005 * angle[idx] / (angle[idx] - angle[idx + 1])
    period = float(np.mean(np.diff(crossings)))
    assert period == pytest.approx(expected, rel=0.01), (period, expected)


def test_kinetic_plus_potential_energy_is_conserved_without_damping_or_thrust():
    """E = 1/2 v^T M v - W z_G + B z_B (Earth z down, z_G and z_B the Earth depths of CG and CB) over 20 s
    of tumbling; the drift shrinks with the RK4 step as h^4 (integrator accuracy, not a model error)."""
    v = VehicleParams(weight=200.0, buoyancy=196.0, r_g=(0.01, -0.01, 0.03), r_b=(0.0, 0.0, -0.02), **NO_DAMPING)
    M = v.mass_diag

    def energy(eta: np.ndarray, nu: np.ndarray) -> float:
        R = rotation_matrix(eta[3:])
        zg = eta[2] + (R @ np.array(v.r_g))[2]
        zb = eta[2] + (R @ np.array(v.r_b))[2]
        return 0.5 * float(nu @ (M * nu)) - v.weight_n * zg + v.buoyancy_n * zb

    drifts = []
    for dt in (0.02, 0.01):
        run = _simulate(v, [0, 0, 0, 0.4, -0.3, 0.2], [0.2, -0.1, 0.1, 0.3, -0.2, 0.1], 20.0, dt=dt, substeps=1)
        e = np.array([energy(eta, nu) for eta, nu in run])
        drifts.append(np.abs(e - e[0]).max() / abs(e[0]))
    assert drifts[1] < 1e-6, drifts
    assert drifts[1] < drifts[0] / 8, drifts  # (fourth order: halving h divides the error by ~16)


def test_the_controllers_compensate_restoring_forces_through_their_nominal_model():
    """The computed-torque step of both SMCs (and the env's acceleration level) uses the nominal model's free
    acceleration, which now contains -M^-1 g(eta): a 2 % buoyant, bottom-heavy fleet tracks as the neutral
    one does; the same controller with a nominal model that lacks g is left with the net buoyancy."""
    from agents import BioinspiredSMC
    from auv_formation_env import Scenario, parallel_env
    from auv_formation_env.envs.rollout import rollout
    from auv_formation_env.metrics import episode_metrics

    heavy = VehicleParams(buoyancy=20.0 * G * 1.02, r_b=(0.0, 0.0, -0.02))
    results = {}
    for name, nominal in (("neutral", None), ("compensated", None), ("blind", (VehicleParams.paper(),) * 4)):
        vehicles = None if name == "neutral" else (heavy,) * 4
        env = parallel_env(Scenario.paper(vehicles=vehicles, nominal_vehicles=nominal))
        ep = rollout(env, BioinspiredSMC(env), seed=0)
        results[name] = episode_metrics(ep, t0=10.0)["formation_pos_final"]
    assert results["compensated"] < 1.5 * results["neutral"] + 0.01, results
    assert results["blind"] > 2 * results["compensated"], results


def test_the_serial_and_threaded_steps_carry_restoring_forces_bit_for_bit():
    from auv_formation_env import Scenario
    from auv_formation_env.envs.task import FormationTask

    sc = Scenario.paper(vehicles=VehicleParams(buoyancy=200.0, r_b=(0.0, 0.0, -0.02), r_g=(0.01, 0.0, 0.0)))
    a = FormationTask(sc, num_envs=3, autoreset=True)
    c = FormationTask(sc, num_envs=3, autoreset=True, threads=2)
    b = FormationTask(Scenario.paper(), num_envs=3, autoreset=True)
    assert a.sim.restoring and not a._fused  # (the fused kernel carries the paper's RK4 kernel only)
    for t in (a, b, c):
        t.reset(seeds=[1, 2, 3])
    rng = np.random.default_rng(0)
    for _ in range(50):
        act = rng.uniform(-1, 1, (3, 4, 6))
        ra, rb, rc = a.step(act), b.step(act), c.step(act)
        np.testing.assert_array_equal(ra.obs, rc.obs)
    assert not np.array_equal(ra.obs, rb.obs)  # (and g(eta) did act: the neutral fleet moved otherwise)


def test_a_neutral_vehicle_in_a_restoring_fleet_moves_as_in_the_papers_kernel():
    """In a fleet where one vehicle has restoring forces (the restoring kernel), the neutral ones subtract
    exact zeros: their open-loop motion is the paper kernel's, bit for bit."""
    from auv_formation_env.envs.core import FormationSim
    from auv_formation_env.scenarios.scenario import make_scenario

    heavy = VehicleParams(weight=200.0, buoyancy=190.0, r_b=(0.0, 0.0, -0.05))
    mixed = FormationSim(make_scenario("paper", vehicles=[heavy] + [VehicleParams.paper()] * 3), 2)
    plain = FormationSim(make_scenario("paper"), 2)
    assert mixed.restoring and not plain.restoring
    rng = np.random.default_rng(7)
    eta, nu = rng.uniform(-0.3, 0.3, (4, 6)), rng.uniform(-0.3, 0.3, (4, 6))
    tau = rng.uniform(-50, 50, (2, 4, 6))
    for sim in (mixed, plain):
        for b in range(2):
            sim.set_state(b, eta, nu)
        for _ in range(100):
            sim.step(tau)
    assert np.array_equal(mixed.eta[:, 1:], plain.eta[:, 1:]) and np.array_equal(mixed.nu[:, 1:], plain.nu[:, 1:])
    assert not np.array_equal(mixed.eta[:, 0], plain.eta[:, 0])


@pytest.mark.parametrize("factor", [0.7, 1.3])
def test_scaled_uncertainty_keeps_the_vehicle_trimmed(factor):
    """+-30 % of mass scales weight and buoyancy together (net buoyancy 1 N -> 1.3 N, not the 40 N of the
    weight alone) and the damping factor scales the quadratic damping too."""
    v = VehicleParams.preset("bluerov2_heavy")
    s = v.scaled(np.full(5, factor))
    assert s.weight_n == pytest.approx(v.weight_n * factor)
    assert s.buoyancy_n == pytest.approx(v.buoyancy_n * factor)
    assert s.weight_n - s.buoyancy_n == pytest.approx((v.weight_n - v.buoyancy_n) * factor)
    np.testing.assert_allclose(s.quad_damping, np.asarray(v.quad_damping) * factor)
    np.testing.assert_allclose(s.damping_diag, v.damping_diag * factor)
    # the restoring moment's lever (z_g W - z_b B) scales with the mass too: the roll period stays the same
    np.testing.assert_allclose(s.restoring_coefficients(), v.restoring_coefficients() * factor)
    # the paper's neutral vehicle stays neutral (no weight or buoyancy fields appear)
    p = VehicleParams.paper().scaled(factor)
    assert p.weight is None and p.buoyancy is None and not np.any(p.restoring_coefficients())
