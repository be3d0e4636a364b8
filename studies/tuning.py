"""Tune both reference controllers on the validation split under the benchmark's smoothness budget:
``python -m studies.tuning``.

Every candidate of :data:`GRID` flies the 8 validation tasks (``task_split("validation", 8)``, episode
seed 0, 40 s at its own 100 Hz force level), and is scored with the benchmark's score
(:func:`auv_formation_env.metrics.budget_score`): the geometric mean over tasks of its steady RMS over
the paper-gain bioinspired SMC's, multiplied by how far its force or moment TV exceeds twice that
controller's TV on the task. The lowest score of each law is its tuned gains. No test task is used.

It writes ``docs/results/benchmark/tuning.json`` (every candidate's per-task metrics and score) and
``tuning.md`` (the table), and prints the table; :data:`agents.smc.TUNED` holds the chosen gains, and
``tests/test_tuning.py`` checks that they are this command's choice. About 5 minutes on two cores.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from .protocol import RESULTS, SPLIT_SIZES, episode_row
from .study_runs import results_options

_CONVENTIONAL = {"k1": (5.0, 10.0, 20.0), "beta0": (10.0, 30.0, 100.0), "phi": (3.0, 10.0, 30.0)}
_BIOINSPIRED = {"k1": (5.0, 10.0, 20.0, 30.0), "beta0": (10.0, 30.0, 60.0)}
#: the searched gains, per law and variant; the bioinspired law keeps its published shunting constants
#: (A = 100, B = D = 30). The ``_scheduled`` variants scale each vehicle's feedback by
#: min(1, degree_limit / (2 degree + pinning)) (the controllers' ``degree_limit``): the same grids, with
#: the schedule that keeps a hub's loop gain where a small fleet's is.
GRID: dict[str, dict[str, tuple[float, ...]]] = {
    "conventional": _CONVENTIONAL,
    "bioinspired": _BIOINSPIRED,
    "conventional_scheduled": _CONVENTIONAL | {"degree_limit": (6.0,)},
    "bioinspired_scheduled": _BIOINSPIRED | {"degree_limit": (6.0,)},
}
SPLIT = "validation"
#: the reference every candidate's score is relative to, and whose TV sets the budget
REFERENCE = ("bioinspired", {})


def candidates(law: str) -> list[dict[str, float]]:
    """Every gain set of ``law``'s grid, in grid order."""
    keys = list(GRID[law])
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*GRID[law].values())]


def build(law: str, gains: dict[str, float], env: Any) -> Any:
    """The controller of ``law`` (or a variant of it, ``law_scheduled``) with ``gains`` (the others the
    class's defaults) on ``env``."""
    from agents.smc import controller

    return controller(law.split("_")[0], env, gains)


def _episode(job: tuple[str, tuple[tuple[str, float], ...], int]) -> dict[str, float]:
    """One (law, gains, validation task) episode's benchmark metrics (built from names: a worker process)."""
    from auv_formation_env import parallel_env, task_split
    from auv_formation_env.envs.rollout import rollout

    law, gains, k = job
    scenario = task_split(SPLIT, SPLIT_SIZES[SPLIT])[k]
    env = parallel_env(scenario, **results_options())
    return episode_row(rollout(env, build(law, dict(gains), env), seed=0), scenario.duration)


def score(rows: list[dict[str, float]], ref: list[dict[str, float]]) -> float:
    """The benchmark's budget score of a candidate's per-task rows against the reference's."""
    from auv_formation_env.metrics import budget_score

    def col(rs: list[dict[str, float]], key: str) -> list[float]:
        return [r[key] for r in rs]

    return budget_score(
        col(rows, "rms"),
        col(rows, "tv"),
        col(rows, "moment_tv"),
        col(ref, "rms"),
        col(ref, "tv"),
        col(ref, "moment_tv"),
    )


def tune(workers: int = 2, out: Path = RESULTS, fresh: bool = False) -> dict[str, Any]:
    """Fly every candidate on the validation tasks, score them, write tuning.json / .md; the result. A law
    already in ``out``'s tuning.json with the same candidates is kept (unless ``fresh``)."""
    n = SPLIT_SIZES[SPLIT]
    path = out / "tuning.json"
    old = json.loads(path.read_text()) if path.is_file() and not fresh else {"laws": {}}
    keep = {
        law for law, entry in old["laws"].items()
        if law in GRID and [c["gains"] for c in entry["candidates"]] == candidates(law)
    }  # fmt: skip
    units = [REFERENCE] + [(law, g) for law in GRID if law not in keep for g in candidates(law)]
    jobs = [(law, tuple(sorted(g.items())), k) for law, g in units for k in range(n)]
    print(f"studies.tuning: {len(units)} gain sets x {n} validation tasks = {len(jobs)} episodes "
          f"on {workers} worker(s); writes {out / 'tuning.json'} and tuning.md", flush=True)  # fmt: skip
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows: list[dict[str, float]] = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, r in enumerate(pool.map(_episode, jobs, chunksize=2)):
            rows.append(r)
            if (i + 1) % 40 == 0 or i + 1 == len(jobs):
                print(f"  {i + 1} / {len(jobs)} episodes", flush=True)
    per_unit = [rows[i * n : (i + 1) * n] for i in range(len(units))]
    ref = per_unit[0]
    result: dict[str, Any] = {"split": SPLIT, "tasks": n, "reference": {"law": REFERENCE[0], "gains": "the paper's"},
                              "budget": "force and moment TV within 2x the reference's on each task", "laws": {}}  # fmt: skip
    result["reference"]["episodes"] = ref
    for law in GRID:
        if law in keep:
            result["laws"][law] = old["laws"][law]
            continue
        entries = []
        for (lw, g), rs in zip(units[1:], per_unit[1:], strict=True):
            if lw == law:
                entries.append({"gains": g, "score": score(rs, ref), "episodes": rs})
        result["laws"][law] = {"candidates": entries}
    return write(choose(result), out)


def choose(result: dict[str, Any]) -> dict[str, Any]:
    """Each law's lowest score. A tie (within 1e-6 of it, relative: inside the boundary layer the
    conventional law is linear with gain beta0 / phi, so gain sets of one ratio fly alike while no error
    leaves it) goes to the wider boundary layer, which switches less when one does, then to the smaller
    gains."""
    for entry in result["laws"].values():
        low = min(e["score"] for e in entry["candidates"])
        tied = [e for e in entry["candidates"] if e["score"] <= low * (1 + 1e-6)]
        best = min(tied, key=lambda e: (-e["gains"].get("phi", 0.0), list(e["gains"].values())))
        entry["chosen"], entry["score"] = best["gains"], best["score"]
    return result


def write(result: dict[str, Any], out: Path) -> dict[str, Any]:
    """tuning.json and tuning.md in ``out``, and the table into the pages with a ``tuning`` block."""
    from .reporting import write_blocks

    out.mkdir(parents=True, exist_ok=True)
    (out / "tuning.json").write_text(json.dumps(result, indent=1, default=float) + "\n")
    (out / "tuning.md").write_text(markdown(result))
    if out == RESULTS:
        write_blocks("tuning", markdown(result))
    return result


def _iqm(values: list[float]) -> float:
    from .stats import iqm

    return float(iqm(np.asarray(values, dtype=float)))


def markdown(result: dict[str, Any]) -> str:
    """Every candidate: its score, its IQM RMS and TVs over the validation tasks, tasks within budget."""
    ref = result["reference"]["episodes"]
    lines = [
        f"Tuning on the {result['split']} split ({result['tasks']} tasks, episode seed 0; `python -m studies.tuning`). "
        "Score: geometric mean over tasks of RMS / the paper-gain bioinspired SMC's, times the excess of force "
        "and moment TV over 2x its TV on the task (1 = that controller; lower is better).",
        "",
        "| law | gains | score | RMS [m], IQM | force TV [N/s], IQM | moment TV [N m/s], IQM | tasks within budget | chosen |",
        "|---|---|---|---|---|---|---|---|",
    ]
    from agents.smc import gains_text

    for law, entry in result["laws"].items():
        for c in sorted(entry["candidates"], key=lambda e: e["score"]):
            eps = c["episodes"]
            within = sum(
                np.isfinite(e["rms"]) and e["tv"] <= 2 * r["tv"] and e["moment_tv"] <= 2 * r["moment_tv"]
                for e, r in zip(eps, ref, strict=True)
            )
            s = c["score"]
            lines.append(
                f"| {law} | {gains_text(c['gains'])} | {s:.3f} | {_iqm([e['rms'] for e in eps]):.4f} | "
                f"{_iqm([e['tv'] for e in eps]):,.1f} | {_iqm([e['moment_tv'] for e in eps]):,.2f} | "
                f"{within} of {len(eps)} | {'**yes**' if c['gains'] == entry['chosen'] else ''} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m studies.tuning",
        description="Tune both reference controllers on the validation split under the benchmark's smoothness "
        "budget; writes docs/results/benchmark/tuning.json and tuning.md (about 5 minutes on two cores).",
    )
    ap.add_argument("--workers", type=int, default=2, help="episodes at a time (one core each)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--fresh", action="store_true", help="fly every law again (default: only laws whose grid "
                    "tuning.json does not hold)")  # fmt: skip
    ap.add_argument("--report", action="store_true", help="choose and write the tables again from tuning.json "
                    "without rolling anything out")  # fmt: skip
    args = ap.parse_args(argv)
    if args.report:
        result = write(choose(json.loads((args.out / "tuning.json").read_text())), args.out)
    else:
        result = tune(args.workers, args.out, args.fresh)
    sys.stdout.write(markdown(result))
    for law, entry in result["laws"].items():
        print(f"chosen {law}: {entry['chosen']} (score {entry['score']:.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
