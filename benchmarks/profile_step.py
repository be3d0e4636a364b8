"""Where one batched step spends its time: ``python benchmarks/profile_step.py [--envs 4096]``.

Times (median of repeats, after a warm-up, one thread) the parts of
``FormationTask.step`` on the paper scenario: the RK4 physics kernel alone,
the reference trajectory, the observation/reward evaluation (kernel and
wrapper), and the whole step, and prints each as ms per step and share; then the
RK4 kernels by vehicle on one state (the paper's; BlueROV2 Heavy with restoring
forces; with restoring forces and its 8 thrusters) and the thrust allocation,
interleaved; then the BlueROV2 thrusters step of ``bench.py`` (random actions of +-0.05) in parts: how
many fleets end per step, what resetting that many costs (a per-fleet Python loop), the allocation of
the step's commands and the physics, against the whole step.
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
        from auv_formation_env.physics.dynamics import rk4_step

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
    kernels_by_vehicle(B, args.repeats)
    thrusters_step(B, args.repeats)


def thrusters_step(B: int, repeats: int, amplitude: float = 0.05) -> None:
    """The BlueROV2 thrusters step (``bench.py``'s case: the paper's task, BlueROV2 Heavy, tau_max 130 N,
    random actions of +-``amplitude``) in parts, each timed on its own: the whole step with autoreset;
    the per-fleet reset of as many fleets as end in a step on average; the allocation of one step's
    commands; the RK4 kernel with restoring forces and thrusters; the observations and rewards. The step
    runs the last three fused in one compiled call (``kernel.step_ideal_thrusters``)."""
    from auv_formation_env import make_scenario
    from auv_formation_env.physics.dynamics import rk4_step_thrusters

    rov = make_scenario("paper", vehicles="bluerov2_heavy", tau_max=130.0, disturbance="none")
    task = FormationTask(rov, num_envs=B, autoreset=True)
    task.reset(seeds=list(range(B)))
    acts = np.random.default_rng(0).uniform(-amplitude, amplitude, (4, B, task.n_agents, 6))
    ended = []
    for k in range(100):  # how often fleets end (and are reset) under these actions
        r = task.step(acts[k % 4])
        ended.append(int(np.count_nonzero(r.terminated | r.truncated)))
    per_step = float(np.mean(ended))
    k_reset = max(1, round(per_step))
    sim = task.sim
    tau = acts[0] * task.tau_max
    eta, nu, eta_dot, t = sim.eta.copy(), sim.nu.copy(), sim.eta_dot.copy(), sim.t.copy()
    cmd = sim.allocate(tau).copy()

    def physics(_: int) -> None:
        thr = (sim.alloc, sim.thrust_decay, np.zeros((B, task.n_agents, 8)), cmd,
               np.empty((B, task.n_agents, 6)), np.empty((B, task.n_agents, 8)))  # fmt: skip
        rk4_step_thrusters(eta, nu, eta_dot, t, thr, sim.params, sim.dist, sim.d_extra, sim.current, sim.dt,
                           sim.substeps)  # fmt: skip

    parts = {
        "whole step (task.step, autoreset on)": lambda k: task.step(acts[k % 4]),
        f"reset of {k_reset} fleet(s) (task.reset)": lambda k: task.reset(env_ids=np.arange(k, k + k_reset) % B),
        "allocation of the step's commands": lambda _: sim.allocate(tau),
        "RK4 with g and thrusters": physics,
        "observations + rewards (_evaluate)": lambda _: task._evaluate(acts[0], task._all),
    }
    res = {name: median_ms(fn, repeats) for name, fn in parts.items()}
    whole = res["whole step (task.step, autoreset on)"]
    print(f"BlueROV2 thrusters, B = {B} fleets x {task.n_agents} agents, actions +-{amplitude:g}, median of {repeats}")
    print(f"  fleets ended per step: {per_step:.1f} (of {B}; 100 steps)")
    for name, ms in res.items():
        print(f"  {name:40s} {ms:7.2f} ms  {100 * ms / whole:5.1f} %")


def kernels_by_vehicle(B: int, repeats: int) -> None:
    """The RK4 kernels of the three vehicle kinds and the allocation, each call on a copy of one state
    (small random poses and rates, forces within the thrusters' reach), interleaved round by round."""
    from auv_formation_env import make_scenario
    from auv_formation_env.envs.core import FormationSim
    from auv_formation_env.physics.dynamics import rk4_step, rk4_step_restoring, rk4_step_thrusters

    rov = make_scenario("paper", vehicles="bluerov2_heavy", tau_max=130.0, disturbance="none")
    sim = FormationSim(rov, B)
    paper = np.ascontiguousarray(np.broadcast_to(FormationSim(Scenario.paper(), B).params, sim.params.shape))
    rng = np.random.default_rng(0)
    eta0, nu0 = rng.normal(0, 0.05, (B, 4, 6)), rng.normal(0, 0.05, (B, 4, 6))
    tau = rng.uniform(-2, 2, (B, 4, 6))
    cmd = sim.allocate(tau).copy()
    state = {}

    def fresh() -> tuple:
        state["x"] = (eta0.copy(), nu0.copy(), np.zeros_like(eta0), np.zeros(B))
        return state["x"]

    def plain(_: int) -> None:
        rk4_step(*state["x"], tau, paper, sim.dist, sim.d_extra, sim.current, sim.dt, sim.substeps)

    def restoring(_: int) -> None:
        rk4_step_restoring(*state["x"], tau, sim.params, sim.dist, sim.d_extra, sim.current, sim.dt, sim.substeps)

    def thrusters(_: int) -> None:
        thr = (sim.alloc, sim.thrust_decay, np.zeros((B, 4, 8)), cmd, np.empty((B, 4, 6)), np.empty((B, 4, 8)))
        rk4_step_thrusters(*state["x"], thr, sim.params, sim.dist, sim.d_extra, sim.current, sim.dt, sim.substeps)

    parts = {
        "RK4, the paper's vehicle (rk4_step)": plain,
        "RK4, BlueROV2 with g (rk4_step_restoring)": restoring,
        "RK4, BlueROV2 with g and thrusters": thrusters,
        "allocation, within the limits (allocate)": lambda _: sim.allocate(tau),
    }
    times: dict[str, list[float]] = {name: [] for name in parts}
    for _ in range(5):
        for name, fn in parts.items():
            fresh()
            times[name].append(median_ms(fn, max(repeats // 5, 3)))
    print(f"kernels by vehicle, B = {B} fleets x 4 agents, median of 5 interleaved rounds, ms per step")
    for name, ts in times.items():
        print(f"  {name:44s} {statistics.median(ts):7.2f} ms  (rounds {min(ts):.2f}-{max(ts):.2f})")


if __name__ == "__main__":
    main()
