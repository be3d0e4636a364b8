"""The reference controllers on the BlueROV2 Heavy's task splits: ``python -m studies.bluerov2_splits``.

``task_split(name, n, vehicle="bluerov2_heavy")`` draws fleets of 2 to 8 BlueROV2 Heavy vehicles
flown through their thrusters, in currents from any heading, at drawn voltages, in fresh or sea water,
with a trimmed model uncertainty (docs/benchmark.md, "BlueROV2 task splits"). This command flies both
observer SMCs of 0.16 (``bioinspired_observer_0_16``, ``smc_observer_0_16``: level hold, bounded lead,
thrust model, delay predictor) and 0.15's forms (``bioinspired_observer``, ``smc_observer``) on the
first tasks of the test and extrapolation splits, episode seed 0, each at the force level allocated to
the thrusters, and reports per task: the steady formation RMS (second half of the 60 s), the achieved
force TV, the thrust TV, the share of steps with a saturated thruster, and whether a vehicle was lost.
It sets the controllers' bar for policies learned on these splits. It writes
``docs/results/bluerov2_splits/splits.json`` and ``splits.md`` and the ``bluerov2_splits`` block of
docs/benchmark.md, printing each task as it finishes (about 3 s an episode on one core).
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from baselines.helptext import command_parser

from .reporting import median_range, write_blocks
from .study_runs import ROOT, results_options

#: the controllers: 0.16's observer forms first (the better of them is the bar), then 0.15's
POLICIES = ("bioinspired_observer_0_16", "smc_observer_0_16", "bioinspired_observer", "smc_observer")
#: tasks per split (the first n of each: task_split is prefix-stable)
TASKS = {"test": 12, "test_extrapolation": 6}
OUT = ROOT / "docs" / "results" / "bluerov2_splits"


def fly(job: tuple[str, str, int]) -> dict[str, Any]:
    """One (policy, split, task) episode's metrics (built from names: a worker process)."""
    from agents import make_policy
    from auv_formation_env import task_split
    from auv_formation_env.envs.rollout import rollout_batch
    from auv_formation_env.metrics import episode_metrics

    policy, split, k = job
    sc = task_split(split, TASKS[split], vehicle="bluerov2_heavy")[k]
    ep = rollout_batch(sc, lambda env: make_policy(policy, env), [0], **results_options())[0]
    row: dict[str, Any] = {"policy": policy, "split": split, "task": k, "name": sc.name, "n_agents": sc.n_agents,
                           "lost": ep.termination_reason}  # fmt: skip
    if ep.termination_reason is None:
        m = episode_metrics(ep, t0=sc.duration / 2)
        row |= {"rms": float(m["formation_pos_rms"]), "achieved_tv": float(m["achieved_force_tv"]),
                "thrust_tv": float(m["thrust_tv"]), "saturated": float(m["saturated_share"])}  # fmt: skip
    return row


def markdown(rows: list[dict[str, Any]]) -> str:
    """Per split and controller: the median [range] over the tasks of each metric, and the tasks lost."""
    lines = [
        "| split | controller | steady RMS [m] | achieved force TV [N/s] | thrust TV [N/s] | saturated steps | "
        "tasks lost | best RMS on |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for split in TASKS:
        here = [r for r in rows if r["split"] == split]
        for policy in POLICIES:
            mine = [r for r in here if r["policy"] == policy]
            ok = [r for r in mine if r["lost"] is None]
            best = sum(
                1 for r in ok
                if r["rms"] <= min(x.get("rms", np.inf) for x in here if x["task"] == r["task"])
            )  # fmt: skip
            cells = [median_range([r[key] for r in ok], f) for key, f in
                     (("rms", ".3f"), ("achieved_tv", ".1f"), ("thrust_tv", ".1f"), ("saturated", ".2f"))]  # fmt: skip
            lines.append(f"| {split} | `{policy}` | {' | '.join(cells)} | {len(mine) - len(ok)}/{len(mine)} | "
                         f"{best}/{len(mine)} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def run(workers: int = 2, out: Path = OUT) -> list[dict[str, Any]]:
    jobs = [(p, split, k) for split, n in TASKS.items() for k in range(n) for p in POLICIES]
    print(f"studies.bluerov2_splits: {len(jobs)} episodes on {workers} worker(s); writes {out}", flush=True)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for r in pool.map(fly, jobs):
            rows.append(r)
            what = f"lost ({r['lost']})" if r["lost"] else f"{r['rms']:.3f} m, thrust TV {r['thrust_tv']:.1f} N/s"
            print(f"  {r['name']} (N = {r['n_agents']}) {r['policy']}: {what}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "splits.json").write_text(json.dumps({"tasks": TASKS, "episode_seed": 0, "rows": rows}, indent=1) + "\n")
    text = markdown(rows)
    (out / "splits.md").write_text(text)
    write_blocks("bluerov2_splits", text)
    print(text)
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = command_parser("python -m studies.bluerov2_splits", __doc__)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    run(args.workers)


if __name__ == "__main__":
    main()
