"""The observer forms' parts for the real vehicle (docs/controllers.md, "The observer form on the real
vehicle"): the bounded lead's gain, the applied-force model against the simulator, the level hold, the
delay predictor, and their options' errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agents.observer import AppliedForce, LeadFilter
from agents.smc import OBSERVER_0_15, OBSERVER_0_16, BioinspiredSMC, ConventionalSMC
from auv_formation_env import FormationTask, make_scenario, parallel_env
from auv_formation_env.envs.kernel import split_observation
from auv_formation_env.envs.rollout import rollout_batch
from auv_formation_env.scenarios.conditions import Conditions

DT, LAG = 0.02, 0.15  # the BlueROV2 presets' control period and the T200's lag


def _simulated_gain(lead: LeadFilter, omega_h: float, periods: int = 4000) -> float:
    """|y / u| of the filter driven by a unit sinusoid, from its steady second half (least squares)."""
    k = np.arange(periods)
    u = np.sin(omega_h * k)
    y = np.array([lead("x", np.array([v]))[0] for v in u])
    half = slice(periods // 2, None)
    basis = np.stack([np.sin(omega_h * k[half]), np.cos(omega_h * k[half])], 1)
    coef = np.linalg.lstsq(basis, y[half], rcond=None)[0]
    return float(np.hypot(*coef))


def test_the_bounded_lead_gain_stays_below_three_up_to_nyquist_where_the_old_one_reaches_fifteen():
    omega_h = np.linspace(1e-3, np.pi, 400)
    bounded, old = LeadFilter(DT, LAG, LAG / 3).gain(omega_h), LeadFilter(DT, LAG, 0.0).gain(omega_h)
    assert bounded.max() <= 3.0 and bounded.max() == pytest.approx(2.97, abs=0.01)
    assert old[-1] == pytest.approx(15.0, abs=0.05) and bounded[0] == pytest.approx(1.0, abs=1e-3)
    for w in (2 * np.pi * 1.0 * DT, 2 * np.pi * 12.5 * DT, 0.97 * np.pi):  # the formula is the filter's
        fresh = LeadFilter(DT, LAG, LAG / 3)
        assert _simulated_gain(fresh, w) == pytest.approx(float(fresh.gain(np.array([w]))[0]), rel=1e-3)


def test_the_bounded_lead_through_the_lag_gives_the_faster_lag():
    """A lag of T fed the lead's output of a step follows the step as a lag of T / 3 would."""
    lead, g = LeadFilter(DT, LAG, LAG / 3), 1 - np.exp(-DT / LAG)
    applied, out = 0.0, []
    lead("x", np.array([0.0]))
    for _ in range(20):
        applied += g * (lead("x", np.array([1.0]))[0] - applied)
        out.append(applied)
    np.testing.assert_allclose(out, 1 - np.exp(-DT * np.arange(1, 21) / (LAG / 3)), atol=1e-12)


@pytest.mark.parametrize("delay_periods", [0, 2])
def test_the_applied_force_model_is_the_simulators_own_thrusters(delay_periods):
    """Driven open loop by commands that saturate some thrusters, the vehicle's model of its applied
    force (its allocation, each thrust's lag, the known delay) is what the simulator's thrusters give."""
    sc = make_scenario("square4_bluerov2_lawnmower")
    delay = delay_periods * sc.dt
    task = FormationTask(sc.replace(conditions=Conditions(actuator_delay=delay)), 1, autoreset=False)
    task.reset(seeds=[0])
    model = AppliedForce(list(sc.nominal), sc.dt, sc.tau_max, delay_periods, thrusters=True)
    st = {"tau": np.zeros((4, 6))}
    rng = np.random.default_rng(0)
    ids = np.arange(4)
    for _ in range(60):
        a = rng.uniform(-1.0, 1.0, (4, 6))
        res = task.step(a[None])
        model.commanded(st, res.tau[0], ids)
        np.testing.assert_allclose(st["tau"], res.tau_achieved[0], rtol=0, atol=1e-6)
    assert res.saturated.any()  # (the commands did saturate)


def test_level_hold_makes_roll_and_pitch_each_vehicles_own():
    """With ``level`` a vehicle's roll and pitch commands ignore the neighbours' shared attitude errors
    (the consensus' common mode, which holds no vehicle level), and the rest is the consensus law."""
    env = parallel_env("square4_bluerov2_lawnmower")
    obs, _ = env.reset(seed=3)
    o = np.stack([obs[a] for a in env.possible_agents])
    moved = o.copy()
    p = split_observation(moved, env.unwrapped.scenario.graph.max_degree)
    p["neighbours"]["e1"][..., 3:5] += 0.2  # (views into ``moved``)
    for law in (ConventionalSMC, BioinspiredSMC):
        level = [law(env, observer=True, form={"level": True}).act(x) for x in (o, moved)]
        plain = [law(env, observer=True).act(x) for x in (o, moved)]
        np.testing.assert_array_equal(level[0], level[1])
        assert not np.allclose(plain[0], plain[1])


def test_level_hold_keeps_a_vehicle_into_a_current_from_behind_where_the_old_form_pitches_over():
    """0.3 m/s against the survey's first leg (0.8 m/s through the water at the start): 0.15's form
    loses vehicles to pitch within seconds; held level by each vehicle they fly on."""
    kw = {"conditions": {"current": (-0.3, 0.0, 0.0)}, "duration": 12.0}
    for law in (ConventionalSMC, BioinspiredSMC):
        old, level = (
            rollout_batch(
                "square4_bluerov2_lawnmower",
                lambda env, f=f, law=law: law(env, observer=True, form=f),
                [21, 22, 23],
                **kw,
            )
            for f in (OBSERVER_0_15, {"level": True})
        )
        assert any(ep.termination_reason == "pitch_singularity" for ep in old)
        assert all(ep.termination_reason is None for ep in level)


def test_the_predictor_sees_the_vehicle_where_the_delayed_command_will_act():
    """Under a known 40 ms actuator delay the predicted own position two periods ahead is within a
    millimetre of where the vehicle is then (it moves about 2 cm in that time)."""
    env = parallel_env("square4_bluerov2_lawnmower", conditions={"actuator_delay": 0.04})
    ctrl = ConventionalSMC(env, observer=True, form=dict(OBSERVER_0_16))
    assert ctrl.observer.applied.delay == 2
    predicted, seen = {}, []
    orig = ctrl._predicted

    def spy(p, w, ids):  # noqa: ANN001, ANN202
        q, e1, e1_dot = orig(p, w, ids)
        predicted[len(seen) - 1] = q["eta"][:, :3].copy()  # (from the observation just seen)
        return q, e1, e1_dot

    ctrl._predicted = spy
    obs, _ = env.reset(seed=21)
    ctrl.reset()
    for _ in range(400):
        seen.append(split_observation(np.stack([obs[a] for a in env.possible_agents]), ctrl.max_degree)["eta"][:, :3])
        obs, *_ = env.step(ctrl(obs))
    err = [np.abs(predicted[k] - seen[k + 2]).max() for k in range(100, 398)]
    moved = [np.abs(seen[k + 2] - seen[k]).max() for k in range(100, 398)]
    assert np.median(err) < 1e-3 < 0.01 < np.median(moved)


def test_the_0_15_form_is_the_default_bit_for_bit():
    env = parallel_env("square4_bluerov2_lawnmower", conditions={"current": (0.3, 0.0, 0.0)})
    for law in (ConventionalSMC, BioinspiredSMC):
        a, b = law(env, observer=True), law(env, observer=True, form=dict(OBSERVER_0_15))
        obs, _ = env.reset(seed=1)
        for _ in range(50):
            x, y = a(obs), b(obs)
            for k in x:
                np.testing.assert_array_equal(x[k], y[k])
            obs, *_ = env.step(x)


def test_form_options_are_checked_and_named():
    env = parallel_env("square4_bluerov2_lawnmower")
    cases = [
        ({"levle": True}, ValueError, r"form: unknown option\(s\) \['levle'\]"),
        ({"level": 1}, TypeError, "form.level must be True or False"),
        ({"lead_fraction": 2.0}, ValueError, "form.lead_fraction"),
        ({"actuator_delay": -0.1}, ValueError, "form.actuator_delay"),
        ("fast", TypeError, "form must be a dict"),
    ]
    for form, exc, match in cases:
        with pytest.raises(exc, match=match):
            ConventionalSMC(env, observer=True, form=form)
    with pytest.raises(ValueError, match="parts of the observer form"):
        BioinspiredSMC(env, form={"thrust_model": True})
    tilted = make_scenario("square4_bluerov2_lawnmower")
    tilted = tilted.replace(trajectory=dataclasses.replace(tilted.trajectory, attitude=(0.0, 0.1, 0.0)))
    with pytest.raises(ValueError, match="form.level holds roll and pitch at zero"):
        ConventionalSMC(parallel_env(tilted), observer=True, form={"level": True})
    known = ConventionalSMC(parallel_env("square4_bluerov2_lawnmower", conditions={"actuator_delay": 0.1}),
                            observer=True, form=dict(OBSERVER_0_16))  # fmt: skip
    assert known.form["actuator_delay"] == 0.1 and known.observer.applied.delay == 5


def test_a_ramped_start_pulls_less_at_first_and_is_the_law_once_ramped_in():
    """``ramp``: at the first period the feedback acts on no error (the feed-forward alone); once ramped
    in it is the plain law (bit for bit for the stateless conventional law; the bioinspired neuron's
    memory of the ramp fades within seconds); a batched reset restarts the ramp for those fleets."""
    env = parallel_env("square4_bluerov2_lawnmower")
    obs, _ = env.reset(seed=4)
    o = np.stack([obs[a] for a in env.possible_agents])
    periods = int(4.0 / env.unwrapped.scenario.dt)
    for law in (ConventionalSMC, BioinspiredSMC):
        ramped, plain = law(env, form={"ramp": 1.0}), law(env)
        first = ramped.act(o)
        assert np.abs(first).sum() < 0.5 * np.abs(plain.act(o)).sum()
        for _ in range(periods):
            late, want = ramped.act(o), plain.act(o)
        np.testing.assert_allclose(late, want, rtol=0, atol=0 if law is ConventionalSMC else 1e-6)
        batch = np.stack([o, o])
        ramped.reset()
        for _ in range(60):
            ramped.act(batch)
        ramped.reset(env_ids=np.array([1]))
        out = ramped.act(batch)
        np.testing.assert_array_equal(out[1], first)
        assert not np.allclose(out[0], first)


def test_the_level_form_holds_noise_and_delay_on_the_survey():
    """Locks two of docs/controllers.md's findings on a 40 s survey (seed 21; steady second half): the
    bioinspired law with ``level`` keeps its accuracy under 2 cm / 0.01 rad / 0.02 m/s of noise (within
    2x of still water) and holds a 40 ms actuator delay within 0.15 m; the conventional law under the
    same noise does not (its boundary layer switches on the graph-amplified position noise)."""
    from auv_formation_env.metrics import episode_metrics

    noise = {"noise_position": 0.02, "noise_attitude": 0.01, "noise_velocity": 0.02}

    def rms(law, conditions):  # noqa: ANN001, ANN202
        f = {"level": True}
        ep = rollout_batch("square4_bluerov2_lawnmower", lambda env: law(env, observer=True, form=f),
                           [21], conditions=conditions, duration=40.0)[0]  # fmt: skip
        assert ep.termination_reason is None
        return episode_metrics(ep)["formation_pos_rms"]

    still = rms(BioinspiredSMC, {})
    assert rms(BioinspiredSMC, noise) < 2 * still
    assert rms(BioinspiredSMC, {"actuator_delay": 0.04}) < 0.15
    assert rms(ConventionalSMC, noise) > 10 * rms(ConventionalSMC, {})


def test_the_switching_filter_is_a_first_order_low_pass_restarted_by_a_reset():
    env = parallel_env("square4_bluerov2_lawnmower")
    ctrl = ConventionalSMC(env, form={"switching_filter": 0.2})
    ids = np.broadcast_to(np.arange(4), (2, 4))
    s0, s1 = np.zeros((2, 4, 6)), np.ones((2, 4, 6))
    ctrl._switching(s0, ids)
    out = [ctrl._switching(s1, ids)[0, 0, 0] for _ in range(10)]
    np.testing.assert_allclose(out, 1 - np.exp(-env.unwrapped.scenario.dt * np.arange(1, 11) / 0.2), rtol=1e-12)
    ctrl.reset(env_ids=np.array([1]))
    after = ctrl._switching(s0, ids)
    assert after[1].max() == 0.0 and after[0].min() > 0.5  # fleet 1 starts again at its own value
