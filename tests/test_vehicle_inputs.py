"""The policies that learn at the vehicle's own inputs: ``scratch_force`` (the force level, the paper rung)
and ``scratch_thrusters`` (8 thruster commands per agent, the BlueROV2 rungs). Their metadata carries the
interface they need; an env at another interface is refused with the option named; golden values lock
their behaviour."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("safetensors")

from agents import load_policy  # noqa: E402
from agents.policy import checkpoint_meta  # noqa: E402
from auv_formation_env import parallel_env, rung  # noqa: E402
from auv_formation_env.envs.rollout import rollout  # noqa: E402
from auv_formation_env.metrics import episode_metrics  # noqa: E402

#: the shipped policies were trained on version 2; the rungs build the latest version (3) by default
V2 = {"env_version": 2}
FORCE_ENV = {"action_type": "force", "action_mode": "filter", "action_tau": 0.2, **V2}


def test_the_metadata_names_every_interface_option():
    thr = checkpoint_meta("scratch_thrusters")["env_options"]
    assert thr["action_type"] == "thrusters" and thr["dt"] == 0.05
    assert thr["action_mode"] == "filter" and thr["action_tau"] == 0.1 and thr["observe_action"] is True
    force = checkpoint_meta("scratch_force")["env_options"]
    assert force["action_type"] == "force" and force["dt"] == 0.05 and force["action_tau"] == 0.2


@pytest.mark.parametrize("name", ["bluerov2_lawnmower", "bluerov2_helix"])
def test_scratch_thrusters_flies_both_rungs_through_eight_thrusters(name):
    env = rung(name).parallel_env(**V2)
    policy = load_policy("scratch_thrusters", env)
    obs, _ = env.reset(seed=1001)
    actions = policy(obs)
    assert all(a.shape == (8,) and np.all(np.abs(a) <= 1) for a in actions.values())
    ep = rollout(env, policy, seed=1001, max_steps=200)  # 10 s
    assert ep.termination_reason is None and ep.thrust.shape == (200, env.scenario.n_agents, 8)


def test_scratch_thrusters_refuses_an_env_at_another_level_or_filter():
    with pytest.raises(ValueError, match=r"action_type = 'thrusters' \(this env: 'force'\)"):
        load_policy("scratch_thrusters", rung("bluerov2_lawnmower").parallel_env(action_type="force"))
    with pytest.raises(ValueError, match="dt = 0.05"):  # the preset's own 50 Hz
        load_policy("scratch_thrusters", parallel_env("square4_bluerov2_lawnmower", action_type="thrusters"))
    with pytest.raises(ValueError, match="action_tau"):
        load_policy("scratch_thrusters", rung("bluerov2_lawnmower").parallel_env(action_tau=0.3))


def test_scratch_force_acts_at_the_force_level_of_the_paper_rung():
    env = rung("paper").parallel_env(**FORCE_ENV)
    ep = rollout(env, load_policy("scratch_force", env), seed=1001)
    assert ep.termination_reason is None
    with pytest.raises(ValueError, match=r"action_type = 'force' \(this env: 'acceleration'\)"):
        load_policy("scratch_force", rung("paper").parallel_env(**V2))  # the rung's own acceleration level


def test_golden_first_seconds_of_both_policies():
    """The shipped policies' first 5 s on a held-out start: changes in the physics, the features or the
    checkpoints show here."""
    env = rung("paper").parallel_env(**FORCE_ENV)
    ep = rollout(env, load_policy("scratch_force", env), seed=1001, max_steps=100)
    force_rms = episode_metrics(ep, t0=0.0)["formation_pos_rms"]
    env = rung("bluerov2_lawnmower").parallel_env(**V2)
    ep = rollout(env, load_policy("scratch_thrusters", env), seed=1001, max_steps=100)
    thrusters_rms = episode_metrics(ep, t0=0.0)["formation_pos_rms"]
    assert (force_rms, thrusters_rms) == pytest.approx(GOLDEN, rel=1e-6)


GOLDEN = (19.025982004324636, 0.7627810523286177)  # the shipped selected seeds, 0.10.0
