"""Time-to-policy of the shipped recipes: ``python benchmarks/time_to_policy.py``.

Reads each shipped seed's learning curve (``learning_curve.csv``: agent-steps, wall time and the
validation figures at every evaluation) and prints, per recipe and seed, the first evaluation at which
the recipe's validation target was met, and the median over seeds. Nothing is trained: the wall times
are the runs' own, taken as they trained (two runs at a time on this machine's two cores, with their
evaluations), so they carry that load; agent-steps do not.

* ``paper``: the ladder's paper rung (``baselines/checkpoints/scratch/paper``); target: the rung's own,
  a steady formation RMS at or below ``rung("paper").target`` on the validation episode.
* ``scratch_general``: the benchmark's pure-RL row (``baselines/checkpoints/scratch_general``); target:
  a smoothness-aware validation score at or below 1, i.e. the paper-gain bioinspired SMC's accuracy on
  the 8 validation tasks within its TV budget (the row's must on the test split).

The shipped checkpoints were all trained by SB3's PPO. ``--learners`` reads the learner comparison
instead (``docs/results/speed/learners/paper/<learner>/seed_k``: the paper rung's recipe trained by each
learner, seed k of every learner side by side, one run per core, from one commit): per learner the
time-to-policy, the runs' agent-steps/s, and the IQM over seeds (95 % bootstrap CI) of the best and of the
last validation RMS.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from pathlib import Path

import numpy as np

from auv_formation_env.envs.ladder import rung

ROOT = Path(__file__).resolve().parent.parent
CHECKPOINTS = ROOT / "baselines" / "checkpoints"
LEARNERS = ROOT / "docs" / "results" / "speed" / "learners"


def first_reaching(curve: Path, column: str, target: float) -> tuple[int, float] | None:
    """(agent-steps, wall s) of the first evaluation of the RL phase whose ``column`` is <= ``target``."""
    with curve.open() as fh:
        for row in csv.DictReader(fh):
            if row["phase"] in ("rl", "final") and float(row[column]) <= target:
                return int(row["agent_steps"]), float(row["wall_s"])
    return None


def recipe_rows(name: str, folder: Path, column: str, target: float, learner: str = "sb3") -> list[str]:
    lines, walls, steps = [], [], []
    for seed in sorted(folder.glob("seed_*")):
        meta = json.loads((seed / "meta.json").read_text())
        hit = first_reaching(seed / "learning_curve.csv", column, target)
        total = f"{meta.get('agent_steps', 0) / 1e6:.1f} M in {meta.get('wall_s', float('nan')):,.0f} s"
        if hit is None:
            lines.append(f"  {seed.name}: not reached ({total})")
            continue
        steps.append(hit[0])
        walls.append(hit[1])
        lines.append(f"  {seed.name}: {hit[0] / 1e6:5.1f} M agent-steps, {hit[1]:6,.0f} s (whole run: {total})")
    med = (f"median {statistics.median(steps) / 1e6:.1f} M agent-steps, {statistics.median(walls):,.0f} s "
           f"({len(walls)} of {len(lines)} seeds reached it)") if walls else "no seed reached it"  # fmt: skip
    return [f"{name}/{learner}: {column} <= {target:g}: {med}", *lines]


def quality_rows(name: str, folder: Path) -> list[str]:
    """The learner's agent-steps/s per run and the IQM (95 % CI) over seeds of its best and last validation RMS."""
    from studies.stats import iqm_ci

    best, last, rates = [], [], []
    for seed in sorted(folder.glob("seed_*")):
        with (seed / "learning_curve.csv").open() as fh:
            rows = [r for r in csv.DictReader(fh) if r["phase"] in ("rl", "final")]
        rms = [float(r["formation_pos_rms"]) for r in rows]
        best.append(min(rms))
        last.append(rms[-1])
        rates.append(json.loads((seed / "meta.json").read_text())["agent_steps_per_s"])

    def fmt(x: list[float]) -> str:  # (an evaluation that lost a vehicle has no RMS: counted apart)
        kept = np.array([v for v in x if np.isfinite(v)])
        lost = f"; {len(x) - len(kept)} of {len(x)} seeds lost a vehicle there" if len(kept) < len(x) else ""
        m, lo, hi = iqm_ci(kept, 10_000)
        return f"IQM {m:.3f} m ({lo:.3f}-{hi:.3f}){lost}"

    return [
        f"  agent-steps/s end to end: median {statistics.median(rates):,.0f} ({min(rates):,.0f}-{max(rates):,.0f})",
        f"  best validation RMS over {len(best)} seeds: {fmt(best)}; last: {fmt(last)}",
    ]


def learner_rows(rung_name: str = "paper") -> list[str]:
    out = [f"the {rung_name} rung's recipe by each learner (seed k of each side by side, one core each)"]
    for folder in sorted((LEARNERS / rung_name).iterdir()):
        if folder.is_dir():
            out += recipe_rows(rung_name, folder, "formation_pos_rms", rung(rung_name).target, folder.name)
            out += quality_rows(rung_name, folder)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--learners", action="store_true", help="the learner comparison instead of the shipped seeds")
    if ap.parse_args().learners:
        print("\n".join(learner_rows()))
        return
    paper = rung("paper").target
    out = [
        "time-to-policy from the shipped learning curves (wall times as trained: two runs at a time on 2 cores)",
        *recipe_rows("paper", CHECKPOINTS / "scratch" / "paper", "formation_pos_rms", paper),
        *recipe_rows("scratch_general", CHECKPOINTS / "scratch_general", "score", 1.0),
    ]
    print("\n".join(out))


if __name__ == "__main__":
    main()
