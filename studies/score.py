"""Score your own policy as the benchmark scores its rows: ``python -m studies.score SPEC [SPEC ...]``.

Each ``SPEC`` is one training seed of the same method (the statistics are over (seed, task), as for every
row of the leaderboard), in one of three forms:

* a checkpoint folder in the shipped format (``actor.json`` + ``actor.safetensors`` + ``meta.json``, as
  ``baselines.train`` writes it), or a shipped policy's name: loaded with :func:`agents.load_policy`, its
  env built with the options its ``meta.json`` records (``env_options``);
* an SB3 ``.zip`` of a policy trained on this package's body features (``observation_type="body"``, as
  the training VecEnv gives them): it is unpickled, which runs code the file names, so only with
  ``--trust``; its env options come from ``--options`` or a ``meta.json`` beside it;
* a Python factory ``module:function`` or ``path/to/file.py:function``, ``make(env) -> policy``, where
  ``policy(observations) -> actions`` maps the PettingZoo env's observation dict to an action dict (and
  ``policy.reset()``, if it has one, starts an episode). The env options the factory's policy needs are
  the function's ``env_options`` attribute, else the module's ``ENV_OPTIONS``, else ``--options``.

Every episode is one task of ``task_split("test", 24)`` or ``task_split("test_extrapolation", 12)``,
episode seed 0, 40 s, built as ``parallel_env(task, **env_options)``; the metrics are the leaderboard's
(:func:`studies.benchmark.episode_row`). The command prints the two tables with the leaderboard's rows
beside the submission and writes ``OUT/episodes.json``, ``OUT/summary.json``, ``OUT/score.md`` and
``OUT/pareto.png`` (the leaderboard's Pareto figure with the submission as a black diamond).
docs/benchmark.md, "Score your own policy", documents the interface.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from auv_formation_env.envs.options import INTERFACE_OPTIONS

from . import leaderboard as lb
from . import protocol as bm
from .study_runs import results_options

#: the interface options a submission may declare (the others are the task's own): the env's own list,
#: so that an option added there (``error_memory`` in 0.20) is accepted here too
OPTION_KEYS = (*INTERFACE_OPTIONS, "env_version")


def _factory(spec: str) -> Any:
    """``module:function`` or ``file.py:function`` -> the function."""
    target, _, name = spec.rpartition(":")
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_file():
            raise FileNotFoundError(f"score: no Python file {target!r} (SPEC {spec!r})")
        mod_spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(mod_spec)  # type: ignore[arg-type]
        sys.modules.setdefault(path.stem, module)
        mod_spec.loader.exec_module(module)  # type: ignore[union-attr]
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ValueError(f"score: cannot import {target!r} (SPEC {spec!r}): {exc}") from None
    fn = getattr(module, name, None)
    if not callable(fn):
        raise ValueError(f"score: {target!r} has no callable {name!r} (SPEC {spec!r}: make(env) -> policy)")
    return fn


def kind(spec: str) -> str:
    """``"factory"``, ``"zip"`` or ``"checkpoint"``: how ``spec`` is read."""
    if spec.endswith(".zip"):
        return "zip"
    if ":" in spec and not Path(spec).exists():
        return "factory"
    return "checkpoint"


def env_options(spec: str, given: dict[str, Any] | None) -> dict[str, Any]:
    """The env options ``spec``'s policy acts in: a checkpoint's recorded ones, a factory's declared ones,
    a zip's neighbouring meta.json, else ``given`` (``--options``); unknown keys are refused. Without an
    ``env_version`` (or with one before 3: the same observation) the episodes are flown on version 2, as
    every row of the leaderboard (:func:`studies.study_runs.results_options`)."""
    from agents.policy import checkpoint_meta

    found: dict[str, Any] | None = None
    k = kind(spec)
    if k == "checkpoint":
        from agents.policy import checkpoint_path

        if not checkpoint_path(spec).exists():
            raise FileNotFoundError(
                f"score: no checkpoint {spec!r} (a folder with actor.json, a shipped policy's name, an SB3 .zip, "
                "or module:function)"
            )
        meta = checkpoint_meta(spec)
        found = meta.get("env_options")
        if found is None:
            raise ValueError(f"score: checkpoint {spec!r} has no env_options in its meta.json (give --options)")
        if meta.get("env_version") is not None:  # (the version it was trained on; load_policy checks it)
            found = {**found, "env_version": meta["env_version"]}
    elif k == "factory":
        fn = _factory(spec)
        found = getattr(fn, "env_options", None) or getattr(sys.modules.get(fn.__module__), "ENV_OPTIONS", None)
    else:
        meta = Path(spec).with_name("meta.json")
        found = json.loads(meta.read_text()).get("env_options") if meta.is_file() else None
    opts = dict(found if found is not None else (given or {}))
    unknown = sorted(set(opts) - set(OPTION_KEYS))
    if unknown:
        raise ValueError(f"score: env option(s) {unknown} of {spec!r} are not interface options {list(OPTION_KEYS)}")
    return opts


def make_policy(spec: str, env: Any, trust: bool) -> Any:
    """The policy of ``spec`` on ``env``."""
    from agents import load_policy

    k = kind(spec)
    if k == "factory":
        return _factory(spec)(env)
    if k == "zip":
        if not trust:
            raise PermissionError(
                f"score: {spec!r} is an SB3 zip, which unpickles (runs code): pass --trust if you made it"
            )
        from stable_baselines3 import PPO

        from agents.policy import LearnedPolicy

        model = PPO.load(spec, device="cpu")
        return LearnedPolicy(model, env, name=Path(spec).stem, action_type=env.unwrapped.task.action_type)
    return load_policy(spec, env)


def _episode(job: tuple[str, str, bool, str, int]) -> tuple[str, str, int, dict[str, float]]:
    """One (spec, split, task) episode, built from names and JSON (a worker process)."""
    from auv_formation_env import parallel_env, task_split
    from auv_formation_env.envs.rollout import rollout

    spec, options, trust, split, k = job
    scenario = task_split(split, bm.SPLIT_SIZES[split])[k]
    env = parallel_env(scenario, **results_options(json.loads(options)))
    return spec, split, k, bm.episode_row(rollout(env, make_policy(spec, env, trust), seed=0), scenario.duration)


def score(
    specs: list[str], name: str, out: Path, options: dict[str, Any] | None = None, trust: bool = False,
    workers: int = 2, tasks: int | None = None, reps: int = 2000, splits: tuple[str, ...] = bm.REPORTED,
) -> dict[str, Any]:  # fmt: skip
    """Roll ``specs`` (one per seed) out on both test splits (or on ``splits``: ``("validation",)`` to choose
    between candidates without touching a test task) and summarise them beside the leaderboard."""
    unknown = [s for s in splits if s not in bm.SPLIT_SIZES]
    if unknown or not splits:
        raise ValueError(f"score: splits must be among {list(bm.SPLIT_SIZES)}, got {list(splits)}")
    sizes = {s: (bm.SPLIT_SIZES[s] if tasks is None else min(tasks, bm.SPLIT_SIZES[s])) for s in splits}
    opts = {spec: json.dumps(env_options(spec, options)) for spec in specs}
    jobs = [(spec, opts[spec], trust, split, k) for spec in specs for split in splits for k in range(sizes[split])]
    print(f"score: {len(specs)} seed(s) x {sum(sizes.values())} tasks = {len(jobs)} episodes on "
          f"{workers} worker(s); writes {out}/", flush=True)  # fmt: skip
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    entry: dict[str, Any] = {"seeds": [str(i) for i in range(len(specs))], "splits": {s: {} for s in splits}}
    entry["specs"] = list(specs)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, (spec, split, k, metrics) in enumerate(pool.map(_episode, jobs)):
            entry["splits"][split].setdefault(str(specs.index(spec)), {})[str(k)] = metrics
            if (i + 1) % 12 == 0 or i + 1 == len(jobs):
                print(f"  {i + 1} / {len(jobs)} episodes", flush=True)
    board = json.loads((bm.RESULTS / "episodes.json").read_text())
    rows = {
        r: {**board["rows"][r], "splits": {s: board["rows"][r]["splits"][s] for s in splits}} for r in bm.CONTROLLERS
    }
    data = {"splits": sizes, "rows": rows | {name: entry}}
    summary = lb.summarise(data, reps, sizes=sizes)
    out.mkdir(parents=True, exist_ok=True)
    (out / "episodes.json").write_text(json.dumps(entry, indent=1, default=float) + "\n")
    (out / "summary.json").write_text(json.dumps(summary[name], indent=1, default=float) + "\n")
    text = _tables(summary, name, sizes, opts)
    (out / "score.md").write_text(text)
    if tasks is None and tuple(splits) == tuple(bm.REPORTED):  # (the figure is over every test task)
        board_summary = json.loads((bm.RESULTS / "leaderboard.json").read_text())
        lb.pareto_figure(board_summary, out / "pareto.png", extra={name: summary[name]})
    return summary[name]


def _tables(summary: dict[str, Any], name: str, sizes: dict[str, int], opts: dict[str, str]) -> str:
    """The leaderboard's table format with the controllers' rows and the submission's."""
    text = lb.markdown(summary, {"rows": {}}, tuple(summary), sizes, {name: f"{name} (your policy)"})
    options = "; ".join(sorted(set(opts.values())))
    return f"{text}\nEnv options: {options}\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m studies.score",
        description="Score your own policy on both test splits with the leaderboard's statistics, beside its rows; "
        "writes results/score/NAME/ (episodes.json, summary.json, score.md, pareto.png) and prints the tables. "
        "docs/benchmark.md, 'Score your own policy', documents the interface.",
    )
    ap.add_argument("specs", nargs="+", metavar="SPEC", help="one per training seed: a checkpoint folder or shipped "
                    "name, an SB3 .zip, or module:function / file.py:function returning policy(obs) -> actions")  # fmt: skip
    ap.add_argument("--name", default="submission", help="the row's name in the tables")
    ap.add_argument("--options", type=json.loads, default=None, help="env options as JSON, e.g. '{\"dt\": 0.05}'")
    ap.add_argument("--trust", action="store_true", help="allow unpickling an SB3 zip (it can run code)")
    ap.add_argument("--workers", type=int, default=2, help="episodes at a time (one core each)")
    ap.add_argument("--tasks", type=int, default=None, help="only the first N tasks of each split (a quick check)")
    ap.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    ap.add_argument("--out", type=Path, default=None, help="default results/score/NAME")
    ap.add_argument("--splits", nargs="+", default=list(bm.REPORTED), choices=list(bm.SPLIT_SIZES),
                    help="default: both test splits; 'validation' compares candidates without a test task")  # fmt: skip
    args = ap.parse_args(argv)
    out = args.out or bm.ROOT / "results" / "score" / args.name
    score(args.specs, args.name, out, args.options, args.trust, args.workers, args.tasks, args.reps, tuple(args.splits))
    print((out / "score.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
