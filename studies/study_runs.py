"""What the multi-run studies share: one training run as a subprocess, resumable study bookkeeping."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

#: The env version every shipped result was flown on. The package builds the latest version by default
#: (3: wrapped angles, a bounded raw observation), on which the controllers fly the same trajectories to
#: about 1e-9 but a chaotic run can end differently in its last bits; the studies keep version 2 so that
#: their tables reproduce bit for bit (docs/usage.md, "Which version").
RESULTS_VERSION = 2


def results_options(options: dict[str, Any] | None = None) -> dict[str, Any]:
    """``options`` (e.g. a policy's :func:`agents.registry.policy_env_options`) at :data:`RESULTS_VERSION`.
    Versions 0-2 observe the same and differ in the reward only, so a checkpoint trained on 0 or 1 was
    scored on 2 like every other row; one trained on version 3 or later keeps its own."""
    from auv_formation_env.envs.observation import WRAPPED_VERSION

    opts = dict(options or {})
    if int(opts.get("env_version", RESULTS_VERSION)) < WRAPPED_VERSION:
        opts["env_version"] = RESULTS_VERSION
    return opts


def rung_options(name: str) -> dict[str, Any]:
    """Ladder rung ``name``'s env options at :data:`RESULTS_VERSION` (its checkpoints' and its tables'; the
    rung itself builds the latest version)."""
    from auv_formation_env.envs.ladder import rung

    return {**rung(name).env_options, "env_version": RESULTS_VERSION}


def read_meta(folder: Path) -> dict[str, Any]:
    """A run's meta.json (``{}`` if it has none yet)."""
    meta = folder / "meta.json"
    return json.loads(meta.read_text()) if meta.is_file() else {}


def is_done(folder: Path) -> bool:
    return read_meta(folder).get("status") == "done"


def train_run(config: str, out: Path, extra: Sequence[str], label: str, quiet: bool) -> tuple[int, float]:
    """``python -m baselines.train --config CONFIG --out OUT EXTRA...`` with one OpenMP thread, its output in
    ``OUT/train.log``; a run that did not finish starts again (its curve stays one run's). (rc, wall seconds)."""
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("learning_curve.csv", "meta.json", "best_model.zip", "last_model.zip"):
        (out / stale).unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "baselines.train", "--config", config, *extra]
    cmd += ["--out", str(out.relative_to(ROOT)), "--no-progress"]
    env = os.environ | {"OMP_NUM_THREADS": "1"}
    start = time.perf_counter()
    with (out / "train.log").open("w") as log:
        rc = subprocess.run(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - start
    if not quiet:
        print(f"  {label}: rc {rc}, {wall:.0f} s", flush=True)
    return rc, wall


def map_on_ray(
    fn: Callable[[Any], Any], jobs: list[Any], address: str, workers: int, quiet: bool, what: str
) -> list[Any]:
    """``[fn(job) for job in jobs]`` as Ray tasks of one CPU each: on a local Ray instance of ``workers``
    CPUs (``address = "local"``) or on the running cluster at ``address``. On a cluster every node needs
    the repository at the same path (a shared filesystem): a training run writes its checkpoint there."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs Ray: pip install 'auv-formation-env[ray]'") from None
    started = not ray.is_initialized()
    if started:
        env = {"env_vars": {"OMP_NUM_THREADS": "1"}}
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, runtime_env=env)
        else:
            ray.init(address=address, log_to_driver=False, runtime_env=env)
    try:
        task = ray.remote(num_cpus=1)(fn)
        futures = [task.remote(job) for job in jobs]
        out = []
        for k, f in enumerate(futures):
            out.append(ray.get(f))
            if not quiet:
                print(f"\r  {k + 1}/{len(jobs)} {what} (Ray)", end="\n" if k + 1 == len(jobs) else "", flush=True)
        return out
    finally:
        if started:
            ray.shutdown()


def run_queue(
    jobs: list[Any], folder: Callable[[Any], Path], run: Callable[[Any], int], workers: int, quiet: bool,
    ray_address: str | None = None,
) -> int:  # fmt: skip
    """Every job whose ``folder(job)`` is not done, in the order given, ``workers`` at a time (or each a
    Ray task, with ``ray_address``: :func:`map_on_ray`); the worst rc."""
    todo = [j for j in jobs if not is_done(folder(j))]
    if not quiet:
        print(f"{len(jobs) - len(todo)} of {len(jobs)} runs done; {len(todo)} to train", flush=True)
    if ray_address is not None:
        return max(map_on_ray(run, todo, ray_address, workers, quiet, "runs"), default=0)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return max(pool.map(run, todo), default=0)
