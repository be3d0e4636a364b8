"""Physics properties of the 6-DOF model (docs/model.md §1)."""

import copy
import pickle

import numpy as np
import pytest

from auv_formation_env import Conditions, FormationSim, Scenario, SinusoidalDisturbance, VehicleParams
from auv_formation_env.physics.dynamics import (
    coriolis_matrix,
    coriolis_vector,
    jacobian,
    jacobian_dot,
    jacobian_inverse,
    kinetic_energy,
    rotation_matrix,
    state_derivative,
)

PAPER = VehicleParams.paper()


def random_poses(rng, n=200):
    eta = rng.uniform(-3, 3, (n, 6))
    eta[:, 4] = rng.uniform(-1.3, 1.3, n)
    return eta


def test_rotation_orthonormal_det_one(rng):
    R = rotation_matrix(random_poses(rng)[:, 3:])
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_paper_typo_is_corrected():
    """The paper's printed entry (2,3) would make J1 non-orthogonal; ours is Fossen's."""
    phi, th, psi = 0.3, 0.4, 0.5
    R = rotation_matrix(np.array([phi, th, psi]))
    fossen = np.cos(phi) * np.sin(th) * np.sin(psi) - np.sin(phi) * np.cos(psi)
    assert R[1, 2] == pytest.approx(fossen)
    printed = np.cos(phi) * np.sin(th) * np.sin(psi) + np.cos(phi) * np.sin(psi)
    assert abs(R[1, 2] - printed) > 0.1


def test_jacobian_inverse(rng):
    eta = random_poses(rng)
    np.testing.assert_allclose(
        jacobian_inverse(eta) @ jacobian(eta), np.broadcast_to(np.eye(6), (len(eta), 6, 6)), atol=1e-9
    )


def test_jacobian_dot_matches_finite_differences(rng):
    for _ in range(20):
        eta = random_poses(rng, 1)[0]
        nu = rng.normal(size=6)
        h = 1e-6
        eta_dot = jacobian(eta) @ nu
        fd = (jacobian(eta + h * eta_dot) - jacobian(eta - h * eta_dot)) / (2 * h)
        np.testing.assert_allclose(jacobian_dot(eta, nu), fd, atol=1e-7)


def test_kernel_kinematics_equal_jacobian(rng):
    eta = random_poses(rng)
    nu = rng.normal(size=eta.shape)
    xdot = state_derivative(eta, nu, np.zeros(6), PAPER.packed())
    np.testing.assert_allclose(xdot[:, :6], np.einsum("nij,nj->ni", jacobian(eta), nu), atol=1e-12)


@pytest.mark.parametrize("reading", ["fossen", "paper"])
def test_coriolis_skew_and_energy_neutral(rng, reading):
    p = VehicleParams.paper(reading)
    nu = rng.normal(size=(100, 6)) * 3
    C = coriolis_matrix(p, nu)
    np.testing.assert_allclose(C, -np.swapaxes(C, -1, -2), atol=1e-12)
    np.testing.assert_allclose(np.einsum("ni,nij,nj->n", nu, C, nu), 0.0, atol=1e-9)
    # the kernel's expanded C(v) v is the matrix product
    np.testing.assert_allclose(coriolis_vector(p, nu), np.einsum("nij,nj->ni", C, nu), atol=1e-9)


def test_inertia_readings():
    np.testing.assert_allclose(VehicleParams.paper("fossen").mass_diag, [27, 28, 26, 40, 60, 70])
    np.testing.assert_allclose(VehicleParams.paper("paper").mass_diag, [27, 28, 26, 20, 30, 35])
    np.testing.assert_allclose(PAPER.damping_diag, [8, 10, 9, 0.2, 0.25, 0.15])


def _free_scenario(**kw):
    undamped = VehicleParams(damping_lin=(0, 0, 0), damping_rot=(0, 0, 0))
    return Scenario.paper(vehicles=(undamped,) * 4, disturbance=SinusoidalDisturbance.none(), **kw)


def test_kinetic_energy_conserved_without_damping_and_forcing(rng):
    sc = _free_scenario(dt=0.01)
    sim = FormationSim(sc, num_envs=3)
    sim.eta[:] = 0.1
    sim.nu[:] = rng.normal(size=sim.nu.shape) * 0.5
    p = sc.vehicles[0]
    e0 = kinetic_energy(p, sim.nu)
    for _ in range(1000):
        sim.step(np.zeros_like(sim.nu))
    np.testing.assert_allclose(kinetic_energy(p, sim.nu), e0, rtol=1e-6)
    assert np.abs(sim.nu).max() > 0.1  # it really moved


def test_rk4_fourth_order():
    """Halving the step reduces the global error by ~2^4 (against a fine reference)."""
    sc = Scenario.paper()

    def run(dt, substeps=1):
        sim = FormationSim(sc.replace(dt=dt, substeps=substeps))
        sim.eta[0] = sc.initial_eta
        sim.nu[0] = np.array([1.0, -0.5, 0.3, 0.4, -0.3, 0.5])
        tau = np.full((1, 4, 6), 40.0)
        for _ in range(int(round(2.0 / dt))):
            sim.step(tau)
        return np.concatenate([sim.eta[0], sim.nu[0]])

    ref = run(0.2 / 64, substeps=8)
    errs = [np.abs(run(dt) - ref).max() for dt in (0.2, 0.1, 0.05)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.7) and np.all(orders < 4.5), orders


def test_disturbance_enters_at_stage_times():
    """Undamped, v0 = 0, tau = 0: after one step v_x = (1/M) int_0^h 2.5 sin t dt (to RK4 accuracy)."""
    sc = _free_scenario(dt=0.1).replace(disturbance=SinusoidalDisturbance.paper())
    sim = FormationSim(sc)
    sim.eta[0] = 0.0
    sim.step(np.zeros((1, 4, 6)))
    expect = 2.5 * (1 - np.cos(0.1)) / 27.0
    assert sim.nu[0, 0, 0] == pytest.approx(expect, rel=2e-5)  # a hold at the midpoint would be off by 4e-4


def test_batched_equals_single(rng):
    sc = Scenario.paper()
    big = FormationSim(sc, num_envs=5)
    eta0 = rng.normal(size=(5, 4, 6)) * 0.3
    big.eta[:] = eta0
    taus = rng.uniform(-300, 300, (50, 5, 4, 6))
    for k in range(50):
        big.step(taus[k])
    for b in range(5):
        one = FormationSim(sc)
        one.eta[0] = eta0[b]
        for k in range(50):
            one.step(taus[k, b : b + 1])
        np.testing.assert_array_equal(one.eta[0], big.eta[b])


def test_shifted_trig_matches_libm(rng):
    """The RK4 stages get cos/sin of shifted angles by the addition theorem; both branches exact."""
    from auv_formation_env.physics.dynamics import _cos_sin_shifted

    a = rng.uniform(-10, 10, 2000)
    d = np.concatenate([rng.uniform(-0.05, 0.05, 1000), rng.uniform(-2, 2, 1000)])
    got = np.array([_cos_sin_shifted(np.cos(x), np.sin(x), y) for x, y in zip(a, d, strict=True)])
    np.testing.assert_allclose(got[:, 0], np.cos(a + d), rtol=0, atol=2e-15)
    np.testing.assert_allclose(got[:, 1], np.sin(a + d), rtol=0, atol=2e-15)


def test_pose_rates_kept_with_state(rng):
    """sim.eta_dot = J(eta) nu after set_state and after every step (the consensus errors read it)."""
    sc = Scenario.paper().replace(conditions=Conditions(current=(0.3, -0.2, 0.05)))
    sim = FormationSim(sc, num_envs=2)
    sim.set_state(0, random_poses(rng, 4), rng.normal(size=(4, 6)))
    sim.set_state(1, random_poses(rng, 4) * 0.2, rng.normal(size=(4, 6)))
    sim.current[0] = 0.0  # one fleet in still water, one in the current

    def check() -> None:
        expect = np.einsum("bnij,bnj->bni", jacobian(sim.eta), sim.nu)
        np.testing.assert_allclose(sim.eta_dot, expect, atol=1e-12)

    check()
    for _ in range(30):
        sim.step(rng.uniform(-100, 100, (2, 4, 6)))
    check()


def test_vehicle_drifts_with_the_current(rng):
    """Thrusters off, damping on: the water carries the vehicle, Earth velocity -> v_c."""
    vc = np.array([0.4, -0.3, 0.1])
    sc = Scenario.paper().replace(disturbance=SinusoidalDisturbance.none(), conditions=Conditions(current=tuple(vc)))
    sim = FormationSim(sc)
    sim.set_state(0, random_poses(rng, 4) * 0.3, np.zeros((4, 6)))
    for _ in range(6000):
        sim.step(np.zeros((1, 4, 6)))
    np.testing.assert_allclose(sim.eta_dot[0, :, :3], np.broadcast_to(vc, (4, 3)), atol=1e-3)
    # the relative velocity, not the absolute one, is what decayed
    v_rel = sim.nu[0, :, :3] - np.einsum("nji,j->ni", rotation_matrix(sim.eta[0, :, 3:]), vc)
    assert np.abs(v_rel).max() < 1e-3


def test_moving_with_the_current_is_an_equilibrium(rng):
    """v = R^T v_c, w = 0, no forces: v_r = 0 so nothing acts, the vehicle keeps its Earth velocity."""
    vc = np.array([0.5, 0.2, -0.1])
    sc = Scenario.paper().replace(disturbance=SinusoidalDisturbance.none(), conditions=Conditions(current=tuple(vc)))
    sim = FormationSim(sc)
    eta = random_poses(rng, 4) * 0.3
    nu = np.zeros((4, 6))
    nu[:, :3] = np.einsum("nji,j->ni", rotation_matrix(eta[:, 3:]), vc)
    sim.set_state(0, eta, nu)
    for _ in range(500):
        sim.step(np.zeros((1, 4, 6)))
    np.testing.assert_allclose(sim.nu[0], nu, atol=1e-12)
    np.testing.assert_allclose(sim.eta[0, :, :3], eta[:, :3] + 5.0 * vc, atol=1e-9)


@pytest.mark.parametrize("vehicle", ["paper", "bluerov2_heavy"])
def test_the_still_water_kernels_are_the_current_kernels_at_zero_current_bit_for_bit(rng, vehicle):
    """A scenario without a current steps with kernels compiled without the current's code (``current``
    None); their arithmetic is the current kernels' for a fleet whose current is zero, bit for bit, for
    the paper's vehicle and for a BlueROV2 fleet driven by its thrusters."""
    rov = (VehicleParams.preset("bluerov2_heavy"),) * 4
    base = Scenario.paper() if vehicle == "paper" else Scenario.paper().replace(vehicles=rov)
    current = base.replace(conditions=Conditions(current=(0.3, -0.2, 0.1)))
    still, moving = FormationSim(base, num_envs=3), FormationSim(current, num_envs=3)
    assert still.kernel_current is None and moving.kernel_current is moving.current
    moving.current[:2] = 0.0  # fleets 0, 1 in still water; fleet 2 in the current
    for sim in (still, moving):
        r = np.random.default_rng(5)
        for b in range(3):
            sim.set_state(b, random_poses(r, 4) * 0.2, r.normal(size=(4, 6)) * 0.2)
    for _ in range(20):
        tau = rng.uniform(-30, 30, (3, 4, 6))
        still.step(tau)
        moving.step(tau)
    for name in ("eta", "nu", "eta_dot"):
        a, b = getattr(still, name), getattr(moving, name)
        assert np.array_equal(a[:2], b[:2]), name
        assert not np.allclose(a[2], b[2]), name  # (the current does act on the third)


def test_a_still_water_simulator_refuses_a_current_it_would_ignore():
    sim = FormationSim(Scenario.paper())
    for s in (sim, pickle.loads(pickle.dumps(sim)), copy.deepcopy(sim)):  # (numpy drops the flag when it copies)
        with pytest.raises(ValueError, match="read-only"):
            s.current[0] = [0.1, 0.0, 0.0]
    FormationSim(Scenario.paper().replace(conditions=Conditions(current_variation=0.1))).current[0] = 0.2


def test_the_paper_vehicle_under_a_full_roll_moment_spins_until_version_3_velocity_limit_ends_it():
    """The paper's vehicle has no restoring moment, so a held full roll moment spins it up without bound
    (docs/model.md, "Roll without restoring"): version 3 ends the episode at its velocity_limit
    (20 rad/s: state_exploded, after about 2.7 s); version 2 keeps 0.x's episodes, which end only at
    the duration (roll_limit is pi: a wrapped roll never passes it)."""
    from auv_formation_env import FormationTask, termination_reason

    a = np.zeros((1, 4, 6))
    a[..., 3] = 1.0
    for version, end in ((3, "state_exploded"), (2, None)):
        task = FormationTask.build("paper", 1, autoreset=False, env_version=version)
        task.reset(seeds=[0])
        steps = 0
        while steps < 1000:
            res = task.step(a)
            steps += 1
            if res.terminated.any():
                break
        if end is None:
            assert not res.terminated.any() and abs(task.sim.nu[0, :, 3]).min() > 50.0  # rad/s
        else:
            assert termination_reason(int(res.termination_code[0])) == end and 2.0 < steps * task.scenario.dt < 3.5
