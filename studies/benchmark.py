"""The benchmark protocol: ``python -m studies.benchmark train``, then ``run``, then ``report``
(and ``python -m studies.score`` for a policy of your own, :mod:`studies.score`). The rows and the
metrics are :mod:`studies.protocol`'s, the aggregation :mod:`studies.leaderboard`'s.

Every learned method and both reference controllers are judged on the same tasks
(:func:`auv_formation_env.task_split`): trained on ``"train"``, checkpoints selected on ``"validation"``
only, reported on ``"test"`` (the training distribution, other draws) and ``"test_extrapolation"``
(ranges outside the training ranges). docs/benchmark.md describes the protocol and shows the results.

* ``train`` trains every (method, seed) of :data:`METHODS` not yet done, two at a time (one torch and one
  numba thread each), resumably: a run whose ``meta.json`` says ``done`` is skipped.
* ``run`` rolls out every row on every task of the validation and both test splits (one episode each,
  episode seed 0) and writes ``docs/results/benchmark/episodes.json``; it also writes each method's
  ``selected.json``: the seed that is median on validation (never the best, never chosen on a test split).
* ``report`` aggregates: per row and split, the IQM over (seed, task) of each metric with a 95 %
  bootstrap interval that resamples seeds and tasks, survival, and P(the method's RMS is below the
  controller's on the same task). It writes ``leaderboard.md`` / ``.json``, the Pareto figure (RMS
  against force TV: the paper's chattering map with the learned methods on it) and the learning curves.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from baselines.helptext import command_parser

from . import protocol
from .leaderboard import (  # noqa: F401  (the report's API, by its earlier home)
    BUDGETS,
    HEADLINE,
    _p_boot,
    budget_table,
    curves_figure,
    hypervolume,
    markdown,
    pareto_figure,
    pareto_front,
    summarise,
)
from .protocol import (  # noqa: F401  (the protocol's names, by their earlier home)
    COMPARED,
    CONTROLLERS,
    HF_CUT,
    METHODS,
    METRICS,
    REPORTED,
    RESULTS,
    ROLLED,
    SCORE_REFERENCE,
    SEEDS,
    SPLIT_SIZES,
    STEADY_FROM,
    ControllerRow,
    Method,
    _evaluate,
    _ready,
    controller,
    controller_label,
    episode_row,
    fingerprint,
    label,
)
from .study_runs import read_meta, run_queue, train_run


# ---------------------------------------------------------------------------------------------------- train
def train(
    methods: list[str], seeds: list[int], workers: int, quiet: bool = False, ray_address: str | None = None
) -> int:
    """Every (method, seed) not yet done, seed by seed (every method's seed 0 first), ``workers`` at a time,
    or each as a Ray task with ``ray_address`` ("local", or a cluster's address)."""

    def run(job: tuple[str, int]) -> int:
        m = METHODS[job[0]]
        extra = ["--seed", str(job[1]), "--steps", str(m.steps)]
        for o in m.overrides:
            extra += ["--set", o]
        return train_run(m.config, m.run_dir(job[1]), extra, f"{job[0]}/seed_{job[1]}", quiet)[0]

    bad = [m for m in methods if not METHODS[m].trained_here]
    if bad:
        raise SystemExit(f"studies.benchmark train: {bad} are earlier releases' checkpoints, not trained here")
    jobs = [(m, s) for s in seeds for m in methods]  # seed-major: every method's first seed comes first
    return run_queue(jobs, lambda j: METHODS[j[0]].run_dir(j[1]), run, workers, quiet, ray_address)


def run(methods: list[str], out: Path, workers: int, fresh: bool = False) -> dict[str, Any]:
    """Every row on every task of the reported splits, into ``episodes.json`` (kept between calls: only what
    is missing or whose checkpoint changed is rolled out, unless ``fresh``), and each trained method's
    ``selected.json``."""
    path = out / "episodes.json"
    data: dict[str, Any] = {"splits": SPLIT_SIZES, "rows": {}}
    if path.is_file() and not fresh:
        data = json.loads(path.read_text())
        if data.get("splits") != SPLIT_SIZES:  # other task counts: nothing carries over
            data = {"splits": SPLIT_SIZES, "rows": {}}
    units = [(c, None) for c in CONTROLLERS]
    units += [(m, s) for m in methods for s in METHODS[m].seeds if _ready(m, s)]
    jobs: list[tuple[str, int | None, str, int]] = []
    for row, seed in units:
        key = "controller" if seed is None else str(seed)
        entry = data["rows"].setdefault(row, {"seeds": [], "splits": {}, "fingerprints": {}})
        fp = fingerprint(row, seed)
        have = all(METRICS[-1] in entry["splits"].get(split, {}).get(key, {}).get(str(k), {})
                   for split in ROLLED for k in range(SPLIT_SIZES[split]))  # fmt: skip
        if have and entry["fingerprints"].get(key) == fp:
            continue
        entry["fingerprints"][key] = fp
        for split in ROLLED:
            entry["splits"].setdefault(split, {})[key] = {}
            jobs += [(row, seed, split, k) for k in range(SPLIT_SIZES[split])]
    print(f"{len(jobs)} episodes to roll out", flush=True)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    results = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, r in enumerate(pool.map(_evaluate, jobs, chunksize=4)):
            results.append(r)
            if (i + 1) % 100 == 0 or i + 1 == len(jobs):
                print(f"  {i + 1} / {len(jobs)} episodes", flush=True)
    for row, seed, split, k, metrics in results:
        entry = data["rows"][row]
        key = "controller" if seed is None else str(seed)
        if key not in entry["seeds"]:
            entry["seeds"].append(key)
        entry["splits"][split][key][str(k)] = metrics
    for row, entry in data["rows"].items():
        entry["seeds"] = sorted(entry["seeds"], key=lambda k: (k != "controller", k))
        if row in METHODS:
            entry["training"] = training_record(row)
            if METHODS[row].selected_on_splits:  # (earlier releases' rows and rung policies keep their own)
                write_selected(row, data)
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, default=float) + "\n")
    return data


def training_record(method: str) -> dict[str, Any]:
    """What each seed's run was: budget, wall time, speed, its validation score and when it was selected."""
    rec = {}
    for s in METHODS[method].seeds:
        meta = read_meta(METHODS[method].run_dir(s))
        if meta:
            rec[str(s)] = {
                k: meta.get(k)
                for k in ("agent_steps", "wall_s", "agent_steps_per_s", "best_eval_score", "best_eval_agent_steps")
            }
    return rec


def validation_score(data: dict[str, Any], row: str, key: str) -> float:
    """The smoothness-aware score (:func:`auv_formation_env.metrics.budget_score`) of one row's seed (or
    controller) on the validation episodes of ``data``, against :data:`SCORE_REFERENCE`'s."""
    from auv_formation_env.metrics import budget_score

    def cols(r: str, k: str) -> list[list[float]]:
        eps = data["rows"][r]["splits"]["validation"][k]
        return [[eps[str(i)][m] for i in range(SPLIT_SIZES["validation"])] for m in ("rms", "tv", "moment_tv")]

    return budget_score(*cols(row, key), *cols(SCORE_REFERENCE, "controller"))


def write_selected(method: str, data: dict[str, Any] | None = None) -> None:
    """``selected.json``: the seed whose smoothness-aware validation score (on ``data``'s validation
    episodes) is the median, never the best; no test task or held-out episode is used. A method without
    validation episodes here (a policy for other vehicles, scored by studies.inputs) takes each seed's
    own training-time validation score from its meta.json."""
    entry = (data or {}).get("rows", {}).get(method, {})
    scores = {
        int(k): validation_score(data, method, k)  # type: ignore[arg-type]
        for k in entry.get("seeds", [])
        if k != "controller" and k in entry["splits"].get("validation", {})
    }
    score = (
        "smoothness-aware validation score (geometric mean over the 8 validation tasks of steady RMS / the "
        "paper-gain bioinspired SMC's, times the force and moment TV beyond twice its TV)"
    )
    if not scores:
        score = ""  # (each seed's own, below)
        scores = {
            s: read_meta(METHODS[method].run_dir(s)).get("best_eval_score", np.inf)
            for s in SEEDS
            if (METHODS[method].run_dir(s) / "actor.json").is_file()
        }
    if not scores:
        return
    order = sorted(scores, key=lambda s: (scores[s], s))
    median = order[(len(order) - 1) // 2]
    score = score or f"validation score ({read_meta(METHODS[method].run_dir(median)).get('eval', '')})"
    rule = f"median {score} among the seeds; no test task or held-out episode is used"
    folder = protocol.CHECKPOINTS / METHODS[method].folder
    (folder / "selected.json").write_text(
        json.dumps(
            {
                "seed_folder": f"seed_{median}",
                "rule": rule,
                "validation_scores": {f"seed_{s}": scores[s] for s in sorted(scores)},
            },
            indent=2,
        )
        + "\n"
    )


def report(out: Path, reps: int = 2000, quiet: bool = False) -> dict[str, Any]:
    """Aggregate ``out/episodes.json``: writes leaderboard.json / .md, front.md, pareto.png and curves.png
    there, and rewrites the results blocks of README.md and docs/benchmark.md. The bootstrap takes a few
    minutes at 2000 resamples; each stage prints a line (unless ``quiet``)."""

    def say(msg: str) -> None:
        if not quiet:
            print(f"report: {msg}", flush=True)

    data = json.loads((out / "episodes.json").read_text())
    say(f"bootstrapping {reps} resamples per row and split (the slow part: a few minutes) ...")
    summary = summarise(data, reps)
    say(f"writing {out}/leaderboard.json, leaderboard.md, pareto.png, curves.png, front.md ...")
    (out / "leaderboard.json").write_text(json.dumps(summary, indent=1, default=float) + "\n")
    text = markdown(summary, data)
    (out / "leaderboard.md").write_text(text + "\n" + markdown(summary, data, HEADLINE))  # (both blocks' source)
    pareto_figure(summary, out / "pareto.png")
    curves_figure(out / "curves.png")
    from .reporting import write_blocks

    front = budget_table(summary)
    (out / "front.md").write_text(front + "\n")
    write_blocks("benchmark_table", text)
    write_blocks("benchmark_headline", markdown(summary, data, HEADLINE))
    write_blocks("benchmark_front", front)
    say("rewrote the results blocks of README.md and docs/benchmark.md")
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.benchmark", __doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train every (method, seed) that is not done yet")
    trainable = [m for m, v in METHODS.items() if v.trained_here]
    t.add_argument("--methods", nargs="+", default=trainable, choices=trainable)
    t.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    t.add_argument("--workers", type=int, default=2, help="runs at a time (one core each)")
    t.add_argument(
        "--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
        help="each run as a Ray task: on the cluster at ADDRESS (the repository at the same path on every node), "
        "or on a local Ray instance of --workers CPUs (no ADDRESS)",
    )  # fmt: skip
    r = sub.add_parser("run", help="roll out every row on the validation and test splits")
    on_splits = [m for m, v in METHODS.items() if v.on_splits]
    r.add_argument("--methods", nargs="+", default=on_splits, choices=on_splits)
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--out", type=Path, default=RESULTS)
    r.add_argument("--fresh", action="store_true", help="roll everything out again (default: only what changed)")
    p = sub.add_parser(
        "report",
        help="aggregate episodes.json into the leaderboard and figures (a few minutes); writes leaderboard.md/.json, "
        "front.md, pareto.png, curves.png and rewrites the results blocks of README.md and docs/benchmark.md",
    )
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    args = ap.parse_args(argv)
    if args.cmd == "train":
        return train(args.methods, args.seeds, args.workers, ray_address=args.ray)
    if args.cmd == "run":
        run(args.methods, args.out, args.workers, args.fresh)
        return 0
    report(args.out, args.reps)
    print((args.out / "leaderboard.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
