"""Where one batched step spends its time: ``python benchmarks/profile_step.py [--envs 4096]``.

Times (median of repeats, after a warm-up, one thread) the parts of
``FormationTask.step`` on the paper scenario: the RK4 physics kernel alone,
the reference trajectory, the observation/reward evaluation (kernel and
wrapper), and the whole step, and prints each as ms per step and share.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from auv_formation_env import FormationTask, Scenario  # noqa: E402


def median_ms(fn: Callable[[int], object], repeats: int) -> float:
    fn(0)  # warm-up
    times = []
    for k in range(repeats):
        t = time.perf_counter()
        fn(k)
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=4096)
    ap.add_argument("--repeats", type=int, default=50)
    args = ap.parse_args()
    B = args.envs
    task = FormationTask(Scenario.paper(), num_envs=B, autoreset=True)
    task.reset(seeds=list(range(B)))
    acts = np.random.default_rng(0).uniform(-0.2, 0.2, (4, B, task.n_agents, 6))
    tau = acts[0] * task.tau_max
    sim = task.sim
    # scratch copies, so the timed physics does not move the task's own state
    eta, nu, eta_dot = sim.eta.copy(), sim.nu.copy(), sim.eta_dot.copy()

    def physics(_: int) -> None:
        from auv_formation_env.dynamics import rk4_step

        rk4_step(eta, nu, eta_dot, sim.t, tau, sim.params, sim.dist, sim.d_extra, sim.current, sim.dt, sim.substeps)

    parts = {
        "RK4 physics kernel (rk4_step)": physics,
        "reference trajectory": lambda _: sim.reference(),
        "observations + rewards (_evaluate)": lambda _: task._evaluate(acts[0], task._all),
        "whole step (task.step, autoreset on)": lambda k: task.step(acts[k % 4]),
    }
    res = {name: median_ms(fn, args.repeats) for name, fn in parts.items()}
    whole = res["whole step (task.step, autoreset on)"]
    print(f"paper scenario, B = {B} fleets x {task.n_agents} agents, median of {args.repeats}, one thread")
    for name, ms in res.items():
        print(f"  {name:40s} {ms:7.2f} ms  {100 * ms / whole:5.1f} %")
    print(f"  -> {B * task.n_agents / whole * 1e3:,.0f} agent-steps/s")


if __name__ == "__main__":
    main()
