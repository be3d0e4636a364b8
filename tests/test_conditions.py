"""Imperfect conditions: each one does what its documentation says, and only that."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from auv_formation_env import FormationTask, Scenario, make_scenario, parallel_env, termination_reason
from auv_formation_env.envs.kernel import split_observation
from auv_formation_env.scenarios.conditions import Conditions

ALL_ON = make_scenario("paper_rough_sea").conditions  # every condition on (the shipped preset)


#: conditions added after paper_rough_sea's episodes were locked (goldens, shipped results): the fuzzer's
#: all-conditions scenario (qa.fuzz.preset_dicts) switches them on instead
LATER = ("actuator_delay",)


def test_rough_preset_switches_every_condition_on():
    off = [
        f
        for f in Conditions.__dataclass_fields__
        if "time" not in f and f not in LATER and getattr(ALL_ON, f) == getattr(Conditions(), f)
    ]
    assert not off, off


def test_fuzzed_all_conditions_scenario_switches_every_condition_on():
    from qa.fuzz import preset_dicts

    on = Scenario.from_dict(preset_dicts()["all_conditions"]).conditions
    off = [f for f in Conditions.__dataclass_fields__ if "time" not in f and getattr(on, f) == getattr(Conditions(), f)]
    assert not off, off


def _open_loop(scenario, commands, delay=0.0, action_type="force"):
    """The states of one fleet driven open loop by ``commands`` [T, N, A] (no autoreset, still water)."""
    task = FormationTask(scenario.replace(conditions=Conditions(actuator_delay=delay)), num_envs=1,
                         autoreset=False, action_type=action_type)  # fmt: skip
    task.reset(seeds=[0])
    out, taus = [], []
    for a in commands:
        res = task.step(a[None])
        out.append(np.concatenate([task.sim.eta[0], task.sim.nu[0]], -1))
        taus.append(res.tau[0].copy())
    return np.array(out), np.array(taus)


@pytest.mark.parametrize("preset, action_type", [("paper", "force"), ("square4_bluerov2_lawnmower", "force"),
                                                 ("square4_bluerov2_lawnmower", "thrusters")])  # fmt: skip
def test_actuator_delay_of_whole_periods_shifts_the_commands(preset, action_type):
    """A delay of k control periods is the undelayed plant driven by the commands k periods later, with
    zero force before the first one arrives; infos' tau stays the command."""
    sc = make_scenario(preset)
    width = 8 if action_type == "thrusters" else 6
    u = np.random.default_rng(3).uniform(-0.4, 0.4, (60, sc.n_agents, width))
    k = 3
    delayed, taus = _open_loop(sc, u, delay=k * sc.dt, action_type=action_type)
    shifted = np.concatenate([np.zeros((k, *u.shape[1:])), u[:-k]])
    ref, ref_taus = _open_loop(sc, shifted, action_type=action_type)
    np.testing.assert_array_equal(delayed, ref)
    assert not np.allclose(delayed, _open_loop(sc, u, action_type=action_type)[0])
    if action_type == "force":  # the command, not what the actuators got
        np.testing.assert_array_equal(taus, np.clip(u, -1, 1) * sc.tau_max)


def test_actuator_delay_is_rounded_to_physics_substeps():
    """With 4 substeps per period a 1-substep delay holds the previous command over the period's first
    substep: the same states as a plant stepped at the substep rate with the command sequence shifted by
    one substep (to round-off); 0.6 substeps rounds to 1, 0.4 of one is refused, naming the field."""
    sc = Scenario.paper(substeps=4, dt=0.04)
    h = sc.dt / 4
    u = np.random.default_rng(4).uniform(-0.4, 0.4, (40, 4, 6))
    delayed, _ = _open_loop(sc, u, delay=0.6 * h)
    fine = Scenario.paper(substeps=1, dt=h)
    per_sub = np.repeat(u, 4, axis=0)
    shifted = np.concatenate([np.zeros((1, 4, 6)), per_sub[:-1]])
    ref, _ = _open_loop(fine, shifted)
    np.testing.assert_allclose(delayed, ref[3::4], rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="actuator_delay = .* less than half a physics substep"):
        Scenario.paper(substeps=4, dt=0.04, conditions=Conditions(actuator_delay=0.4 * h))


def test_actuator_delay_starts_from_zero_after_each_reset():
    sc = Scenario.paper(conditions=Conditions(actuator_delay=0.05))
    task = FormationTask(sc, num_envs=2, autoreset=False)
    task.reset(seeds=[0, 1])
    a = np.full((2, 4, 6), 0.5)
    for _ in range(10):
        task.step(a)
    task.reset(env_ids=np.array([1]), seeds=[1])
    nu0 = task.sim.nu.copy()
    task.step(a)  # env 1's force is still zero (5 periods in flight): it moves as an unforced vehicle
    fresh = FormationTask(sc, num_envs=1, autoreset=False)
    fresh.reset(seeds=[1])
    fresh.step(np.zeros((1, 4, 6)))
    np.testing.assert_array_equal(task.sim.nu[1], fresh.sim.nu[0])
    assert not np.array_equal(task.sim.nu[0], nu0[0])


@pytest.mark.parametrize("value, match", [(-0.01, "actuator_delay must be >= 0"), (float("nan"), "actuator_delay must be finite"),
                                          (11.0, "actuator_delay = 11.0 s is above the limit 10 s"), ("0.1", "actuator_delay: expected a number")])  # fmt: skip
def test_actuator_delay_bad_values_are_named(value, match):
    with pytest.raises((ValueError, TypeError), match=match):
        Conditions(actuator_delay=value)


def run_task(cond, steps=100, seed=0, B=1, actions=None):
    task = FormationTask(Scenario.paper(conditions=cond), num_envs=B)
    obs = [task.reset(seeds=[seed + b for b in range(B)]).copy()]
    eta = [task.sim.eta.copy()]
    rew = []
    rng = np.random.default_rng(99)
    for k in range(steps):
        a = actions[k] if actions is not None else rng.uniform(-0.3, 0.3, (B, 4, 6))
        res = task.step(a)
        obs.append(res.obs.copy())
        eta.append(task.sim.eta.copy())
        rew.append(res.reward.copy())
    return task, np.array(obs), np.array(eta), np.array(rew)


def test_received_path_equals_ideal_when_nothing_is_lost():
    """The sensing/communication pipeline with no noise, no delay and (practically) no loss is the ideal one."""
    _, o_ideal, _, r_ideal = run_task(Conditions(), 200)
    _, o_recv, _, r_recv = run_task(Conditions(packet_loss=1e-300), 200)
    np.testing.assert_allclose(o_recv, o_ideal, rtol=1e-6, atol=1e-5)
    np.testing.assert_array_equal(r_recv, r_ideal)


@pytest.mark.parametrize("k", [1, 3])
def test_delay_shares_neighbour_data_k_steps_old(k):
    task, obs, eta, _ = run_task(Conditions(delay_steps=k), 30)
    nbrs = split_observation(obs[:, 0], task.max_degree)["neighbours"]
    # agent 1 (index 1) has neighbours 0 and 2 on the path graph; slot 0 is agent 0
    j = task.scenario.graph.neighbour_table()[0][1, 0]
    for t in range(k, 30):
        np.testing.assert_allclose(nbrs["rel_pose"][t, 1, 0], eta[t - k, 0, j] - eta[t, 0, 1], atol=1e-4)
    # before k steps have passed the first message is held
    np.testing.assert_allclose(nbrs["rel_pose"][1, 1, 0], eta[0, 0, j] - eta[1, 0, 1], atol=1e-4)


def test_packet_loss_holds_the_last_value_at_the_given_rate():
    p = 0.3
    task, obs, eta, _ = run_task(Conditions(packet_loss=p), 400)
    nbrs = split_observation(obs[:, 0], task.max_degree)["neighbours"]
    i, s = 1, 0
    j = task.scenario.graph.neighbour_table()[0][i, s]
    shared = nbrs["rel_pose"][:, i, s] + eta[:, 0, i]  # what agent i holds of agent j's pose
    fresh = np.all(np.abs(shared - eta[:, 0, j]) < 1e-4, axis=-1)[1:]
    held = np.all(np.abs(shared[1:] - shared[:-1]) < 1e-4, axis=-1)
    assert np.all(fresh | held)  # every value is either new or the previous one
    rate = 1 - fresh.mean()
    assert abs(rate - p) < 4 * np.sqrt(p * (1 - p) / len(fresh)), rate


def test_measurement_noise_is_in_the_observation_only():
    sigma = 0.05
    actions = np.random.default_rng(3).uniform(-0.3, 0.3, (300, 1, 4, 6))
    _, o_clean, eta_clean, r_clean = run_task(Conditions(), 300, actions=actions)
    _, o_noisy, eta_noisy, r_noisy = run_task(Conditions(noise_position=sigma), 300, actions=actions)
    # same actions -> same true motion and rewards (rewards use the true state)
    np.testing.assert_array_equal(eta_noisy, eta_clean)
    np.testing.assert_array_equal(r_noisy, r_clean)
    err = o_noisy[:, 0, :, :3] - eta_clean[:, 0, :, :3]
    assert abs(err.std() - sigma) < 0.1 * sigma and abs(err.mean()) < 0.01
    np.testing.assert_allclose(o_noisy[:, 0, :, 3:12], o_clean[:, 0, :, 3:12], atol=1e-5)  # attitude, velocity clean


def test_model_uncertainty_perturbs_the_plant_not_the_nominal():
    f = 0.3
    sc = Scenario.paper(conditions=Conditions(model_uncertainty=f))
    task = FormationTask(sc, num_envs=3)
    task.reset(seeds=[0, 1, 0])
    nominal = np.stack([v.packed() for v in sc.nominal])
    p = task.sim.params
    np.testing.assert_array_equal(p[0], p[2])  # reproducible per seed
    assert not np.allclose(p[0], p[1])
    ratio = (1 / p[:, :, :6]) / (1 / nominal[None, :, :6])  # the mass matrix diagonal
    assert ratio.min() >= (1 - f) - 1e-12 and ratio.max() <= 1 + f + 1e-12
    assert not np.allclose(ratio, 1.0)
    env = parallel_env(sc)
    env.reset(seed=0)
    assert env.unwrapped.scenario.nominal == sc.vehicles  # what a controller builds its model from


def test_slowly_varying_current_and_random_loads_have_the_set_statistics():
    c = Conditions(
        current=(0.4, 0.0, 0.0),
        current_variation=0.1,
        current_time_constant=5.0,
        random_force=4.0,
        random_time_constant=0.5,
    )
    task = FormationTask(Scenario.paper(conditions=c, duration=400.0), num_envs=4)
    task.reset(seeds=[0, 1, 2, 3])
    cur, load = [], []
    for _ in range(20000):
        task.step(np.zeros((4, 4, 6)))
        cur.append(task.sim.current.copy())
        load.append(task.sim.d_extra[:, 0, :3].copy())
    cur, load = np.array(cur), np.array(load)
    assert abs(cur[..., 0].mean() - 0.4) < 0.05
    assert abs(cur.std(axis=0).mean() - 0.1) < 0.03
    assert abs(load.std() - 4.0) < 0.4
    assert np.all(task.sim.d_extra[:, :, 3:] == 0)  # random_moment is off
    # slowly varying: the one-step change is far below the spread (correlation time 5 s)
    assert np.abs(np.diff(cur, axis=0)).max() < 0.05


def test_rate_limit_bounds_the_force_change_from_zero():
    rate = 1000.0
    sc = Scenario.paper(conditions=Conditions(rate_limit=rate))
    env = parallel_env(sc)
    env.reset(seed=0)
    prev = np.zeros((4, 6))
    for k in range(50):
        act = {a: np.full(6, 1.0 if (k // 10) % 2 == 0 else -1.0, dtype=np.float32) for a in env.agents}
        _, _, _, _, infos = env.step(act)
        tau = np.stack([infos[a]["tau"] for a in env.possible_agents])
        assert np.abs(tau - prev).max() <= rate * sc.dt + 1e-9
        prev = tau
    assert np.abs(prev).max() < sc.tau_max  # never reached the command: the limit is active


def test_every_condition_on_is_seeded_and_batch_independent():
    acts = np.random.default_rng(1).uniform(-0.3, 0.3, (150, 2, 4, 6))
    _, o1, e1, r1 = run_task(ALL_ON, 150, seed=5, actions=acts[:, 1:])
    _, o2, e2, r2 = run_task(ALL_ON, 150, seed=5, actions=acts[:, 1:])
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(e1, e2)
    # env 1 of a batch seeded (4, 5) is the single env seeded 5, random processes included
    _, ob, eb, rb = run_task(ALL_ON, 150, seed=4, B=2, actions=acts)
    np.testing.assert_array_equal(eb[:, 1], e1[:, 0])
    np.testing.assert_array_equal(ob[:, 1], o1[:, 0])
    assert np.isfinite(o1).all()


def test_pettingzoo_api_with_all_conditions_on():
    parallel_api_test(parallel_env(Scenario.paper(conditions=ALL_ON)), num_cycles=200)


def test_states_that_blow_up_never_reach_the_observation_as_nan():
    env = parallel_env()
    env.reset(seed=0)
    env.unwrapped.task.sim.eta[0, 2, 0] = np.nan
    obs, rew, term, _, infos = env.step({a: np.zeros(6, dtype=np.float32) for a in env.agents})
    assert all(term.values()) and termination_reason(infos["auv_0"]["termination_code"]) == "non_finite_state"
    assert all(np.isfinite(o).all() for o in obs.values()) and all(np.isfinite(r) for r in rew.values())
