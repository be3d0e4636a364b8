"""Reference policies: locality, convergence, smoothness (issue 3)."""

import numpy as np
import pytest

from agents import BioinspiredSMC, ConventionalSMC, ZeroPolicy, shunting_update
from auv_formation_env import CommGraph, Formation, Helix, Scenario, VehicleParams, parallel_env
from auv_formation_env.envs.rollout import rollout
from auv_formation_env.metrics import episode_metrics
from auv_formation_env.physics.dynamics import coriolis_matrix, damping_matrix, jacobian, jacobian_dot


def random_scenario(seed=3, n=5):
    rng = np.random.default_rng(seed)
    eta0 = np.concatenate([rng.uniform(-8, 8, (n, 3)), rng.uniform(-0.3, 0.3, (n, 3))], 1)
    vehicles = tuple(VehicleParams.paper().scaled(rng.uniform(0.7, 1.3)) for _ in range(n))
    graph = CommGraph.random_connected(n, 0.3, seed=seed, pinned=(1, 3))
    return Scenario(
        graph=graph,
        formation=Formation.wedge(n, 6.0),
        trajectory=Helix(radius=25, speed=2, climb=0.3),
        vehicles=vehicles,
        initial_eta=eta0,
        initial_nu=rng.normal(size=(n, 6)) * 0.2,
        name="random",
    )


def global_oracle(env, k1, robust_fn):
    """tau from the global state with the formulas of docs/model.md §3 (matrix form, no observations)."""
    task = env.unwrapped.task
    sc = env.unwrapped.scenario
    eta, nu = task.sim.eta[0], task.sim.nu[0]
    ref, ref_v, ref_a = (r[0] for r in task.sim.reference())
    H = sc.graph.H
    xi = eta - sc.formation.offsets - ref
    eta_dot = np.einsum("nij,nj->ni", jacobian(eta), nu)
    e1 = H @ xi
    e1_dot = H @ (eta_dot - ref_v)
    s = k1 * H @ e1 + e1_dot
    tau_p = -k1 * e1_dot + ref_a - robust_fn(s)
    taus = []
    for i, v in enumerate(sc.nominal):
        J = jacobian(eta[i])
        nudot = np.linalg.solve(J, tau_p[i] - jacobian_dot(eta[i], nu[i]) @ nu[i])
        taus.append(np.diag(v.mass_diag) @ nudot + (coriolis_matrix(v, nu[i]) + damping_matrix(v, nu[i])) @ nu[i])
    return np.clip(np.array(taus) / sc.tau_max, -1, 1), s


@pytest.mark.parametrize("kind", ["smc", "bio"])
def test_actions_from_observations_equal_global_formulas(kind):
    env = parallel_env(random_scenario())
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(30):  # move away from the initial state
        obs, *_ = env.step({a: rng.uniform(-0.2, 0.2, 6) for a in env.agents})
    if kind == "smc":
        pol = ConventionalSMC(env, k1=4.0, beta0=50.0, phi=0.5)
        expect, s = global_oracle(env, 4.0, lambda s: 50.0 * np.clip(s / 0.5, -1, 1))
    else:
        pol = BioinspiredSMC(env, k1=4.0, beta0=10.0)
        expect, s = global_oracle(
            env, 4.0, lambda s: 10.0 * shunting_update(0.0, s, env.unwrapped.scenario.dt, 100, 30, 30)
        )
    got = pol(obs)
    acts = np.array([got[a] for a in env.agents])
    assert np.abs(expect).max() > 0.05  # not a trivial comparison
    np.testing.assert_allclose(acts, expect, atol=2e-4)  # float32 observations
    # each agent from its own observation only: feeding one agent alone gives the same action
    pol.reset()
    solo = pol({"auv_2": obs["auv_2"]})
    np.testing.assert_allclose(solo["auv_2"], got["auv_2"], atol=1e-7)


def test_shunting_update_exact_and_bounded():
    s = np.array([-500.0, -3.0, 0.0, 2.0, 800.0])
    x = np.array([10.0, -5.0, 4.0, 0.0, -30.0])
    h = 0.01
    # the exact solution equals a very fine forward-Euler integration
    y = x.copy()
    for _ in range(200000):
        y = y + (h / 200000) * (-100 * y + (30 - y) * np.maximum(s, 0) - (30 + y) * np.maximum(-s, 0))
    np.testing.assert_allclose(shunting_update(x, s, h, 100, 30, 30), y, atol=1e-4)
    big = shunting_update(np.zeros(3), np.array([1e6, -1e6, 0]), 1.0, 100, 30, 30)
    assert np.all(big <= 30) and np.all(big >= -30)


@pytest.fixture(scope="module")
def paper_runs():
    env = parallel_env()
    bio = rollout(env, BioinspiredSMC(env), seed=0)
    smc = rollout(env, ConventionalSMC(env, phi=1.0), seed=0)
    zero = rollout(env, ZeroPolicy(env), seed=0)
    return bio, smc, zero


def test_bioinspired_paper_convergence(paper_runs):
    bio, _, zero = paper_runs
    fe = np.linalg.norm(bio.formation_error[..., :3], axis=-1)  # [T, N]
    e1 = np.linalg.norm(bio.e1[..., :3], axis=-1)
    assert bio.t[-1] == pytest.approx(20.0)
    # consensus errors (paper Figs. 4-5) are inside 0.1 m for the whole last 5 s
    assert e1[bio.t >= 15].max() < 0.1
    # formation error: every vehicle within 0.2 m at t = 20 s; see the README for why not 0.1 m
    assert fe[-1].max() < 0.2
    assert fe[-1].max() < 0.01 * np.linalg.norm(zero.formation_error[-1, :, :3], axis=-1).max()


def test_bioinspired_never_saturates_after_5s(paper_runs):
    bio, _, _ = paper_runs
    assert np.abs(bio.tau[bio.t > 5.0]).max() < 0.999 * 300


def test_bioinspired_smoother_than_smc(paper_runs):
    bio, smc, _ = paper_runs
    mb, ms = episode_metrics(bio, t0=10), episode_metrics(smc, t0=10)
    assert mb["force_tv"] < 1e-3 * ms["force_tv"]
    assert mb["force_hf"] < 0.05 < ms["force_hf"]


def test_bioinspired_longer_horizon_reaches_10cm():
    env = parallel_env(duration=30.0)
    ep = rollout(env, BioinspiredSMC(env), seed=0)
    fe = np.linalg.norm(ep.formation_error[..., :3], axis=-1)
    assert fe[ep.t >= 28].max() < 0.1


@pytest.mark.parametrize("policy", ["bio", "smc"])
def test_converges_on_other_scenario(policy):
    n = 6
    sc = Scenario(
        graph=CommGraph.ring(n, pinned=(0, 3)),
        formation=Formation.polygon(n, 8.0),
        trajectory=Helix(radius=30, speed=2.0, climb=0.2),
        initial_eta=np.concatenate([np.random.default_rng(0).uniform(-5, 5, (n, 3)) + [30, 0, 0], np.zeros((n, 3))], 1),
        duration=20.0,
        name="ring6",
    )
    env = parallel_env(sc)
    pol = BioinspiredSMC(env) if policy == "bio" else ConventionalSMC(env, phi=3.0)
    ep = rollout(env, pol, seed=0)
    fe = np.linalg.norm(ep.formation_error[..., :3], axis=-1)
    assert ep.termination_reason is None
    assert fe[0].max() > 5
    assert fe[ep.t >= 18].max() < 0.2


def test_bad_gains():
    env = parallel_env()
    with pytest.raises(ValueError, match="k1"):
        BioinspiredSMC(env, k1=0)
    with pytest.raises(ValueError, match="switching"):
        ConventionalSMC(env, switching="tanh")
    with pytest.raises(ValueError, match="unknown agent"):
        ConventionalSMC(env)({"auv_7": np.zeros(83)})


# ---------------------------------------------------------------------------------------- observer=True
CURRENT = {"conditions": {"current": (0.3, 0.0, 0.0)}, "duration": 40.0}  # the survey's first leg, into it


@pytest.mark.parametrize("law", [ConventionalSMC, BioinspiredSMC])
def test_observer_estimates_the_current_from_own_measurements(law):
    """The estimate converges to the true 0.3 m/s (never read: the controller sees only observations)."""
    env = parallel_env("square4_bluerov2_lawnmower", **CURRENT)
    ctrl = law(env, observer=True)
    obs, _ = env.reset(seed=0)
    for _ in range(1000):  # 20 s
        obs, *_ = env.step(ctrl(obs))
    np.testing.assert_allclose(ctrl.observer.current(), np.tile([0.3, 0.0, 0.0], (4, 1)), atol=0.03)


@pytest.mark.parametrize("law, rms_max", [(ConventionalSMC, 0.08), (BioinspiredSMC, 0.16)])
def test_observer_holds_formation_in_a_current_the_paper_laws_lose(law, rms_max):
    from auv_formation_env.envs.rollout import rollout_batch

    paper, observed = (
        rollout_batch("square4_bluerov2_lawnmower", lambda env, o=o: law(env, observer=o), [0], **CURRENT)[0]
        for o in (False, True)
    )
    assert paper.termination_reason is not None  # computed torque on the ground velocity: it flips
    assert observed.termination_reason is None
    assert episode_metrics(observed)["formation_pos_rms"] < rms_max


def test_observer_off_is_the_papers_law_and_bad_options_are_named():
    env = parallel_env("square4_bluerov2_lawnmower")
    obs, _ = env.reset(seed=0)
    a, b = ConventionalSMC(env), ConventionalSMC(env, observer=False)
    assert a.observer is None
    for k in obs:
        np.testing.assert_array_equal(a(obs)[k], b(obs)[k])
    with pytest.raises(TypeError, match="observer must be True or False"):
        ConventionalSMC(env, observer="yes")
    with pytest.raises(ValueError, match="observer_gain"):
        BioinspiredSMC(env, observer=True, observer_gain=0.0)
    with pytest.raises(ValueError, match="current_gain"):
        BioinspiredSMC(env, observer=True, current_gain=-1.0)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="lag_lead"):
            ConventionalSMC(env, observer=True, lag_lead=bad)


@pytest.mark.parametrize("law", [ConventionalSMC, BioinspiredSMC])
def test_the_lag_lead_inverts_one_period_of_the_modelled_thruster_lag(law):
    """With lag_lead = 1 the command is the one that brings the estimated applied force to the wanted one
    in one period of the first-order lag (g = 1 - exp(-h / T)); lag_lead = 0 commands the wanted force
    itself (the observer form of 0.10); without a lag (the paper's vehicle) there is no lead."""
    env = parallel_env("square4_bluerov2_lawnmower", **CURRENT)
    obs, _ = env.reset(seed=0)
    lead, plain = law(env, observer=True), law(env, observer=True, lag_lead=0.0)
    g = 1.0 - np.exp(-env.scenario.dt / 0.15)
    assert lead.lag_lead == pytest.approx((1 - g) / g) and plain.lag_lead == 0.0
    plain(obs)  # first call: the same estimates, nothing applied yet
    a_lead = lead(obs)
    wanted = plain.observer.state["agents"]["tau"] / g  # the plain command (clipped): its applied force / g
    ahead = np.clip(wanted * (1 + lead.lag_lead), -lead.tau_max, lead.tau_max)
    np.testing.assert_allclose(lead.observer.state["agents"]["tau"], g * ahead, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.stack([a_lead[k] for k in env.possible_agents]), ahead / lead.tau_max, rtol=1e-6)
    assert not np.allclose(ahead, wanted)  # (the lead is not empty here)
    assert law(parallel_env("paper"), observer=True).lag_lead == 0.0  # no thrusters, no lag


@pytest.mark.parametrize("law, rms_max", [(ConventionalSMC, 0.05), (BioinspiredSMC, 0.08)])
def test_the_observer_with_its_lead_holds_the_survey_into_a_current_as_in_still_water(law, rms_max):
    """The issue's target: every run survives the 0.3 m/s current along the survey's legs, within 1.5 x
    the still-water error (the paper's forms flip, the 0.10 observer form lost the backward legs)."""
    from auv_formation_env.envs.rollout import rollout_batch

    runs = {
        (c, lead): rollout_batch(
            "square4_bluerov2_lawnmower",
            lambda env, lead=lead: law(env, observer=True, lag_lead=lead),
            [0, 1],
            conditions={"current": c},
        )  # fmt: skip
        for c, lead in (((0.3, 0.0, 0.0), 1.0), ((0.0, 0.0, 0.0), 1.0), ((0.3, 0.0, 0.0), 0.0))
    }
    current, still, old = (runs[k] for k in runs)
    assert all(ep.termination_reason is None for ep in current + still)
    assert all(ep.termination_reason is not None for ep in old)
    rms = [episode_metrics(ep)["formation_pos_rms"] for ep in current]
    assert max(rms) < rms_max
    assert max(rms) < 1.5 * min(episode_metrics(ep)["formation_pos_rms"] for ep in still)


def test_the_lead_study_cell_flies_an_observer_form_at_a_given_lead_under_given_conditions():
    """``python -m studies.current --leads``'s cell: without the lead the conventional observer form loses
    the survey into the current (the 0.10 form), with the default lead it holds it."""
    from studies.current import LEAD_CONDITIONS, lead_markdown, run_cell

    cond = "0.3 m/s along x"
    old, led = (
        run_cell("square4_bluerov2_lawnmower", "smc", True, cond, [0], lead, LEAD_CONDITIONS[cond])
        for lead in (0.0, 1.0)
    )
    assert sum(old["lost"].values()) == 1 and not led["lost"] and led["rms"][0] < 0.05
    row = lead_markdown([led]).splitlines()[-1]
    assert row.startswith("| smc | 1 | 0.3 m/s along x | ") and row.endswith("| 0/1 |")
