"""Studies as batched rollouts vs one episode at a time: ``python benchmarks/studies_speed.py [--seeds 8]``.

Times, in one run on one core (numba kernels single-threaded, torch one thread):

* the robustness study's cells (policies x condition levels x seeds, the paper
  scenario): one ParallelEnv episode per seed driven through dicts (the path
  before batched rollouts) against one batched rollout per (policy, condition)
  cell (``studies.robustness``), checking that both give the same metrics;
* the main job's simulation (the paper episode with both reference controllers),
  one at a time against one batched rollout each.

Prints the wall times and their ratio. ``--policies`` / ``--conditions`` choose a subset.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from agents import action_level, make_policy  # noqa: E402
from auv_formation_env import parallel_env  # noqa: E402
from auv_formation_env.envs.rollout import rollout, rollout_batch  # noqa: E402
from auv_formation_env.metrics import episode_metrics  # noqa: E402
from auv_formation_env.scenarios.scenario import make_scenario  # noqa: E402
from studies.robustness import CONDITION_LEVELS  # noqa: E402
from studies.study_runs import RESULTS_VERSION, results_options  # noqa: E402


def _scenario(cond: str):  # noqa: ANN202
    return make_scenario("paper").replace(conditions=CONDITION_LEVELS[cond][1], init_pos_noise=1.0, init_att_noise=0.05)


def _rms(ep) -> float:  # noqa: ANN001
    return float("nan") if ep.termination_reason else episode_metrics(ep, t0=10.0)["formation_pos_rms"]


def one_at_a_time(policies: list[str], conditions: list[str], seeds: int) -> dict[tuple, float]:
    out = {}
    for c in conditions:
        for p in policies:
            env = parallel_env(_scenario(c), **results_options({"action_type": action_level(p)}))
            for s in range(seeds):
                out[(c, p, s)] = _rms(rollout(env, make_policy(p, env), seed=s))
    return out


def batched(policies: list[str], conditions: list[str], seeds: int) -> dict[tuple, float]:
    out = {}
    for c in conditions:
        for p in policies:
            eps = rollout_batch(
                _scenario(c), lambda env, p=p: make_policy(p, env), list(range(seeds)),
                **results_options({"action_type": action_level(p)}),
            )  # fmt: skip
            for s, ep in enumerate(eps):
                out[(c, p, s)] = _rms(ep)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--policies", nargs="+", default=["bioinspired", "smc", "smc_phi3", "residual"])
    ap.add_argument("--conditions", nargs="+", default=list(CONDITION_LEVELS))
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; one core used")
    batched(args.policies, ["ideal"], 1)  # compile every kernel once, outside the timings
    t = time.perf_counter()
    ref = one_at_a_time(args.policies, args.conditions, args.seeds)
    t_one = time.perf_counter() - t
    t = time.perf_counter()
    new = batched(args.policies, args.conditions, args.seeds)
    t_batch = time.perf_counter() - t
    differ = [k for k in ref if not ((np.isnan(ref[k]) and np.isnan(new[k])) or ref[k] == new[k])]
    same = not differ
    n = len(ref)
    print(f"robustness study, {len(args.policies)} policies x {len(args.conditions)} conditions x {args.seeds} seeds"
          f" = {n} episodes")  # fmt: skip
    print(f"  one episode at a time   {t_one:8.1f} s")
    print(f"  batched rollout / cell  {t_batch:8.1f} s   ({t_one / t_batch:.1f}x)   identical metrics: {same}")
    if differ:
        print(f"  differ: {differ[:5]}")
    t = time.perf_counter()
    for p in ("bioinspired", "smc"):
        env = parallel_env("paper", env_version=RESULTS_VERSION)
        rollout(env, make_policy(p, env), seed=0)
    t_main_one = time.perf_counter() - t
    t = time.perf_counter()
    for p in ("bioinspired", "smc"):
        rollout_batch("paper", lambda env, p=p: make_policy(p, env), [0], env_version=RESULTS_VERSION)
    t_main_batch = time.perf_counter() - t
    print("main job's simulation (paper episode, both controllers; compiled)")
    print(f"  one at a time           {t_main_one:8.2f} s")
    print(f"  batched rollout         {t_main_batch:8.2f} s   ({t_main_one / t_main_batch:.1f}x)")


if __name__ == "__main__":
    main()
