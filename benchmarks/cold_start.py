"""Cold start: the first use on a machine, with numba's cache empty, then the same again with it warm.

``python benchmarks/cold_start.py [--main-job]`` runs, each in a fresh Python process with its own
empty ``NUMBA_CACHE_DIR``: a library user's first ``gym.make("AUVFormation-v3")``, ``reset`` and
1,000 steps (the time split into the import, make + reset, the first step and the other 999), then the
same process again on the now warm cache; with ``--main-job`` also ``auv-formation`` (the paper
scenario with both controllers) cold and warm; ``--kernels`` instead prints numba's compile time per kernel
of a cold first use. Nearly all of a cold start is numba compiling the
kernels a configuration needs (docs/speed.md, "Cold start").
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

FIRST_USE = r"""
import json, time
t0 = time.perf_counter()
import gymnasium as gym
import numpy as np
import auv_formation_env
t1 = time.perf_counter()
env = gym.make("AUVFormation-v3")
env.reset(seed=0)
t2 = time.perf_counter()
a = np.zeros(env.action_space.shape, np.float32)
env.step(a)
t3 = time.perf_counter()
for _ in range(999):
    _, _, term, trunc, _ = env.step(a)
    if term or trunc:
        env.reset()
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "make_reset": t2 - t1, "first_step": t3 - t2, "steps_999": t4 - t3}))
"""


KERNELS = r"""
import json, time
from numba.core import event
rec = event.RecordingListener()
event.register("numba:compile", rec)
import gymnasium as gym
import numpy as np
import auv_formation_env
env = gym.make("AUVFormation-v3")
env.reset(seed=0)
env.step(np.zeros(env.action_space.shape, np.float32))
starts, took = {}, {}
for ts, ev in rec.buffer:  # (nested: a kernel's time includes the kernels it compiles inside it)
    key = (ev.data["dispatcher"].py_func.__qualname__, str(ev.data.get("args")))
    if ev.is_start:
        starts[key] = ts
    else:
        took[key[0]] = took.get(key[0], 0.0) + ts - starts.pop(key)
print(json.dumps(took))
"""


def _env(cache: str, tree: str | None) -> dict[str, str]:
    """A fresh process's environment: its own numba cache and, with ``tree``, that checkout's packages
    (the processes run in the cache's folder, so that the working directory's copy does not win)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "AUV_FORMATION_QUIET": "1"}
    if tree:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (tree, env.get("PYTHONPATH"))))
    return env


def compile_times(cache: str) -> dict[str, float]:
    """Seconds numba spent compiling each kernel of the first ``gym.make`` + reset + step (empty cache)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "AUV_FORMATION_QUIET": "1"}
    out = subprocess.run([sys.executable, "-c", KERNELS], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def first_use(cache: str, tree: str | None = None) -> dict[str, float]:
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", FIRST_USE], env=_env(cache, tree), cwd=os.path.dirname(cache), capture_output=True,
        text=True, check=True,
    )  # fmt: skip
    wall = time.perf_counter() - t
    return {**json.loads(out.stdout.strip().splitlines()[-1]), "process": wall}


def main_job(cache: str, out: str, tree: str | None = None) -> float:
    t = time.perf_counter()
    cmd = [sys.executable, "-c", "import sys; from studies.cli import main; sys.exit(main())", "--out", out, "--quiet"]
    subprocess.run(cmd, env=_env(cache, tree), cwd=os.path.dirname(cache), capture_output=True, check=True)
    return time.perf_counter() - t


def against(old: str, pairs: int, with_job: bool) -> None:
    """Cold first uses (and main jobs) of the checkout ``old`` and of this tree, alternating in pairs."""
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start")
    print(f"cold (empty cache), alternating {pairs} times: {old} (old) and this tree (new)")
    print(f"{'gym.make + 1,000 steps':24s} {'import':>7s} {'make+reset':>11s} {'1st step':>9s} {'process':>8s}")
    rows: dict[str, list[float]] = {"old": [], "new": []}
    jobs: dict[str, list[float]] = {"old": [], "new": []}
    for _ in range(pairs):
        for tag, tree in (("old", old), ("new", None)):
            with tempfile.TemporaryDirectory() as tmp:
                r = first_use(os.path.join(tmp, "numba"), tree)
                rows[tag].append(r["process"])
                print(
                    f"{tag:24s} {r['import']:6.1f}s {r['make_reset']:10.1f}s {r['first_step']:8.1f}s {r['process']:7.1f}s"
                )
                if with_job:
                    jobs[tag].append(main_job(os.path.join(tmp, "job"), os.path.join(tmp, "results"), tree))
    print("first use, process: old " + ", ".join(f"{x:.1f}" for x in rows["old"]) + " s; new "
          + ", ".join(f"{x:.1f}" for x in rows["new"]) + " s")  # fmt: skip
    if with_job:
        print("main job, cold:     old " + ", ".join(f"{x:.1f}" for x in jobs["old"]) + " s; new "
              + ", ".join(f"{x:.1f}" for x in jobs["new"]) + " s")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--main-job", action="store_true", help="also time `auv-formation` cold and warm")
    ap.add_argument("--kernels", action="store_true", help="instead: numba's compile time per kernel, cold")
    ap.add_argument("--against", metavar="OLD", help="instead: alternate cold starts with the checkout OLD")
    ap.add_argument("--pairs", type=int, default=2, help="with --against: how many old/new pairs")
    args = ap.parse_args()
    if args.against:
        against(os.path.abspath(args.against), args.pairs, args.main_job)
        return
    if args.kernels:
        with tempfile.TemporaryDirectory() as tmp:
            took = compile_times(os.path.join(tmp, "numba"))
        print("numba compile time per kernel, first gym.make + reset + step (nested: includes inner kernels)")
        for name, sec in sorted(took.items(), key=lambda kv: -kv[1])[:8]:
            print(f"  {name:40s} {sec:6.1f} s")
        return
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start")
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "numba")
        print(
            f"{'gym.make + 1,000 steps':24s} {'import':>7s} {'make+reset':>11s} {'1st step':>9s} {'999 steps':>10s} {'process':>8s}"
        )
        for label in ("cold (empty cache)", "warm"):
            r = first_use(cache)
            print(
                f"{label:24s} {r['import']:6.1f}s {r['make_reset']:10.1f}s {r['first_step']:8.1f}s "
                f"{r['steps_999']:9.2f}s {r['process']:7.1f}s"
            )
        if args.main_job:
            job_cache = os.path.join(tmp, "numba_job")
            for label in ("cold (empty cache)", "warm"):
                print(f"main job, {label:19s} {main_job(job_cache, os.path.join(tmp, 'results')):6.1f} s")


if __name__ == "__main__":
    main()
