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

Every learner of a recipe would print a row here; the shipped checkpoints were all trained by SB3's PPO.
"""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path

from auv_formation_env.envs.ladder import rung

ROOT = Path(__file__).resolve().parent.parent
CHECKPOINTS = ROOT / "baselines" / "checkpoints"


def first_reaching(curve: Path, column: str, target: float) -> tuple[int, float] | None:
    """(agent-steps, wall s) of the first evaluation of the RL phase whose ``column`` is <= ``target``."""
    with curve.open() as fh:
        for row in csv.DictReader(fh):
            if row["phase"] in ("rl", "final") and float(row[column]) <= target:
                return int(row["agent_steps"]), float(row["wall_s"])
    return None


def recipe_rows(name: str, folder: Path, column: str, target: float) -> list[str]:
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
    return [f"{name}/sb3: {column} <= {target:g}: {med}", *lines]


def main() -> None:
    paper = rung("paper").target
    out = [
        "time-to-policy from the shipped learning curves (wall times as trained: two runs at a time on 2 cores)",
        *recipe_rows("paper", CHECKPOINTS / "scratch" / "paper", "formation_pos_rms", paper),
        *recipe_rows("scratch_general", CHECKPOINTS / "scratch_general", "score", 1.0),
    ]
    print("\n".join(out))


if __name__ == "__main__":
    main()
