"""The reference controllers on the BlueROV2 Heavy's task splits: ``python -m studies.bluerov2_splits``.

``task_split(name, n, vehicle="bluerov2_heavy")`` draws fleets of 2 to 8 BlueROV2 Heavy vehicles
flown through their thrusters, in currents from any heading, at drawn voltages, in fresh or sea water,
with a trimmed model uncertainty (docs/benchmark.md, "BlueROV2 task splits"). This command flies both
observer SMCs of 0.16 (``bioinspired_observer_0_16``, ``smc_observer_0_16``: level hold, bounded lead,
thrust model, delay predictor), 0.15's forms (``bioinspired_observer``, ``smc_observer``) and both laws
tuned on this vehicle's validation split (``*_tuned_bluerov2``, ``python -m studies.tuning --vehicle
bluerov2_heavy``), and the tuned bioinspired gains with no observer (``bioinspired_tuned_bluerov2``: a
law without memory, as a feed-forward policy over one observation is), on the first tasks of the test
and extrapolation splits, episode seed 0, each at the
force level allocated to the thrusters, and reports per task: the steady formation RMS (second half of
the 60 s), the achieved force TV, the thrust TV, the share of steps with a saturated thruster, the
electrical energy each vehicle's eight T200s drew over the episode (Blue Robotics' published power against
thrust, :func:`auv_formation_env.metrics.thruster_energy`), and whether a vehicle was lost. It sets the
controllers' bar for policies learned on these splits, and
scores the learned rows (:data:`LEARNED_ROWS`) beside them: every trained seed of each on the same
tasks. ``residual_thrusters`` was trained on the BlueROV2 train split, and its shipped seed
(``selected.json``, written here) is the median of the seeds' validation scores there; no test task is
used for it. ``scratch_thrusters`` was trained on the two BlueROV2 presets only: these tasks are new to
it, and its shipped seed is its own selection's. Each row's steady RMS is also given as an IQM over its
(seed, task) episodes with a 95 % bootstrap interval. It writes ``docs/results/bluerov2_splits/splits.json``
and ``splits.md`` and the ``bluerov2_splits`` block of docs/benchmark.md, printing each task as it
finishes (about 3 s an episode on one core).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from agents.policy import CHECKPOINTS as SHIPPED
from agents.policy import checkpoint_path
from baselines.helptext import command_parser

from .protocol import episode_row
from .reporting import median_range, write_blocks
from .stats import iqm_ci
from .study_runs import ROOT, read_meta, results_options

#: the controllers: 0.16's observer forms, 0.15's, and both laws tuned for this vehicle
POLICIES = ("bioinspired_observer_0_16", "smc_observer_0_16", "bioinspired_observer", "smc_observer",
            # both laws tuned on the BlueROV2 validation split under the budget (agents.smc.TUNED_BLUEROV2)
            "bioinspired_observer_tuned_bluerov2", "smc_observer_tuned_bluerov2",
            # the bioinspired law tuned with its feedback scheduled on the degree (for the larger fleets)
            "bioinspired_observer_scheduled_bluerov2",
            # the tuned bioinspired gains with no observer: a memoryless law, as a feed-forward policy is
            "bioinspired_tuned_bluerov2")  # fmt: skip
#: tasks per split (the first n of each: task_split is prefix-stable)
TASKS = {"test": 12, "test_extrapolation": 6}
OUT = ROOT / "docs" / "results" / "bluerov2_splits"
#: the learned rows and what kind of row each is (every table labels a hybrid as one)
LEARNED_ROWS: dict[str, str] = {
    "residual_thrusters": "hybrid",  # a correction on the tuned bioinspired law (configs/residual_thrusters.toml)
    "scratch_thrusters": "pure RL, trained on the two presets",  # configs/scratch_thrusters.toml: unseen tasks here
}
#: the learned rows trained and selected on the BlueROV2 splits: this command writes their selected.json (the
#: others keep the one their own selection wrote)
SELECTED_HERE = ("residual_thrusters",)
#: the first learned row (the one earlier code and tests name)
LEARNED = "residual_thrusters"
CHECKPOINTS = SHIPPED / LEARNED


def _folder(name: str) -> Path:
    return SHIPPED / name


def seeds(name: str = LEARNED) -> list[int]:
    """A learned row's trained seeds (a finished run: its meta.json says done)."""
    return sorted(int(p.name[5:]) for p in _folder(name).glob("seed_*") if read_meta(p).get("status") == "done")


def write_selected(name: str = LEARNED) -> str | None:
    """``selected.json`` of a learned row: the seed with the median validation score (each run's own, on
    the BlueROV2 validation split), never the best; the folder name, or None without a trained seed."""
    scores = {s: float(read_meta(_folder(name) / f"seed_{s}")["best_eval_score"]) for s in seeds(name)}
    if not scores:
        return None
    order = sorted(scores, key=lambda s: (scores[s], s))
    chosen = f"seed_{order[(len(order) - 1) // 2]}"
    rule = ("median smoothness-aware validation score (geometric mean over the 8 BlueROV2 validation tasks of "
            "steady RMS / bioinspired_observer_0_16's, times the force and moment TV beyond twice its TV) among "
            "the seeds; no test task or held-out episode is used")  # fmt: skip
    body = {"seed_folder": chosen, "rule": rule, "validation_scores": {f"seed_{k}": v for k, v in scores.items()}}
    (_folder(name) / "selected.json").write_text(json.dumps(body, indent=2) + "\n")
    return chosen


def _selected(name: str) -> str:
    """A learned row's shipped seed folder as its own selection wrote it (``selected.json``)."""
    return checkpoint_path(name).name


def _learned(policy: str) -> bool:
    return policy.split("/")[0] in LEARNED_ROWS


def _identity(policy: str) -> str | None:
    """What a row's episodes were flown with: a learned seed's weights and description (a digest of its
    actor.json and actor.safetensors), so that ``--reuse`` never keeps the episodes of a checkpoint that
    was since replaced; None for a controller (its code is the repository's)."""
    if not _learned(policy):
        return None
    folder = _folder(policy)
    return hashlib.sha256(b"".join((folder / f).read_bytes() for f in ("actor.json", "actor.safetensors"))).hexdigest()[
        :16
    ]


def fly(job: tuple[str, str, int]) -> dict[str, Any]:
    """One (policy, split, task) episode's metrics (built from names: a worker process). ``policy`` is a
    reference controller's name or a learned row's seed (``residual_thrusters/seed_k``), flown in its
    recorded env."""
    from agents import make_policy
    from agents.registry import policy_env_options
    from auv_formation_env import task_split
    from auv_formation_env.envs.rollout import rollout_batch
    from auv_formation_env.metrics import episode_metrics, thruster_energy

    policy, split, k = job
    sc = task_split(split, TASKS[split], vehicle="bluerov2_heavy")[k]
    name = str(_folder(policy)) if _learned(policy) else policy
    options = results_options(policy_env_options(name)) if _learned(policy) else results_options()
    ep = rollout_batch(sc, lambda env: make_policy(name, env), [0], **options)[0]
    row: dict[str, Any] = {"policy": policy, "split": split, "task": k, "name": sc.name, "n_agents": sc.n_agents,
                           "lost": ep.termination_reason, "actor": _identity(policy)}  # fmt: skip
    if ep.termination_reason is None:  # the benchmark's metrics (steady window: the second half), and the thrusters'
        m = episode_metrics(ep, t0=sc.duration / 2)
        bench = episode_row(ep, sc.duration)
        row |= {key: bench[key] for key in ("rms", "moment_tv", "action_hf")}
        row |= {"achieved_tv": float(m["achieved_force_tv"]), "thrust_tv": float(m["thrust_tv"]),
                "saturated": float(m["saturated_share"]),
                # the T200s' electrical energy per vehicle over the 60 s (Blue Robotics' published power)
                "energy_wh": thruster_energy(ep, sc.vehicles)["energy_wh"]}  # fmt: skip
    return row


def _row_names(rows: list[dict[str, Any]]) -> list[str]:
    present = {r["policy"].split("/")[0] for r in rows}
    return [*(p for p in POLICIES if p in present), *(n for n in LEARNED_ROWS if n in present)]


def _best_counts(here: list[dict[str, Any]], shipped: dict[str, str | None]) -> dict[str, int]:
    """Per row: the tasks of one split on which it (a learned row: its ``shipped`` seed) had the lowest
    steady RMS among every row's episode there (ties count for each)."""

    def contends(policy: str) -> bool:  # a controller, or a learned row's shipped seed
        name, _, seed = policy.partition("/")
        return not seed or shipped.get(name) == seed

    contenders = [r for r in here if contends(r["policy"])]
    lowest: dict[int, float] = {}
    for r in contenders:
        lowest[r["task"]] = min(lowest.get(r["task"], np.inf), r.get("rms", np.inf))
    counts = Counter(r["policy"].split("/")[0] for r in contenders if r.get("rms", np.inf) <= lowest[r["task"]])
    return dict(counts)


def markdown(rows: list[dict[str, Any]], shipped: dict[str, str | None] | None = None) -> str:
    """Per split and row: the IQM of the steady RMS over its (seed, task) episodes with a 95 % bootstrap
    interval, the median [range] of each metric over them, the episodes lost, and on how many tasks the
    row (a learned row: its ``shipped`` seed's episode) was the most accurate of the controllers and it."""
    shipped = shipped or {}
    lines = [
        "| split | row | seeds | steady RMS [m], IQM (95 % CI) | steady RMS [m] | achieved force TV [N/s] | "
        "moment TV [N m/s] | thrust TV [N/s] | raw action > 2 Hz | saturated steps | energy per vehicle [Wh] | "
        "episodes lost | best RMS on |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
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
                      ("action_hf", ".2f"), ("saturated", ".2f"), ("energy_wh", ".2f"))]  # fmt: skip
            n_seeds = len({r["policy"] for r in mine})
            label = (
                f"`{policy}` ({LEARNED_ROWS[policy]}, shipped {shipped.get(policy)})"
                if policy in LEARNED_ROWS
                else f"`{policy}`"
            )
            lines.append(f"| {split} | {label} | {n_seeds} | {mean:.3f} ({lo:.3f}-{hi:.3f}) | {' | '.join(cells)} | "
                         f"{len(mine) - len(ok)}/{len(mine)} | {best.get(policy, 0)}/{n_tasks} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def run(workers: int = 2, out: Path = OUT, reuse: bool = False) -> list[dict[str, Any]]:
    """Fly every (row, split, task) episode and write the results. ``reuse``: keep the episodes that
    ``out``'s splits.json already holds for a row flown with the same checkpoint and fly only the others
    (the golden tests re-fly a cell of each kind against it)."""
    shipped = {name: write_selected(name) if name in SELECTED_HERE else _selected(name) for name in LEARNED_ROWS}
    learned = [f"{name}/seed_{s}" for name in LEARNED_ROWS for s in seeds(name)]
    old = json.loads((out / "splits.json").read_text())["rows"] if reuse and (out / "splits.json").is_file() else []
    ids = {p: _identity(p) for p in learned}
    # an episode is kept only if its row was flown with the same checkpoint (a learned seed's digest)
    # (and holds every metric this version reports: an episode from before the energy column is flown again)
    kept = {
        (r["policy"], r["split"], r["task"]): r
        for r in old
        if r.get("actor") == ids.get(r["policy"]) and (r["lost"] is not None or "energy_wh" in r)
    }
    jobs = [(p, split, k) for split, n in TASKS.items() for k in range(n) for p in (*POLICIES, *learned)]
    todo = [j for j in jobs if j not in kept]
    print(f"studies.bluerov2_splits: {len(todo)} episodes on {workers} worker(s) ({len(jobs) - len(todo)} kept); "
          f"writes {out}", flush=True)  # fmt: skip
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    flown: dict[tuple[str, str, int], dict[str, Any]] = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for j, r in zip(todo, pool.map(fly, todo), strict=True):
            flown[j] = r
            what = f"lost ({r['lost']})" if r["lost"] else f"{r['rms']:.3f} m, thrust TV {r['thrust_tv']:.1f} N/s"
            print(f"  {r['name']} (N = {r['n_agents']}) {r['policy']}: {what}", flush=True)
    rows = [kept.get(j) or flown[j] for j in jobs]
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
    ap.add_argument("--reuse", action="store_true", help="keep the episodes splits.json holds (a learned seed's "
                    "only if flown with the same checkpoint); fly the others")  # fmt: skip
    args = ap.parse_args(argv)
    run(args.workers, reuse=args.reuse)


if __name__ == "__main__":
    main()
