"""The fuzz families' guarded runner: each family's cases in a child process under a memory cap, with a
time limit per case, so that a hang or a blow-up is one counted case (``auv-formation fuzz``)."""

from __future__ import annotations

import signal
import sys
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

from .fuzz_checkpoint import checkpoint_case
from .fuzz_families import (
    FAMILIES,
    GOOD,
    OUTCOMES,
    SKIPPED_WITHOUT_RL,
    _Hang,
    file_case,
    has_sb3,
    lifecycle_case,
    scenario_case,
)

#: the limits of one case: seconds, and bytes of address space of the child process
CASE_SECONDS = 10
MEMORY_BYTES = 3 << 30

CASES: dict[str, Callable[[np.random.Generator], tuple[str, Callable[[], tuple[str, str]]]]] = {
    "scenario": scenario_case,
    "file": file_case,
    "lifecycle": lifecycle_case,
    "checkpoint": checkpoint_case,
}


def run_one(family: str, seed: int, k: int) -> tuple[str, str, str]:
    """(outcome, description, detail) of case ``k`` of ``family`` (each case its own generator)."""
    rng = np.random.default_rng([seed, FAMILIES.index(family), k])
    what, classify = CASES[family](rng)
    outcome, detail = classify()
    return outcome, what, detail


# ---------------------------------------------------------------------------------------------------
# the guarded runner
# ---------------------------------------------------------------------------------------------------
def _child(family: str, seed: int, start: int, cases: int, conn: Any) -> None:
    import resource
    import warnings

    warnings.simplefilter("ignore")
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = MEMORY_BYTES if hard == resource.RLIM_INFINITY else min(MEMORY_BYTES, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))

    def alarm(signum: int, frame: Any) -> None:
        raise _Hang()

    signal.signal(signal.SIGALRM, alarm)
    for k in range(start, cases):
        conn.send(("start", k))
        signal.setitimer(signal.ITIMER_REAL, CASE_SECONDS)
        try:
            result = run_one(family, seed, k)
        except _Hang:
            result = ("hang", "", "")
        except MemoryError:
            result = ("memory", "", "")
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        conn.send(("done", k, result))
    conn.send(("end",))


def warm_up() -> float:
    """Compile, untimed and before the children fork, the kernels every fuzzed preset uses (seconds).

    A fresh install compiles each kernel configuration once (15 s to minutes). Inside a 10 s case that
    reads as a ``hang``, and the child is stopped before the compiled kernel is cached, so every later
    case of that configuration would hang too. Forked children inherit what the parent compiled."""
    from auv_formation_env import parallel_env
    from auv_formation_env.scenarios.scenario import Scenario

    from .fuzz import preset_dicts

    t0 = time.perf_counter()
    for data in preset_dicts().values():
        env = parallel_env(Scenario.from_dict(data))
        env.reset(seed=0)
        for _ in range(2):
            env.step({a: np.zeros(env.action_space(a).shape, dtype=np.float32) for a in env.agents})
    return time.perf_counter() - t0


def run_family(family: str, cases: int, seed: int = 0, quiet: bool = False) -> dict[str, Any]:
    """Run ``cases`` cases of ``family`` in a guarded child process (restarted after a case that killed
    it, which counts as ``memory`` if the child died of its memory cap, else ``crash``), after
    :func:`warm_up` where the family builds envs."""
    import multiprocessing as mp

    if family in ("scenario", "file", "lifecycle"):
        warm = warm_up()
        if not quiet:
            print(f"  {family}: kernels compiled in {warm:.0f} s (before the timed cases)", file=sys.stderr)

    ctx = mp.get_context("fork")
    counts: Counter[str] = Counter()
    examples: dict[str, list[str]] = {}
    start, t0 = 0, time.perf_counter()
    while start < cases:
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_child, args=(family, seed, start, cases, child), daemon=True)
        proc.start()
        child.close()
        current = start
        while True:
            try:
                msg = parent.recv()
            except EOFError:  # the child died inside case `current`
                proc.join()
                _count(counts, examples, "memory" if proc.exitcode in (-9, 1) else "crash", f"case {current}", "")
                start = current + 1
                break
            if msg[0] == "start":
                current = msg[1]
            elif msg[0] == "done":
                outcome, what, detail = msg[2]
                _count(counts, examples, outcome, f"case {msg[1]}: {what}", detail)
                if not quiet and (msg[1] + 1) % 200 == 0:
                    print(f"  {family}: {msg[1] + 1} cases, {dict(counts)}", file=sys.stderr)
            else:
                proc.join()
                start = cases
                break
    return {
        "family": family,
        "cases": cases,
        "seed": seed,
        "counts": {o: counts.get(o, 0) for o in OUTCOMES},
        "examples": examples,
        "wall_s": round(time.perf_counter() - t0, 1),
        "skipped": [] if has_sb3() or family not in ("scenario", "lifecycle") else [SKIPPED_WITHOUT_RL],
    }


def _count(counts: Counter[str], examples: dict[str, list[str]], outcome: str, what: str, detail: str) -> None:
    counts[outcome] += 1
    if outcome not in GOOD:
        examples.setdefault(outcome, [])
        if len(examples[outcome]) < 10:
            examples[outcome].append(f"{what} -> {detail}"[:600])


def families_markdown(results: list[dict[str, Any]], command: str) -> str:
    """The README's Reliability table: one row per family."""
    lines = [
        f"Written by `{command}`.",
        "",
        "| family | cases | named error | accepted, finite | upstream | unnamed error | non-finite | hang | memory "
        "| code ran | bad input accepted | crash | wall |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        c = r["counts"]
        lines.append(
            f"| {r['family']} | {r['cases']:,} | "
            + " | ".join(f"{c[o]:,}" for o in OUTCOMES)
            + f" | {r['wall_s']:.0f} s |"
        )
    return "\n".join(lines) + "\n"
