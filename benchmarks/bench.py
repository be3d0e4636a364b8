"""Throughput benchmark: ``python benchmarks/bench.py [--quick] [--plot PATH]``.

Prints env-steps/s and agent-steps/s (median of repeats, after a warm-up) for
the PettingZoo ParallelEnv (paper scenario, random actions), the batched task
(the core of the vector and SB3 envs) at B = 1, 64, 1024, 4096 (and with every
imperfect condition switched on at B = 1, 64, 1024), and, when
VMAS ``navigation`` (4 agents, CPU, one torch thread) and MPE2
``simple_spread_v4`` (N = 4) (the ``bench`` extra pins them; a missing peer stops the run
with a message, ``--no-peers`` skips them), with ratios measured in the same run; then the
scaling with N (ring graphs) and B, optionally plotted. Single-threaded:
numba kernels run on one core; torch is limited to one thread.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from auv_formation_env import (  # noqa: E402
    CommGraph,
    Formation,
    FormationTask,
    Scenario,
    make_scenario,
    parallel_env,
)


def timed(fn: Callable[[], int], repeats: int) -> float:
    """Median of ``repeats`` runs of fn (which returns the number of steps it made), in steps/s."""
    fn()  # warm-up (compilation, caches)
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        n = fn()
        rates.append(n / (time.perf_counter() - t))
    return statistics.median(rates)


def pettingzoo_rate(env, action_width: int, low: float, steps: int, repeats: int) -> float:  # noqa: ANN001
    """env-steps/s of a PettingZoo ParallelEnv under pre-drawn uniform random actions (reset when it ends)."""
    rng = np.random.default_rng(0)
    acts = [{a: rng.uniform(low, 1, action_width).astype(np.float32) for a in env.possible_agents} for _ in range(256)]

    def run() -> int:
        env.reset(seed=0)
        for k in range(steps):
            env.step(acts[k % 256])
            if not env.agents:
                env.reset()
        return steps

    return timed(run, repeats)


#: the env version every row steps (``--env-version``): 2, on which docs/speed.md's tables were measured and
#: which the speed targets name; the package's default is 3 (``benchmarks/step_by_version.py`` compares them)
VERSION = {"env_version": 2}


def bench_parallel_env(steps: int, repeats: int) -> float:
    return pettingzoo_rate(parallel_env("paper", **VERSION), 6, -1.0, steps, repeats)


def bench_task(sc: Scenario, B: int, steps: int, repeats: int, threads: int = 1, amplitude: float = 0.2) -> float:
    task = FormationTask(sc, num_envs=B, autoreset=True, threads=threads, **VERSION)
    task.reset(seeds=list(range(B)))
    rng = np.random.default_rng(0)
    acts = rng.uniform(-amplitude, amplitude, (4, B, sc.n_agents, 6))

    def run() -> int:
        for k in range(steps):
            task.step(acts[k % 4])
        return steps

    return timed(run, repeats)


PEERS_MISSING = (
    'benchmarks/bench.py compares with VMAS and MPE2: install them with  pip install -e ".[bench]"  '
    "(or pass --no-peers to time this package alone)"
)


def bench_vmas(B: int, steps: int, repeats: int) -> float:
    try:
        import torch
        import vmas
    except ImportError as exc:
        raise SystemExit(f"{exc}: {PEERS_MISSING}") from None
    torch.set_num_threads(1)
    env = vmas.make_env("navigation", num_envs=B, device="cpu", continuous_actions=True, n_agents=4, seed=0)
    env.reset()

    def run() -> int:
        for _ in range(steps):
            env.step([env.get_random_action(a) for a in env.agents])
        return steps

    return timed(run, repeats)


def bench_mpe2(steps: int, repeats: int) -> float:
    try:
        from mpe2 import simple_spread_v4
    except ImportError as exc:
        raise SystemExit(f"{exc}: {PEERS_MISSING}") from None
    env = simple_spread_v4.parallel_env(N=4, continuous_actions=True, max_cycles=10**9)
    return pettingzoo_rate(env, 5, 0.0, steps, repeats)


def ring_scenario(n: int) -> Scenario:
    return Scenario(graph=CommGraph.ring(n), formation=Formation.polygon(n, 8.0), name=f"ring{n}")


def thread_scaling(rep: int, scale: float) -> None:
    """The batched task at B = 4096 (paper scenario) on 1..cores numba threads (results bit-identical).

    The thread counts are measured interleaved (20-step runs, 1, 2, ..., 1, 2, ...), and the median
    of each is quoted: on a shared machine whose speed drifts, the counts then see the same drift.
    """
    import numba

    paper = Scenario.paper()
    counts = list(range(1, numba.config.NUMBA_NUM_THREADS + 1))
    tasks, acts = {}, np.random.default_rng(0).uniform(-0.2, 0.2, (4, 4096, 4, 6))
    for k in counts:
        tasks[k] = FormationTask(paper, num_envs=4096, autoreset=True, threads=k, **VERSION)
        tasks[k].reset(seeds=list(range(4096)))
        for j in range(5):  # warm-up (compilation)
            tasks[k].step(acts[j % 4])
    times: dict[int, list[float]] = {k: [] for k in counts}
    for _ in range(max(int(10 * rep * scale), 10)):
        for k in counts:
            t = time.perf_counter()
            for j in range(20):
                tasks[k].step(acts[j % 4])
            times[k].append(time.perf_counter() - t)
    print("\nthreads (batched task, paper scenario, B = 4096, interleaved runs): agent-steps/s")
    base = None
    for k in counts:
        rate = 20 * 4096 * 4 / statistics.median(times[k])
        base = base or rate
        print(f"  threads={k}: {rate:14,.0f}   ({rate / base:.2f}x)")
    # the physics kernel alone (the step's numpy parts, reference, clipping, autoreset, stay serial)
    sim, tau = tasks[1].sim, acts[0] * 300.0
    kernel: dict[int, list[float]] = {k: [] for k in counts}
    for _ in range(30):
        for k in counts:
            sim.threads = k  # the same arrays at another thread count
            t = time.perf_counter()
            sim.step(tau)
            kernel[k].append(time.perf_counter() - t)
    print("  RK4 physics kernel alone, ms per step: " + ", ".join(
        f"threads={k}: {1e3 * statistics.median(kernel[k]):.2f}" for k in counts
    ) + f"  ({statistics.median(kernel[1]) / statistics.median(kernel[counts[-1]]):.2f}x)")  # fmt: skip


def rov_scenario() -> Scenario:
    """The paper's task flown by BlueROV2 Heavy vehicles (restoring forces, 8 thrusters each), tau_max 130 N,
    no sinusoidal disturbance (its paper-scale moments tumble this vehicle)."""
    return make_scenario("paper", vehicles="bluerov2_heavy", tau_max=130.0, disturbance="none")


def thruster_ratio(rep: int, scale: float) -> None:
    """The batched task at B = 4096 with the paper's ideal vehicle and with BlueROV2 Heavy vehicles
    (restoring forces, 8 thrusters each), interleaved ``2 rep`` times so that a shared machine's load
    falls on both alike, for random actions of three sizes (the same draws for both vehicles); the
    median ratio and its range for each."""
    paper = Scenario.paper()
    rov = rov_scenario()
    steps = max(int(100 * scale), 20)
    print(f"\nthrusters (B = 4096, interleaved {2 * rep} times): BlueROV2 thrusters / ideal vehicle")
    for amplitude in (0.0, 0.01, 0.05):
        ratios = []
        for _ in range(2 * rep):
            ideal = bench_task(paper, 4096, steps, 1, amplitude=amplitude)
            thr = bench_task(rov, 4096, steps, 1, amplitude=amplitude)
            ratios.append(thr / ideal)
        print(
            f"  actions uniform in +-{amplitude:g}: {statistics.median(ratios):.2f} "
            f"(range {min(ratios):.2f}-{max(ratios):.2f})"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    ap.add_argument("--plot", default=None, help="write the scaling plot here")
    ap.add_argument("--no-peers", action="store_true", help="skip VMAS and MPE2 (the bench extra)")
    ap.add_argument("--threads-only", action="store_true", help="only the thread scaling at B = 4096")
    ap.add_argument("--thrusters-only", action="store_true", help="only the thrusters / ideal ratio at B = 4096")
    ap.add_argument("--env-version", type=int, default=2, help="the env version the rows step (default 2)")
    args = ap.parse_args()
    VERSION["env_version"] = args.env_version
    rep = 3 if args.quick else 5
    scale = 0.25 if args.quick else 1.0
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, one thread"
    )
    print(f"{'simulator':42s} {'B':>5s} {'env-steps/s':>14s} {'agent-steps/s':>15s}")
    rows: dict[str, tuple[int, float, float]] = {}

    def row(name: str, B: int, sps: float, n_agents: int = 4) -> None:
        rows[f"{name}@{B}"] = (B, sps * B, sps * B * n_agents)
        print(f"{name:42s} {B:5d} {sps * B:14,.0f} {sps * B * n_agents:15,.0f}")

    if args.threads_only:
        thread_scaling(rep, scale)
        return
    if args.thrusters_only:
        thruster_ratio(rep, scale)
        return
    if not args.no_peers:  # before minutes of timing: a missing peer stops the run here, loudly
        import importlib.util

        missing = [m for m in ("vmas", "mpe2", "torch") if importlib.util.find_spec(m) is None]
        if missing:
            raise SystemExit(f"not installed: {', '.join(missing)}. {PEERS_MISSING}")
    row("auv ParallelEnv (PettingZoo)", 1, bench_parallel_env(int(4000 * scale), rep))
    paper = Scenario.paper()
    for B, steps in ((1, 4000), (64, 2000), (1024, 300), (4096, 100)):
        row("auv batched task", B, bench_task(paper, B, max(int(steps * scale), 20), rep))
    # the paper's task flown by BlueROV2 Heavy vehicles: restoring forces, 8 thrusters each (allocation
    # and lag), tau_max 130 N; actions within what the thrusters give (+-6.5 N, N m) and beyond it (+-65)
    rov = rov_scenario()
    for B, steps in ((1, 4000), (1024, 300), (4096, 100)):
        row("auv batched, BlueROV2 thrusters", B, bench_task(rov, B, max(int(steps * scale), 20), rep, amplitude=0.05))
    for B, steps in ((1024, 300), (4096, 100)):
        row(
            "auv batched, BlueROV2 thrusters saturated",
            B,
            bench_task(rov, B, max(int(steps * scale), 20), rep, amplitude=0.5),
        )
    for ours in ("auv batched, BlueROV2 thrusters@4096", "auv batched, BlueROV2 thrusters saturated@4096"):
        print(
            f"  {ours} / auv batched task@4096: {rows[ours][2] / rows['auv batched task@4096'][2]:.2f} of the ideal vehicle's rate"
        )
    rough = make_scenario("paper_rough_sea")  # the paper under every imperfect condition
    for B, steps in ((1, 2000), (64, 400), (1024, 40)):
        row("auv batched, every condition on", B, bench_task(rough, B, max(int(steps * scale), 20), rep))
    if not args.no_peers:
        row("mpe2 simple_spread_v4 N=4 (PettingZoo)", 1, bench_mpe2(int(4000 * scale), rep))
        for B, steps in ((1, 1000), (1024, 100), (4096, 40)):
            row("vmas navigation 4 agents (cpu, 1 thread)", B, bench_vmas(B, max(int(steps * scale), 10), rep))
        print("\nratios (same run):")
        for ours, peer in (
            ("auv ParallelEnv (PettingZoo)@1", "mpe2 simple_spread_v4 N=4 (PettingZoo)@1"),
            ("auv batched task@1", "vmas navigation 4 agents (cpu, 1 thread)@1"),
            ("auv batched task@1024", "vmas navigation 4 agents (cpu, 1 thread)@1024"),
            ("auv batched task@4096", "vmas navigation 4 agents (cpu, 1 thread)@4096"),
        ):
            if ours in rows and peer in rows:
                print(f"  {ours} / {peer}: {rows[ours][2] / rows[peer][2]:.1f}x agent-steps/s")
    thread_scaling(rep, scale)
    print("\nscaling (ring graphs, batched task): agent-steps/s")
    Ns, Bs = (4, 16, 64), (1, 64, 1024)
    grid = np.zeros((len(Ns), len(Bs)))
    for i, n in enumerate(Ns):
        sc = ring_scenario(n)
        for j, B in enumerate(Bs):
            steps = max(int(scale * 200_000 / (n * B) + 10), 10)
            grid[i, j] = bench_task(sc, B, steps, rep) * B * n
            print(f"  N={n:3d} B={B:5d}: {grid[i, j]:14,.0f}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for i, n in enumerate(Ns):
            ax.loglog(Bs, grid[i], "o-", label=f"N = {n} (ring)")
        ax.set_xlabel("batch size B (fleets)")
        ax.set_ylabel("agent-steps / s (one core)")
        ax.grid(alpha=0.3, which="both")
        ax.legend()
        ax.set_title("Batched task throughput")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"plot written to {args.plot}")


if __name__ == "__main__":
    main()
