"""PPO from scratch on the task ladder: ``python -m studies.ladder_study train`` then ``... report``.

``train`` runs every (rung, seed) with ``baselines.train`` (configs ``baselines/configs/scratch/<rung>.toml``:
no cloning, no controller in the loop), two runs at a time with one torch and one numba thread each,
into ``baselines/checkpoints/scratch/<rung>/seed_<k>``; a run whose ``meta.json`` says ``done`` is
skipped, so a stopped study resumes where it was (a run stopped midway starts again).

``ablations`` tabulates the single-seed pilot runs that chose the recipe (``docs/results/scratch/ablations/``).

``report`` evaluates each run's selected checkpoint and its final policy on held-out episodes (episode
seeds 1001-1010 of the rung's evaluation env: initial poses the selection, which used seed 0, never
saw) and writes ``docs/results/scratch/``: ``ladder.md`` (median and range over the training seeds of
the steady formation RMS, survival, force TV/s, wall time), ``ladder.json`` (every run and episode)
and ``ladder_curves.png`` (learning curves against agent-steps and wall time). docs/rl.md explains
the recipe.
"""

from __future__ import annotations

import json
from pathlib import Path

from auv_formation_env.envs.ladder import ACCELERATION_RUNGS
from baselines.helptext import command_parser

from .ladder_runs import CHECKPOINTS, HELD_OUT, RESULTS, run_dir
from .study_runs import read_meta, run_queue, train_run

__all__ = ["CHECKPOINTS", "HELD_OUT", "RESULTS", "read_meta", "run_dir", "train"]


def train(rungs: list[str], seeds: list[int], workers: int, quiet: bool = False, ray_address: str | None = None) -> int:
    """Every run not yet done, rung by rung in the order given, ``workers`` at a time."""

    def run(job: tuple[str, int]) -> int:
        rung, seed = job
        config = f"baselines/configs/scratch/{rung}.toml"
        return train_run(config, run_dir(rung, seed), ["--seed", str(seed)], f"{rung}/seed_{seed}", quiet)[0]

    jobs = [(r, s) for r in rungs for s in seeds]
    return run_queue(jobs, lambda j: run_dir(*j), run, workers, quiet, ray_address)


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.ladder_study", __doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train every run of the study that is not done yet")
    t.add_argument("--rungs", nargs="+", default=list(ACCELERATION_RUNGS), choices=list(ACCELERATION_RUNGS))
    t.add_argument("--seeds", type=int, default=3, help="training seeds 0..SEEDS-1 per rung")
    t.add_argument("--workers", type=int, default=2, help="runs at a time (one core each)")
    t.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="each run as a Ray task (local instance, or the cluster at ADDRESS)")  # fmt: skip
    r = sub.add_parser("report", help="evaluate the runs on held-out episodes and write docs/results/scratch/")
    r.add_argument("--rungs", nargs="+", default=list(ACCELERATION_RUNGS), choices=list(ACCELERATION_RUNGS))
    r.add_argument("--out", type=Path, default=RESULTS)
    sub.add_parser("ablations", help="write docs/results/scratch/ablations.md from the pilot runs' curves")
    args = ap.parse_args(argv)
    if args.cmd == "train":
        return train(args.rungs, list(range(args.seeds)), args.workers, ray_address=args.ray)
    from .ladder_report import ablation_table, report

    if args.cmd == "ablations":
        index = json.loads((RESULTS / "ablations" / "index.json").read_text())
        md = ["# Pilot runs of the from-scratch recipe", "", "Written by `python -m studies.ladder_study ablations`.",
              "", index["about"], "", ablation_table(), ""]  # fmt: skip
        (RESULTS / "ablations.md").write_text("\n".join(md))
        print("\n".join(md))
        return 0
    report(args.rungs, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
