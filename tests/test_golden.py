"""Golden regression: full episodes reproduce committed numbers.

Locks what the package computes (physics, observations, rewards, conditions,
controllers) so that refactoring cannot change a result unnoticed. Each case
runs one whole episode of a reference controller and compares with
``tests/golden/golden.json``:

* metrics of the episode (formation / consensus RMS, final error, force TV,
  return): relative tolerance 1e-6;
* the observation of every agent at a few steps, and a float64 sum over every
  observation of the episode: relative tolerance 1e-6 (absolute 1e-9).

The tolerance allows a different libm or a reordered sum, nothing that a model
change could hide behind. A change that alters a number on purpose regenerates
the file (``AUV_GOLDEN_UPDATE=1 python -m pytest tests/test_golden.py``), says
so in its commit message and in CHANGELOG.md.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from agents import BioinspiredSMC, ConventionalSMC
from auv_formation_env import parallel_env, rung, termination_reason
from auv_formation_env.envs.rollout import Episode
from auv_formation_env.metrics import episode_metrics

GOLDEN = Path(__file__).parent / "golden" / "golden.json"
SAMPLE_STEPS = (0, 1, 10, 500, 1999)
METRICS = (
    "formation_pos_rms",
    "formation_pos_final",
    "formation_att_rms",
    "consensus_pos_rms",
    "consensus_att_rms",
    "force_tv",
    "moment_tv",
    "force_effort",
    "return",
)
CASES: dict[str, dict[str, Any]] = {
    "paper_bioinspired": {"scenario": "paper", "policy": "bioinspired", "seed": 0},
    "paper_smc": {"scenario": "paper", "policy": "smc", "seed": 0},
    "rough_sea_bioinspired": {"scenario": "paper_rough_sea", "policy": "bioinspired", "seed": 3},
    # the version-1 and version-2 rewards (v1's values were computed with the code before v2 existed)
    "paper_bioinspired_v1": {"scenario": "paper", "policy": "bioinspired", "seed": 0, "options": {"env_version": 1}},
    "rough_sea_bioinspired_v1": {
        "scenario": "paper_rough_sea", "policy": "bioinspired", "seed": 3, "options": {"env_version": 1},
    },
    "paper_bioinspired_v2": {"scenario": "paper", "policy": "bioinspired", "seed": 0, "options": {"env_version": 2}},
    "rung_paper_bioinspired_v2": {
        "scenario": "paper", "policy": "bioinspired", "seed": 1001,
        "options": rung("paper").env_options,
    },
}  # fmt: skip


def _run(case: dict[str, Any]) -> dict[str, Any]:
    env = parallel_env(case["scenario"], **case.get("options", {"env_version": 0}))
    policy = BioinspiredSMC(env) if case["policy"] == "bioinspired" else ConventionalSMC(env, phi=1.0)
    obs, _ = env.reset(seed=case["seed"])
    policy.reset()
    agents = list(env.possible_agents)
    samples: dict[str, list[list[float]]] = {}
    obs_sum = 0.0
    rec: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "e1", "e1_dot", "formation_error", "tau", "reward")}
    step = 0
    reason = None
    while env.agents:
        stacked = np.stack([obs[a] for a in agents]).astype(np.float64)
        obs_sum += float(stacked.sum())
        if step in SAMPLE_STEPS:
            samples[str(step)] = stacked.tolist()
        obs, rew, term, trunc, infos = env.step(policy(obs))
        rec["t"].append(infos[agents[0]]["t"])
        for k in ("e1", "e1_dot", "formation_error", "tau"):
            rec[k].append(np.stack([infos[a][k] for a in agents]))
        rec["reward"].append(np.array([rew[a] for a in agents]))
        reason = termination_reason(infos[agents[0]]["termination_code"]) or reason
        step += 1
    arr = {k: np.asarray(v) for k, v in rec.items()}
    ep = Episode(
        t=arr["t"],
        eta=np.zeros((len(arr["t"]) + 1, len(agents), 6)),
        e1=arr["e1"],
        e1_dot=arr["e1_dot"],
        formation_error=arr["formation_error"],
        tau=arr["tau"],
        reward=arr["reward"],
        dt=env.scenario.dt,
        tau_max=env.scenario.tau_max,
    )
    m = episode_metrics(ep, t0=10.0)
    return {
        "steps": step,
        "termination_reason": reason,
        "metrics": {k: float(m[k]) for k in METRICS},
        "obs_sum": obs_sum,
        "obs_samples": samples,
    }


def _load() -> dict[str, Any]:
    if not GOLDEN.exists():
        pytest.fail(f"{GOLDEN} is missing; create it with AUV_GOLDEN_UPDATE=1")
    return json.loads(GOLDEN.read_text())


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    if os.environ.get("AUV_GOLDEN_UPDATE"):
        GOLDEN.parent.mkdir(exist_ok=True)
        data = {name: _run(case) for name, case in CASES.items()}
        GOLDEN.write_text(json.dumps(data, indent=1) + "\n")
    return _load()


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden_episode(name: str, golden: dict[str, Any]) -> None:
    want = golden[name]
    got = _run(CASES[name])
    assert got["steps"] == want["steps"]
    assert got["termination_reason"] == want["termination_reason"]
    for k in METRICS:
        np.testing.assert_allclose(got["metrics"][k], want["metrics"][k], rtol=1e-6, err_msg=f"{name}: {k}")
    np.testing.assert_allclose(got["obs_sum"], want["obs_sum"], rtol=1e-6, err_msg=f"{name}: sum of observations")
    assert set(got["obs_samples"]) == set(want["obs_samples"])
    for step, o in want["obs_samples"].items():
        np.testing.assert_allclose(
            got["obs_samples"][step], o, rtol=1e-6, atol=1e-9, err_msg=f"{name}: observations at step {step}"
        )


def test_golden_detects_a_change(golden: dict[str, Any]) -> None:
    """The comparison is sensitive: a 1 % change of one vehicle's mass moves the locked numbers."""
    from auv_formation_env import Scenario

    sc = Scenario.paper()
    v = sc.vehicles[0]
    heavier = sc.replace(vehicles=(dataclasses.replace(v, mass=v.mass * 1.01),) + tuple(sc.vehicles[1:]))
    got = _run({**CASES["paper_bioinspired"], "scenario": heavier})
    want = golden["paper_bioinspired"]
    diff = abs(got["metrics"]["formation_pos_rms"] / want["metrics"]["formation_pos_rms"] - 1)
    assert diff > 1e-6
