"""Thrusters: allocation, the thrust's lag, an independent implementation of the whole vehicle, the
thrusters action level on every front end, and bad input.

Tolerances: allocation of a tau inside the pseudo-inverse's region to 1e-9 N (it is a matrix product);
of any other feasible tau to 1e-6 N / N m (the box problem's regularisation is 1e-9 of the matrix scale);
an infeasible tau's weighted shortfall within 1e-6 (relative) of scipy's bounded least squares; the
lag's response to 1e-12; the compiled vehicle against plain numpy to 1e-9 over 10 s.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from auv_formation_env import parallel_env
from auv_formation_env.envs.core import FormationSim
from auv_formation_env.envs.gym_env import AUVFormationEnv
from auv_formation_env.physics.vehicle import Thruster, VehicleParams
from auv_formation_env.scenarios.scenario import make_scenario

PRESET = "square4_bluerov2_lawnmower"


@pytest.fixture(scope="module")
def rov() -> VehicleParams:
    return VehicleParams.preset("bluerov2_heavy")


@pytest.fixture(scope="module")
def sim() -> FormationSim:
    return FormationSim(make_scenario(PRESET), num_envs=64)


def test_preset_geometry(rov: VehicleParams) -> None:
    """8 thrusters that span all 6 DOF; the vectored layout's yaw arm (0.156 + 0.111) / sqrt 2 and the
    vertical ones' roll and pitch arms; bottom-heavy and 1 N heavy, as the sources give."""
    A = rov.allocation_matrix()
    assert A.shape == (6, 8) and np.linalg.matrix_rank(A) == 6
    np.testing.assert_allclose(np.abs(A[5, :4]), (0.156 + 0.111) / np.sqrt(2), rtol=1e-8)
    np.testing.assert_allclose(np.abs(A[3, 4:]), 0.218)
    np.testing.assert_allclose(np.abs(A[4, 4:]), 0.12)
    assert rov.r_b[2] < rov.r_g[2] and rov.weight_n - rov.buoyancy_n == pytest.approx(0.982)
    lo, hi = rov.thrust_limits()
    assert (hi == 51.5).all() and (lo == -40.2).all()


def test_allocation_inside_is_the_weighted_pseudo_inverse(sim: FormationSim, rov: VehicleParams) -> None:
    rng = np.random.default_rng(0)
    tau = rng.uniform(-1, 1, (64, 4, 6)) * np.array([20, 20, 20, 2, 2, 2])
    cmd = sim.allocate(tau).copy()
    A = rov.allocation_matrix()
    assert (cmd <= 51.5).all() and (cmd >= -40.2).all()
    np.testing.assert_allclose(np.einsum("kj,bnj->bnk", A, cmd), tau, atol=1e-9)
    np.testing.assert_allclose(cmd, np.einsum("jk,bnk->bnj", np.linalg.pinv(A), tau), atol=1e-9)


def test_allocation_meets_any_feasible_tau(sim: FormationSim, rov: VehicleParams) -> None:
    """tau = A f for thrust f inside the limits, many of them beyond the pseudo-inverse's region: met."""
    rng = np.random.default_rng(1)
    lo, hi = rov.thrust_limits()
    f = rng.uniform(lo, hi, (64, 4, 8))
    A = rov.allocation_matrix()
    tau = np.einsum("kj,bnj->bnk", A, f)
    pinv_out = np.einsum("jk,bnk->bnj", np.linalg.pinv(A), tau)
    outside = ((pinv_out > hi) | (pinv_out < lo)).any(axis=-1)
    assert outside.sum() >= 40  # (the test covers the saturated path: 57 of these 256)
    cmd = sim.allocate(tau).copy()
    assert (cmd <= hi + 1e-12).all() and (cmd >= lo - 1e-12).all()
    np.testing.assert_allclose(np.einsum("kj,bnj->bnk", A, cmd), tau, atol=1e-6)


def test_allocation_saturates_as_bounded_least_squares(sim: FormationSim, rov: VehicleParams) -> None:
    """An infeasible tau: every thruster within its limits, and the weighted shortfall the least that
    bounded least squares (scipy's lsq_linear, an independent solver) finds."""
    rng = np.random.default_rng(2)
    tau = rng.uniform(-1, 1, (64, 4, 6)) * np.array([300, 300, 300, 30, 30, 30])
    cmd = sim.allocate(tau).copy()
    A = rov.allocation_matrix()
    lo, hi = rov.thrust_limits()
    S = np.sqrt(np.array([1, 1, 1, 100, 100, 100.0]))
    for b in range(8):
        for i in range(4):
            assert (cmd[b, i] <= hi + 1e-12).all() and (cmd[b, i] >= lo - 1e-12).all()
            ours = np.sum((S * (A @ cmd[b, i] - tau[b, i])) ** 2)
            ref = lsq_linear(S[:, None] * A, S * tau[b, i], bounds=(lo, hi), tol=1e-12).x
            best = np.sum((S * (A @ ref - tau[b, i])) ** 2)
            assert ours <= best * (1 + 1e-6) + 1e-9
            assert ((cmd[b, i] == hi) | (cmd[b, i] == lo)).any()  # it saturates per thruster


def test_thrust_follows_first_order_response() -> None:
    """A step command: f(t) = u (1 - exp(-t / T)) at every step, T = 0.15 s, 0.02 s steps."""
    sc = make_scenario(PRESET)
    sim = FormationSim(sc, 1)
    sim.set_state(0, np.zeros((4, 6)) + [0, 0, 5, 0, 0, 0], np.zeros((4, 6)))
    u = np.zeros((1, 4, 8))
    u[0, :, 0] = 30.0
    u[0, :, 5] = -20.0
    for n in range(1, 40):
        sim.step_thrust(u)
        t = n * sc.dt
        np.testing.assert_allclose(sim.thrust, u * (1 - np.exp(-t / 0.15)), rtol=0, atol=1e-12)
    # and the generalized force is the allocation matrix times it
    A = VehicleParams.preset("bluerov2_heavy").allocation_matrix()
    np.testing.assert_allclose(sim.tau_achieved[0], sim.thrust[0] @ A.T, atol=1e-12)


# ------------------------------------------------------------------------------------------------
# an independent, plainly written implementation of the vehicle (no package code but the parameters)
# ------------------------------------------------------------------------------------------------
def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _rot(phi: float, th: float, psi: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def _numpy_derivative(v: VehicleParams, x: np.ndarray, tau: np.ndarray, d: np.ndarray) -> np.ndarray:
    """M v_dot + C(v) v + D(v) v + g(eta) = tau + d, eta_dot = J(eta) v (Fossen 2011, eqs. 2.40, 3.45, 4.6)."""
    eta, nu = x[:6], x[6:]
    phi, th, psi = eta[3:]
    T = np.array(
        [
            [1, np.sin(phi) * np.tan(th), np.cos(phi) * np.tan(th)],
            [0, np.cos(phi), -np.sin(phi)],
            [0, np.sin(phi) / np.cos(th), np.cos(phi) / np.cos(th)],
        ]
    )
    eta_dot = np.concatenate([_rot(phi, th, psi) @ nu[:3], T @ nu[3:]])
    m = v.mass
    MRB = np.diag([m, m, m, *v.inertia])
    MA = -np.diag([*v.added_mass_lin, *v.added_mass_rot])
    v1, w = nu[:3], nu[3:]
    CRB = np.zeros((6, 6))
    CRB[:3, 3:] = -m * _skew(v1)
    CRB[3:, :3] = -m * _skew(v1)
    CRB[3:, 3:] = -_skew(np.diag(v.inertia) @ w)
    a1, a2 = MA[:3, :3] @ v1, MA[3:, 3:] @ w
    CA = np.zeros((6, 6))
    CA[:3, 3:] = -_skew(a1)
    CA[3:, :3] = -_skew(a1)
    CA[3:, 3:] = -_skew(a2)
    D = -np.diag([*v.damping_lin, *v.damping_rot]) + np.diag(np.asarray(v.quad_damping) * np.abs(nu))
    W, B = v.weight_n, v.buoyancy_n
    rg, rb = np.asarray(v.r_g), np.asarray(v.r_b)
    Rt = _rot(phi, th, psi).T
    fg = Rt @ np.array([0, 0, W])  # weight, down in the Earth frame
    fb = -Rt @ np.array([0, 0, B])  # buoyancy, up
    g = -np.concatenate([fg + fb, np.cross(rg, fg) + np.cross(rb, fb)])
    nu_dot = np.linalg.solve(MRB + MA, tau + d - CRB @ nu - CA @ nu - D @ nu - g)
    return np.concatenate([eta_dot, nu_dot])


def test_compiled_vehicle_matches_plain_numpy(rov: VehicleParams) -> None:
    """10 s open loop of one BlueROV2 Heavy on random thrust commands (new ones every 0.02 s step), with
    the scenario's sinusoidal disturbance: the package's kernel and the numpy model above, both RK4
    with the thrust's exact lag at the stage times, agree to 1e-9."""
    sc = make_scenario(PRESET)
    sim = FormationSim(sc, 1)
    eta0 = np.array([0.0, 0.0, 5.0, 0.1, -0.05, 0.3])
    sim.set_state(0, np.tile(eta0, (4, 1)), np.zeros((4, 6)))
    rng = np.random.default_rng(3)
    lo, hi = rov.thrust_limits()
    A = rov.allocation_matrix()
    Tc = np.array([t.time_constant for t in rov.thrusters])
    dist = sc.disturbance.table(4)[0]  # (amplitude, omega, phase, bias) x 6
    h = sc.dt
    x = np.concatenate([eta0, np.zeros(6)])
    f = np.zeros(8)
    for _ in range(500):
        u = rng.uniform(lo, hi)
        t0 = float(sim.t[0])
        sim.step_thrust(np.tile(u, (1, 4, 1)))

        def force(s: float, t0: float = t0, u: np.ndarray = u, f: np.ndarray = f) -> np.ndarray:
            thrust = u + (f - u) * np.exp(-s / Tc)
            d = dist[3] + dist[0] * np.sin(dist[1] * (t0 + s) + dist[2])
            return A @ thrust, d

        k1 = _numpy_derivative(rov, x, *force(0.0))
        k2 = _numpy_derivative(rov, x + h / 2 * k1, *force(h / 2))
        k3 = _numpy_derivative(rov, x + h / 2 * k2, *force(h / 2))
        k4 = _numpy_derivative(rov, x + h * k3, *force(h))
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        f = u + (f - u) * np.exp(-h / Tc)
    assert np.abs(x).max() > 0.5  # (it moved)
    np.testing.assert_allclose(sim.eta[0, 0], x[:6], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sim.nu[0, 0], x[6:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sim.thrust[0, 0], f, rtol=0, atol=1e-12)


def test_serial_and_threaded_agree_bit_for_bit() -> None:
    from auv_formation_env.envs.task import FormationTask

    out = []
    for threads in (1, 2):
        task = FormationTask(make_scenario(PRESET), num_envs=16, threads=threads, action_type="thrusters")
        task.reset(seeds=list(range(16)))
        rng = np.random.default_rng(4)
        for _ in range(50):
            task.step(rng.uniform(-1, 1, (16, 4, 8)))
        out.append((task.sim.eta.copy(), task.sim.thrust.copy()))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


# ------------------------------------------------------------------------------------------------
# the action levels and the front ends
# ------------------------------------------------------------------------------------------------
def test_thrusters_level_on_every_front_end() -> None:
    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import parallel_api_test
    from stable_baselines3.common.env_checker import check_env as sb3_check

    from auv_formation_env.envs.gym_env import AUVFormationVectorEnv
    from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

    penv = parallel_env(PRESET, action_type="thrusters")
    assert penv.action_space("auv_0").shape == (8,)
    parallel_api_test(penv, num_cycles=20)
    obs, infos = penv.reset(seed=0)
    assert infos["auv_0"]["thrust"].shape == (8,) and infos["auv_0"]["tau_achieved"].shape == (6,)
    obs, _, _, _, infos = penv.step({a: np.full(8, 0.5, np.float32) for a in penv.agents})
    assert (infos["auv_0"]["thrust"] > 0).all() and infos["auv_0"]["saturated"].shape == (8,)
    state = penv.state()  # the global state ends with every thruster's thrust (the lag's state)
    assert state.shape == penv.state_space.shape == (4 * 12 + 1 + 18 + 4 * 8,)
    np.testing.assert_allclose(state[-32:], np.stack([infos[a]["thrust"] for a in penv.agents]).ravel(), rtol=1e-6)
    genv = AUVFormationEnv(PRESET, action_type="thrusters")
    assert genv.action_space.shape == (32,)
    check_env(genv, skip_render_check=True)
    venv = AUVFormationVectorEnv(3, PRESET, action_type="thrusters")
    venv.reset(seed=0)
    _, _, _, _, vinfo = venv.step(np.zeros((3, 32)))
    assert vinfo["thrust"].shape == (3, 4, 8)
    sb3 = FormationVecEnv(2, PRESET, action_type="thrusters")
    assert sb3.action_space.shape == (8,)
    sb3.reset()
    sb3.step(np.zeros((8, 8)))
    from agents.smc import BioinspiredSMC

    with pytest.raises(ValueError, match="prior: the residual adds to a controller"):
        FormationVecEnv(2, PRESET, action_type="thrusters", prior=BioinspiredSMC(parallel_env(PRESET)))
    sb3_check(AUVFormationEnv(PRESET, action_type="thrusters"), warn=False)
    from pettingzoo.test import api_test

    from auv_formation_env import auv_formation_v2

    aec = auv_formation_v2.env(scenario=PRESET, action_type="thrusters")
    api_test(aec, num_cycles=10)
    aec.reset(seed=0)
    with pytest.raises(ValueError, match=r"must have shape \(8,\)"):
        aec.step(np.zeros(6))
    import gymnasium as gym

    assert gym.make("AUVFormation-v2", scenario=PRESET, action_type="thrusters").action_space.shape == (32,)


def test_force_level_allocates_and_reports() -> None:
    """At the force level the commanded tau is allocated: infos carry the thrust and the achieved force,
    and a DOF the thrusters cannot give counts as saturated."""
    env = parallel_env(PRESET)
    env.reset(seed=0)
    act = {a: np.array([1.0, 0, 0, 0, 0, 0], np.float32) for a in env.agents}  # 130 N surge: beyond them
    for _ in range(30):
        _, _, _, _, infos = env.step(act)
    i = infos["auv_0"]
    assert i["saturated"][0] and not i["saturated"][1:].any()
    assert 120 < i["tau_achieved"][0] < 130 and abs(i["tau_achieved"][5]) < 1e-6


def test_reference_controllers_fly_the_presets() -> None:
    """Both SMCs, with the presets' gains, fly 20 s of each BlueROV2 preset without ending the episode
    and close the formation (the full-length figures: docs/controllers.md)."""
    from agents.smc import BioinspiredSMC, ConventionalSMC

    for name in (PRESET, "ring6_bluerov2_helix"):
        for cls in (ConventionalSMC, BioinspiredSMC):
            env = parallel_env(name, duration=20.0)
            pol = cls(env)
            obs, infos = env.reset(seed=0)
            first = np.mean([np.linalg.norm(infos[a]["formation_error"][:3]) for a in infos])
            while env.agents:
                obs, _, term, _, infos = env.step(pol(obs))
            assert not any(term.values()), (name, cls.__name__)
            last = np.mean([np.linalg.norm(infos[a]["formation_error"][:3]) for a in infos])
            assert last < max(first, 0.5), (name, cls.__name__, first, last)


# ------------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"direction": [0, 0, 0]}, "Thruster.direction must be a non-zero vector"),
        ({"max_forward": -1.0}, "Thruster.max_forward must be positive"),
        ({"max_reverse": 0.0}, "Thruster.max_reverse must be positive"),
        ({"time_constant": -0.1}, "Thruster.time_constant"),
        ({"position": [0, 0]}, "Thruster.position must have shape"),
        ({"time_constant": float("nan")}, "Thruster.time_constant must be finite"),
    ],
)
def test_bad_thruster_named(fields: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Thruster(**fields)


def test_bad_thruster_tables_named() -> None:
    with pytest.raises(ValueError, match=r"VehicleParams.thrusters\[1\]: unknown key"):
        VehicleParams.from_dict({"thrusters": [{}, {"pos": [0, 0, 0]}]})
    with pytest.raises(ValueError, match="must be a list of thrusters"):
        VehicleParams(thrusters="eight")
    with pytest.raises(ValueError, match="the limit is 16"):
        VehicleParams(thrusters=[Thruster()] * 17)
    with pytest.raises(ValueError, match="unknown vehicle preset"):
        make_scenario("paper", vehicles="bluerov3")


def test_thrusters_level_needs_thrusters_and_fleet_one_count() -> None:
    with pytest.raises(ValueError, match="action_type='thrusters' needs vehicles with thrusters"):
        parallel_env("paper", action_type="thrusters")
    rov = VehicleParams.preset("bluerov2_heavy")
    mixed = [rov, rov, dataclasses.replace(rov, thrusters=rov.thrusters[:6]), rov]
    with pytest.raises(ValueError, match="same number of thrusters"):
        make_scenario("paper", vehicles=mixed)
    env = parallel_env(PRESET, action_type="thrusters")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"must have shape \(8,\)"):
        env.step({a: np.zeros(6) for a in env.agents})


def test_preset_table_with_overrides() -> None:
    """A scenario's vehicle table may start from a preset and change fields (here: a slower thruster)."""
    sc = make_scenario("paper", vehicles={"preset": "bluerov2_heavy", "mass": 14.0})
    assert sc.vehicles[0].mass == 14.0 and sc.vehicles[0].n_thrusters == 8
    assert VehicleParams.from_dict(sc.vehicles[0].to_dict()) == sc.vehicles[0]


@pytest.mark.parametrize("action_type", ["force", "acceleration", "thrusters"])
def test_fused_thruster_step_is_the_general_path(action_type: str) -> None:
    """The one-call step (ideal conditions, one thread) and the general path give the same bits."""
    from auv_formation_env.envs.task import FormationTask

    runs = []
    for fused in (True, False):
        task = FormationTask(make_scenario(PRESET), num_envs=8, action_type=action_type)
        assert task._fused_thrusters
        task._fused_thrusters = fused
        task.reset(seeds=list(range(8)))
        rng = np.random.default_rng(5)
        out = []
        for _ in range(40):
            r = task.step(rng.uniform(-1.2, 1.2, (8, 4, task.action_dim)))
            out.append((r.obs, r.reward, r.tau, r.saturated, r.thrust, r.tau_achieved, r.e1))
        runs.append(out)
    for a, b in zip(*runs, strict=True):
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x, y)


def test_gains_per_dof_and_per_preset() -> None:
    """A preset of other vehicles gets its own gains unless given; a gain may be 6 values (one per DOF)."""
    from agents.smc import SCENARIO_GAINS, BioinspiredSMC, ConventionalSMC

    env = parallel_env(PRESET)
    assert ConventionalSMC(env).beta0 == SCENARIO_GAINS[PRESET]["conventional"]["beta0"]
    assert BioinspiredSMC(env).A == SCENARIO_GAINS[PRESET]["bioinspired"]["A"]
    assert ConventionalSMC(parallel_env("paper")).beta0 == 100.0  # the paper's
    pol = ConventionalSMC(env, k1=[1, 1, 1, 2, 2, 2], beta0=3.0)
    obs, _ = env.reset(seed=0)
    assert np.isfinite(np.stack(list(pol(obs).values()))).all()
    with pytest.raises(ValueError, match="k1 must be a number or 6 finite numbers"):
        ConventionalSMC(env, k1=[1, 2])
    with pytest.raises(ValueError, match="need k1 > 0"):
        ConventionalSMC(env, k1=[1, 1, 1, 0, 1, 1])


def test_the_gains_go_by_the_vehicle_not_the_scenarios_name() -> None:
    """A BlueROV2 scenario of one's own (renamed, in sea water, at 14.8 V, heavier) flies the vehicle's
    gains, not the paper's (which tumble it); the paper's vehicle and one with other thrusters keep the
    paper's. Before 0.17 the gains went by the scenario's name."""
    from agents.smc import VEHICLE_GAINS, BioinspiredSMC, ConventionalSMC, vehicle_preset

    rov = VEHICLE_GAINS["bluerov2_heavy"]
    own = make_scenario(PRESET).replace(name="my_survey")
    sea = make_scenario("paper", vehicles={"preset": "bluerov2_heavy", "water": "sea", "voltage": 14.8}, tau_max=130.0)
    heavy = VehicleParams.preset("bluerov2_heavy").scaled(1.2)
    for sc in (own, sea, own.replace(vehicles=(heavy,) * own.n_agents)):
        assert vehicle_preset(sc) == "bluerov2_heavy", sc.name
        env = parallel_env(sc)
        assert (
            ConventionalSMC(env).phi == rov["conventional"]["phi"] and BioinspiredSMC(env).B == rov["bioinspired"]["B"]
        )
    moved = VehicleParams.preset("bluerov2_heavy")
    moved = dataclasses.replace(moved, thrusters=(Thruster(position=(0.3, 0.0, 0.0)), *moved.thrusters[1:]))
    for sc in (make_scenario("paper"), own.replace(vehicles=(moved,) * own.n_agents)):
        assert vehicle_preset(sc) is None
        assert ConventionalSMC(parallel_env(sc)).beta0 == 100.0  # the paper's


def test_disturbance_by_name_as_a_keyword() -> None:
    """``disturbance="none"`` (or "paper", or a table) as an env keyword, as in a scenario file."""
    assert not np.any(parallel_env(PRESET, disturbance="none").scenario.disturbance.amplitude)
    assert parallel_env("paper", disturbance={"amplitude": 1.0}).scenario.disturbance.amplitude == 1.0
    with pytest.raises(ValueError, match="disturbance must be 'paper', 'none' or a table"):
        parallel_env("paper", disturbance="calm")


def test_infos_thrust_is_not_written_after_it_is_handed_out() -> None:
    """The thrust and achieved force of a step's infos stay as they were through later steps and an
    autoreset (the arrays are fresh each step, and a reset copies before it writes)."""
    from auv_formation_env.envs.task import FormationTask

    for fused in (True, False):
        task = FormationTask(make_scenario(PRESET), num_envs=3, autoreset=True, action_type="thrusters")
        task._fused_thrusters = fused
        task.reset(seeds=[0, 1, 2])
        r = task.step(np.full((3, 4, 8), 0.5))
        kept = (r.thrust, r.thrust.copy(), r.tau_achieved, r.tau_achieved.copy())
        task.step(np.full((3, 4, 8), -0.5))
        task.reset(env_ids=np.array([1]))
        assert np.array_equal(kept[0], kept[1]) and np.array_equal(kept[2], kept[3])
        assert (task.sim.thrust[1] == 0).all() and (task.sim.thrust[0] != kept[1][0]).all()


def test_a_fleet_that_leaves_the_numbers_keeps_finite_thruster_infos() -> None:
    """At the acceleration level a non-finite state gives a non-finite force to allocate: the fleet
    ends (non_finite_state) and its infos' thrust and achieved force stay finite, as every info does."""
    from auv_formation_env import termination_reason

    env = parallel_env(PRESET, action_type="acceleration")
    env.reset(seed=0)
    env.unwrapped.task.sim.nu[0, 0, 0] = np.inf
    env.unwrapped.task._meas_nu[0, 0, 0] = np.inf
    _, _, term, _, infos = env.step({a: np.zeros(6, np.float32) for a in env.agents})
    assert term["auv_0"] and termination_reason(infos["auv_0"]["termination_code"]) == "non_finite_state"
    for a in infos:
        assert np.isfinite(infos[a]["thrust"]).all() and np.isfinite(infos[a]["tau_achieved"]).all()


def test_pickled_and_reseeded_thruster_envs_continue_identically() -> None:
    import pickle

    env = parallel_env("ring6_bluerov2_helix", action_type="thrusters")
    first, _ = env.reset(seed=3)
    act = {a: np.full(8, 0.3, np.float32) for a in env.agents}
    env.step(act)
    twin = pickle.loads(pickle.dumps(env))
    a, b = env.step(act), twin.step(act)
    assert all(np.array_equal(a[0][k], b[0][k]) for k in a[0])
    assert np.array_equal(a[4]["auv_0"]["thrust"], b[4]["auv_0"]["thrust"])
    again, _ = env.reset(seed=3)
    assert all(np.array_equal(first[k], again[k]) for k in first)


def test_a_tiny_inertia_is_not_refused_for_an_acceleration_scale_the_level_never_uses():
    """At the thrusters (or force) level the default accel_max is unused: a vehicle table whose default
    would be out of range builds; at the acceleration level the error names accel_max's default."""
    tiny = {"preset": "bluerov2_heavy", "inertia": [1e-12, 1e-12, 1e-12], "added_mass_rot": [0.0, 0.0, 0.0]}
    for level in ("thrusters", "force"):
        env = parallel_env("square4_bluerov2_lawnmower", action_type=level, vehicles=tiny)
        assert env.task.action_type == level
    with pytest.raises(ValueError, match=r"accel_max \(the default: tau_max / the heaviest nominal mass"):
        parallel_env("square4_bluerov2_lawnmower", action_type="acceleration", vehicles=tiny)
