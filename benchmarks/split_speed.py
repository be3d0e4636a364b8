"""How long the benchmark's task splits take to draw: ``python benchmarks/split_speed.py [--n 1000 10000]``.

Prints the median wall time of ``task_split("train", n)`` over ``--rounds`` draws for each ``n`` (one
warm-up draw first), and scenarios per second. Every scenario is built and checked once (its vehicles,
graph, formation and reference validated as any user's scenario is).
"""

from __future__ import annotations

import argparse
import statistics
import time

from auv_formation_env import task_split


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    task_split("train", 5)
    for n in args.n:
        walls = []
        for _ in range(args.rounds):
            start = time.perf_counter()
            task_split("train", n)
            walls.append(time.perf_counter() - start)
        wall = statistics.median(walls)
        print(f"task_split('train', {n}): {wall:.2f} s median of {args.rounds} ({n / wall:,.0f} scenarios/s)")


if __name__ == "__main__":
    main()
