"""A step-path change against an older tree, both timed in one process: ``python benchmarks/step_ab.py OLD``.

``OLD`` is a checkout of the commit before (``git worktree add --detach /tmp/old HEAD~1``). Both trees'
``auv_formation_env`` are copied under other names into a scratch folder and imported side by side,
so one process steps both, round by round: the machine's load falls on both alike (timings of
separate processes here swing by a third within minutes; interleaved in one process, a tree against
itself agrees within 3 %, the second copy of each round a little faster). For each case, the median ms per step of each tree, their ratio,
whether the two trees' observations and rewards over 30 steps of random actions are the same bits and,
where not, the largest relative difference of an entry (the step path may reorder the reward's arithmetic
within 1e-12 relative).

Cases: one env of the paper task (the fused step, 200 steps a round), the batched paper task at B =
1024 and 4096 (env versions 1 and 2), at the acceleration level and in a current, and the BlueROV2
fleet with thrusters at B = 4096 (``bench.py``'s); the paper task and the BlueROV2 fleet with sensor noise
at B = 1024 (the general path, a condition between the kernels). Each copy compiles its kernels on first
use (a minute or two each, cached in the scratch folder between runs with the same ``--scratch``).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import shutil
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _copy(src: Path, dest: Path) -> None:
    """The package at ``src`` as the package ``dest`` (its numba cache kept only if the sources match)."""
    if dest.exists():
        same = all(
            (dest / f.relative_to(src)).exists() and (dest / f.relative_to(src)).read_bytes() == f.read_bytes()
            for f in src.rglob("*.py")
        )
        if same:
            return
        shutil.rmtree(dest)
    shutil.copytree(src, dest, ignore=shutil.ignore_patterns("__pycache__"))


def _cases(pkg: str) -> dict[str, tuple]:
    """name -> (task, the random actions' amplitude, steps timed per round) for one copy of the package."""
    mod = importlib.import_module(pkg)
    task_mod = importlib.import_module(f"{pkg}.task")
    build = task_mod.FormationTask.build
    out = {"paper v3, B = 1 (one env)": (build("paper", 1, autoreset=True, env_version=3), 0.2, 200)}
    for version in (1, 2):
        for B in (1024, 4096):
            out[f"paper v{version}, B = {B}"] = (build("paper", B, autoreset=True, env_version=version), 0.2, 1)
    out["paper acceleration, B = 1024"] = (
        build("paper", 1024, autoreset=True, env_version=3, action_type="acceleration"),
        0.2,
        1,
    )
    cur = mod.Scenario.paper().replace(conditions=mod.Conditions(current=(0.2, -0.1, 0.0)))
    out["paper in a current, B = 1024"] = (task_mod.FormationTask(cur, num_envs=1024, autoreset=True), 0.2, 1)
    rov = mod.make_scenario("paper", vehicles="bluerov2_heavy", tau_max=130.0, disturbance="none")
    out["BlueROV2 thrusters, B = 4096"] = (task_mod.FormationTask(rov, num_envs=4096, autoreset=True), 0.05, 1)
    # the general path (a condition between the kernels: no fused step)
    noisy = mod.Conditions(noise_position=0.02, noise_velocity=0.01)
    out["paper with sensor noise, B = 1024"] = (
        task_mod.FormationTask(mod.Scenario.paper().replace(conditions=noisy), num_envs=1024, autoreset=True),
        0.2,
        1,
    )
    out["BlueROV2 thrusters with sensor noise, B = 1024"] = (
        task_mod.FormationTask(rov.replace(conditions=noisy), num_envs=1024, autoreset=True),
        0.05,
        1,
    )
    return out


def _relative(new: np.ndarray, old: np.ndarray) -> float:
    """The largest |new - old| / |old| of one step's entries (0 where both are equal, inf where they differ
    and old is 0 or only one is finite)."""
    a, b = np.asarray(new, float).ravel(), np.asarray(old, float).ravel()
    equal = (a == b) | (np.isnan(a) & np.isnan(b))
    if equal.all():
        return 0.0
    a, b = a[~equal], b[~equal]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.abs(a - b) / np.abs(b)
    return float(np.max(np.where(np.isfinite(r), r, np.inf)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("old", type=Path, help="a checkout of the older tree (its root folder)")
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--scratch", type=Path, default=Path(tempfile.gettempdir()) / "auv_step_ab")
    args = ap.parse_args()
    warnings.filterwarnings("ignore")  # (both copies register the same Gymnasium ids)
    args.scratch.mkdir(parents=True, exist_ok=True)
    _copy(args.old / "auv_formation_env", args.scratch / "afe_old")
    _copy(ROOT / "auv_formation_env", args.scratch / "afe_new")
    sys.path.insert(0, str(args.scratch))
    trees = {tag: _cases(f"afe_{tag}") for tag in ("old", "new")}
    runs: dict[tuple[str, str], list[float]] = {}
    same: dict[str, bool] = {}
    rel: dict[str, tuple[float, float]] = {}
    acts: dict[str, np.ndarray] = {}
    for name in trees["old"]:
        task, amp, _ = trees["old"][name]
        acts[name] = np.random.default_rng(0).uniform(-amp, amp, (4, task.num_envs, task.n_agents, 6))
        digests, steps = [], []
        for tag in trees:
            task = trees[tag][name][0]
            task.reset(seeds=list(range(task.num_envs)))
            h = hashlib.sha256()
            kept = []
            for k in range(30):
                r = task.step(acts[name][k % 4])
                h.update(r.obs.tobytes())
                h.update(r.reward.tobytes())
                kept.append((r.obs.copy(), r.reward.copy()))
            digests.append(h.hexdigest())
            steps.append(kept)
            runs[(tag, name)] = []
        same[name] = digests[0] == digests[1]
        rel[name] = tuple(  # the largest relative difference of an observation and of a reward
            max(_relative(new[j], old[j]) for old, new in zip(*steps, strict=True)) for j in (0, 1)
        )
    for k in range(args.rounds):
        for name in trees["old"]:
            for tag in trees:
                task, _, steps = trees[tag][name]
                a = acts[name][k % 4]
                t = time.perf_counter()
                for _ in range(steps):
                    task.step(a)
                runs[(tag, name)].append((time.perf_counter() - t) / steps)
    print(f"one process, {args.rounds} interleaved rounds; median ms per step")
    print(f"{'case':32s} {'old':>8s} {'new':>8s} {'new/old':>8s}  same bits  obs rel. diff  reward rel. diff")
    for name in trees["old"]:
        o, n = (1e3 * statistics.median(runs[(tag, name)]) for tag in ("old", "new"))
        print(
            f"{name:32s} {o:8.3f} {n:8.3f} {n / o:8.3f}  {str(same[name]):9s}  {rel[name][0]:13.1e}  {rel[name][1]:16.1e}"
        )


if __name__ == "__main__":
    main()
