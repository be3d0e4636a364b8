"""The reference controllers on the BlueROV2 Heavy's task splits: ``python -m studies.bluerov2_splits``.

``task_split(name, n, vehicle="bluerov2_heavy")`` draws fleets of 2 to 8 BlueROV2 Heavy vehicles
flown through their thrusters, in currents from any heading, at drawn voltages, in fresh or sea water,
with a trimmed model uncertainty (docs/benchmark.md, "BlueROV2 task splits"). This command flies both
observer SMCs of 0.16 (``bioinspired_observer_0_16``, ``smc_observer_0_16``: level hold, bounded lead,
thrust model, delay predictor) and 0.15's forms (``bioinspired_observer``, ``smc_observer``) on the
first tasks of the test and extrapolation splits, episode seed 0, each at the force level allocated to
the thrusters, and reports per task: the steady formation RMS (second half of the 60 s), the achieved
force TV, the thrust TV, the share of steps with a saturated thruster, and whether a vehicle was lost.
It sets the controllers' bar for policies learned on these splits, and scores the learned row
``residual_thrusters`` beside them: every trained seed of ``baselines/checkpoints/residual_thrusters``
on the same tasks (the shipped seed, ``selected.json``, is the median of the seeds' validation scores,
written here; no test task is used for it). Each row's steady RMS is also given as an IQM over its
(seed, task) episodes with a 95 % bootstrap interval. It writes ``docs/results/bluerov2_splits/splits.json``
and ``splits.md`` and the ``bluerov2_splits`` block of docs/benchmark.md, printing each task as it
finishes (about 3 s an episode on one core).
"""

from __future__ import annotations

import json
import os
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from baselines.helptext import command_parser

from .protocol import episode_row
from .reporting import median_range, write_blocks
from .stats import iqm_ci
from .study_runs import ROOT, read_meta, results_options

#: the controllers: 0.16's observer forms first (the better of them is the bar), then 0.15's
POLICIES = ("bioinspired_observer_0_16", "smc_observer_0_16", "bioinspired_observer", "smc_observer")
#: tasks per split (the first n of each: task_split is prefix-stable)
TASKS = {"test": 12, "test_extrapolation": 6}
OUT = ROOT / "docs" / "results" / "bluerov2_splits"
#: the learned row: a hybrid on bioinspired_observer_0_16 (baselines/configs/residual_thrusters.toml)
LEARNED = "residual_thrusters"
CHECKPOINTS = ROOT / "baselines" / "checkpoints" / LEARNED


def seeds() -> list[int]:
    """The learned row's trained seeds (a finished run: its meta.json says done)."""
    return sorted(int(p.name[5:]) for p in CHECKPOINTS.glob("seed_*") if read_meta(p).get("status") == "done")


def write_selected() -> str | None:
    """``selected.json``: the seed with the median validation score (each run's own, on the BlueROV2
    validation split), never the best; the folder name, or None without a trained seed."""
    scores = {s: float(read_meta(CHECKPOINTS / f"seed_{s}")["best_eval_score"]) for s in seeds()}
    if not scores:
        return None
    order = sorted(scores, key=lambda s: (scores[s], s))
    chosen = f"seed_{order[(len(order) - 1) // 2]}"
    rule = ("median smoothness-aware validation score (geometric mean over the 8 BlueROV2 validation tasks of "
            "steady RMS / bioinspired_observer_0_16's, times the force and moment TV beyond twice its TV) among "
            "the seeds; no test task or held-out episode is used")  # fmt: skip
    body = {"seed_folder": chosen, "rule": rule, "validation_scores": {f"seed_{k}": v for k, v in scores.items()}}
    (CHECKPOINTS / "selected.json").write_text(json.dumps(body, indent=2) + "\n")
    return chosen


def fly(job: tuple[str, str, int]) -> dict[str, Any]:
    """One (policy, split, task) episode's metrics (built from names: a worker process). ``policy`` is a
    reference controller's name or ``residual_thrusters/seed_k``, flown in its recorded env."""
    from agents import make_policy
    from agents.registry import policy_env_options
    from auv_formation_env import task_split
    from auv_formation_env.envs.rollout import rollout_batch
    from auv_formation_env.metrics import episode_metrics

    policy, split, k = job
    sc = task_split(split, TASKS[split], vehicle="bluerov2_heavy")[k]
    name = str(CHECKPOINTS.parent / policy) if policy.startswith(LEARNED) else policy
    options = results_options(policy_env_options(name)) if policy.startswith(LEARNED) else results_options()
    ep = rollout_batch(sc, lambda env: make_policy(name, env), [0], **options)[0]
    row: dict[str, Any] = {"policy": policy, "split": split, "task": k, "name": sc.name, "n_agents": sc.n_agents,
                           "lost": ep.termination_reason}  # fmt: skip
    if ep.termination_reason is None:  # the benchmark's metrics (steady window: the second half), and the thrusters'
        m = episode_metrics(ep, t0=sc.duration / 2)
        row |= {key: episode_row(ep, sc.duration)[key] for key in ("rms", "moment_tv", "action_hf")}
        row |= {"achieved_tv": float(m["achieved_force_tv"]), "thrust_tv": float(m["thrust_tv"]),
                "saturated": float(m["saturated_share"])}  # fmt: skip
    return row


def _row_names(rows: list[dict[str, Any]]) -> list[str]:
    learned = sorted({r["policy"].split("/")[0] for r in rows if r["policy"].startswith(LEARNED)})
    return [*POLICIES, *learned]


def _best_counts(here: list[dict[str, Any]], shipped: str | None) -> dict[str, int]:
    """Per row: the tasks of one split on which it (a learned row: its ``shipped`` seed) had the lowest
    steady RMS among every row's episode there (ties count for each)."""
    contenders = [r for r in here if "/" not in r["policy"] or r["policy"] == f"{LEARNED}/{shipped}"]
    lowest: dict[int, float] = {}
    for r in contenders:
        lowest[r["task"]] = min(lowest.get(r["task"], np.inf), r.get("rms", np.inf))
    counts = Counter(r["policy"].split("/")[0] for r in contenders if r.get("rms", np.inf) <= lowest[r["task"]])
    return dict(counts)


def markdown(rows: list[dict[str, Any]], shipped: str | None = None) -> str:
    """Per split and row: the IQM of the steady RMS over its (seed, task) episodes with a 95 % bootstrap
    interval, the median [range] of each metric over them, the episodes lost, and on how many tasks the
    row (a learned row: its ``shipped`` seed's episode) was the most accurate of the controllers and it."""
    lines = [
        "| split | row | seeds | steady RMS [m], IQM (95 % CI) | steady RMS [m] | achieved force TV [N/s] | "
        "moment TV [N m/s] | thrust TV [N/s] | raw action > 2 Hz | saturated steps | episodes lost | best RMS on |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for split, n_tasks in TASKS.items():
        here = [r for r in rows if r["split"] == split]
        best = _best_counts(here, shipped)
        for policy in _row_names(rows):
            mine = [r for r in here if r["policy"].split("/")[0] == policy]
            ok = [r for r in mine if r["lost"] is None]
            rms = [r.get("rms", np.inf) for r in mine]
            mean, lo, hi = iqm_ci(np.array(rms), 2000) if np.all(np.isfinite(rms)) else (np.inf,) * 3
            cells = [median_range([r[key] for r in ok], f) for key, f in
                     (("rms", ".3f"), ("achieved_tv", ".1f"), ("moment_tv", ".2f"), ("thrust_tv", ".1f"),
                      ("action_hf", ".2f"), ("saturated", ".2f"))]  # fmt: skip
            n_seeds = len({r["policy"] for r in mine})
            label = f"`{policy}` (hybrid, shipped {shipped})" if policy == LEARNED else f"`{policy}`"
            lines.append(f"| {split} | {label} | {n_seeds} | {mean:.3f} ({lo:.3f}-{hi:.3f}) | {' | '.join(cells)} | "
                         f"{len(mine) - len(ok)}/{len(mine)} | {best.get(policy, 0)}/{n_tasks} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def run(workers: int = 2, out: Path = OUT) -> list[dict[str, Any]]:
    shipped = write_selected()
    learned = [f"{LEARNED}/seed_{s}" for s in seeds()]
    jobs = [(p, split, k) for split, n in TASKS.items() for k in range(n) for p in (*POLICIES, *learned)]
    print(f"studies.bluerov2_splits: {len(jobs)} episodes on {workers} worker(s); writes {out}", flush=True)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for r in pool.map(fly, jobs):
            rows.append(r)
            what = f"lost ({r['lost']})" if r["lost"] else f"{r['rms']:.3f} m, thrust TV {r['thrust_tv']:.1f} N/s"
            print(f"  {r['name']} (N = {r['n_agents']}) {r['policy']}: {what}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    data = {"tasks": TASKS, "episode_seed": 0, "shipped": shipped, "rows": rows}
    (out / "splits.json").write_text(json.dumps(data, indent=1) + "\n")
    text = markdown(rows, shipped)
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
