"""IPPO vs MAPPO: ``python -m studies.marl_study train`` then ``python -m studies.marl_study report``.

``train`` runs every (scenario, critic, seed) of the study with ``baselines.train``
(configs ``baselines/configs/marl/<scenario>.toml``, ``--set critic=...``), two runs
at a time with one torch and one numba thread each, into
``baselines/checkpoints/marl/<scenario>/<ippo|mappo>/seed_<k>``; a run whose
``meta.json`` says ``done`` is skipped, so a stopped study resumes where it was.

``report`` evaluates each run's checkpoint on held-out episodes (episode seeds
1-4, which no selection saw), aggregates over training seeds with the rliable
protocol (interquartile mean, 95 % stratified-bootstrap confidence intervals, and
the probability that MAPPO's run beats IPPO's) and writes ``docs/results/marl/``:
``marl.md`` (the table), ``marl.json`` (every run), ``marl_curves.png``.
docs/marl.md explains the design.
"""

from __future__ import annotations

from pathlib import Path

from baselines.helptext import command_parser

from .marl_runs import CRITICS, RECIPES, SCENARIOS, run_dir
from .study_runs import run_queue, train_run


def train(scenarios: list[str], seeds: list[int], workers: int, quiet: bool = False, recipe: str = "cloned") -> int:
    """Every run not yet done, seed by seed (so a stopped study has balanced seeds), ``workers`` at a time."""

    def run(job: tuple[str, str, int]) -> int:
        scenario, algo, seed = job
        config = f"{RECIPES[recipe][0]}/{scenario}.toml"
        extra = ["--set", f'critic="{CRITICS[algo]}"', "--seed", str(seed)]
        return train_run(config, run_dir(*job, recipe), extra, f"{scenario}/{algo}/seed_{seed}", quiet)[0]

    jobs = [(sc, algo, s) for s in seeds for sc in scenarios for algo in CRITICS]
    return run_queue(jobs, lambda j: run_dir(*j, recipe), run, workers, quiet)


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.marl_study", __doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train every run of the study that is not done yet")
    t.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    t.add_argument("--seeds", type=int, default=5, help="training seeds 0..SEEDS-1 per (scenario, critic)")
    t.add_argument("--workers", type=int, default=2)
    r = sub.add_parser("report", help="evaluate the runs and write docs/results/marl/ (marl_scratch/)")
    r.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    r.add_argument("--out", type=Path, default=None, help="default: the recipe's results folder")
    r.add_argument("--bootstrap", type=int, default=2000, help="bootstrap resamples for the confidence intervals")
    for p in (t, r):
        p.add_argument("--recipe", choices=list(RECIPES), default="cloned",
                       help="cloned: from the generalist's actor (0.5); scratch: the ladder's from-scratch recipe")  # fmt: skip
    args = ap.parse_args(argv)
    if args.cmd == "train":
        return train(args.scenarios, list(range(args.seeds)), args.workers, recipe=args.recipe)
    from .marl_report import report

    report(args.scenarios, args.out or RECIPES[args.recipe][2], args.bootstrap, recipe=args.recipe)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
