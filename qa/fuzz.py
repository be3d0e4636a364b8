"""Scenario fuzzing: mutate every preset's description and check the boundary holds.

``auv-formation fuzz --cases 5000`` draws that many mutations (seeded) of the
shipped presets' dicts (their files as written, preset form, and the paper in
the full form of ``Scenario.to_dict``): a field replaced by a hostile value
(None, empty containers, strings, bools, fractions, huge, tiny, non-finite and
ragged values), a field deleted, an unknown key added, or a number scaled by a
large factor. Each case either

* raises an error that names its field (``named_error``): a ValueError/TypeError
  whose message mentions a key on the mutated path and none of numpy's own
  phrasings, or
* builds an env that resets and steps with finite observations, rewards and
  infos (``accepted_finite``);

anything else is counted as ``unnamed_error``, ``non_finite`` or ``crash`` and
must be zero. ``tests/test_fuzz.py`` runs the same check under hypothesis.
"""

from __future__ import annotations

import copy
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: hostile replacement values
BAD_VALUES: tuple[Any, ...] = (
    None,
    [],
    {},
    "x",
    "",
    True,
    False,
    1.5,
    -1,
    0,
    1e308,
    -1e308,
    float("nan"),
    float("inf"),
    -float("inf"),
    10**9,
    10**20,
    2**70,
    1e-320,
    [None],
    [[1.0, 2.0]],
    [1.0] * 7,
    {"k": 1},
    [[None] * 6] * 4,
    [float("nan")] * 3,
)
#: numpy's and Python's own messages: an error that carries one was not caught at the boundary
UNNAMED = (
    "setting an array element",
    "ufunc",
    "unhashable type",
    "cannot unpack",
    "could not broadcast",
    "could not convert",
    "object of type",
    "NoneType' object",
    "unsupported operand",
    "not subscriptable",
    "index out of bounds",
    "int too large",
    "math range error",
    "has no len",
)
OUTCOMES = ("named_error", "accepted_finite", "unnamed_error", "non_finite", "crash")


def preset_dicts() -> dict[str, dict[str, Any]]:
    """Every shipped preset as the dict its file holds, and the paper in ``to_dict``'s full form."""
    from auv_formation_env.scenarios.scenario import _PRESET_DIR, Scenario

    out = {p.stem: tomllib.loads(p.read_text()) for p in sorted(Path(_PRESET_DIR).glob("*.toml"))}
    out["paper_full"] = Scenario.paper().to_dict()
    out["all_conditions"] = {**Scenario.paper().to_dict(), "conditions": ALL_CONDITIONS}
    return out


#: every field of ``[conditions]`` on (valid values), so that each one is fuzzed: paper_rough_sea predates some
ALL_CONDITIONS: dict[str, Any] = {
    "model_uncertainty": 0.2, "current": [0.3, -0.2, 0.05], "current_variation": 0.05,
    "current_time_constant": 10.0, "random_force": 5.0, "random_moment": 1.0, "random_time_constant": 2.0,
    "noise_position": 0.02, "noise_attitude": 0.005, "noise_velocity": 0.01, "delay_steps": 2,
    "packet_loss": 0.1, "rate_limit": 3000.0, "actuator_delay": 0.04,
}  # fmt: skip


def paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path to a value inside nested dicts and lists (subtrees included)."""
    found = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            found += paths(v, prefix + (k,))
    elif isinstance(node, list) and len(node) <= 8:  # long lists: their first rows stand for the rest
        for k, v in enumerate(node):
            found += paths(v, prefix + (k,))
    elif isinstance(node, list):
        for k in range(2):
            found += paths(node[k], prefix + (k,))
    return found


def _set(data: dict[str, Any], path: tuple[Any, ...], value: Any) -> None:
    node = data
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _delete(data: dict[str, Any], path: tuple[Any, ...]) -> None:
    node = data
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]


def mutate(base: dict[str, Any], rng: np.random.Generator) -> tuple[dict[str, Any], tuple[Any, ...], str]:
    """One mutation of ``base``: (the mutated dict, the path it touched, a description)."""
    data = copy.deepcopy(base)
    all_paths = paths(data)
    path = all_paths[int(rng.integers(len(all_paths)))]
    op = rng.choice(["replace", "replace", "replace", "delete", "unknown", "scale"])
    if op == "delete":
        _delete(data, path)
        return data, path, f"delete {path}"
    if op == "unknown":
        parent = path[:-1]
        node = data
        for k in parent:
            node = node[k]
        if isinstance(node, dict):
            node["no_such_field"] = 1
            return data, parent + ("no_such_field",), f"unknown key under {parent}"
        op = "replace"
    if op == "scale":
        node = data
        for k in path[:-1]:
            node = node[k]
        old = node[path[-1]]
        if isinstance(old, (int, float)) and not isinstance(old, bool):
            factor = float(rng.choice([-1.0, 0.0, 1e6, -1e6, 1e12, 1e-12]))
            node[path[-1]] = old * factor if isinstance(old, float) else int(old * factor)
            return data, path, f"scale {path} by {factor:g}"
        op = "replace"
    value = BAD_VALUES[int(rng.integers(len(BAD_VALUES)))]
    _set(data, path, copy.deepcopy(value))
    return data, path, f"set {path} = {value!r}"


def _finite_infos(infos: dict[str, dict[str, Any]]) -> bool:
    for info in infos.values():
        for v in info.values():
            if isinstance(v, np.ndarray) and v.dtype.kind == "f" and not np.isfinite(v).all():
                return False
            if isinstance(v, float) and not np.isfinite(v):
                return False
    return True


def run_case(data: dict[str, Any], path: tuple[Any, ...], steps: int = 3) -> tuple[str, str]:
    """(outcome, detail) of one mutated description; see the module docstring."""
    from auv_formation_env import parallel_env
    from auv_formation_env.scenarios.scenario import Scenario

    try:
        env = parallel_env(Scenario.from_dict(data))
        obs, _ = env.reset(seed=0)
        rng = np.random.default_rng(0)
        finite = all(np.isfinite(o).all() for o in obs.values())
        for _ in range(steps):
            if not env.agents:
                break
            act = {a: rng.uniform(-1, 1, 6).astype(np.float32) for a in env.agents}
            obs, rew, _, _, infos = env.step(act)
            finite &= all(np.isfinite(o).all() for o in obs.values())
            finite &= all(np.isfinite(r) for r in rew.values()) and _finite_infos(infos)
        return ("accepted_finite", "") if finite else ("non_finite", "")
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        keys = [str(k) for k in path if isinstance(k, str)]
        names_field = not keys or any(k.lower() in msg.lower() for k in keys)
        if names_field and not any(u in msg for u in UNNAMED):
            return "named_error", msg
        return "unnamed_error", f"{type(exc).__name__}: {msg}"
    except Exception as exc:  # noqa: BLE001 - anything else escaped the boundary
        return "crash", f"{type(exc).__name__}: {exc}"


def fuzz(cases: int, seed: int = 0, quiet: bool = False) -> dict[str, Any]:
    """Run ``cases`` mutations; return the counts by outcome and the first examples of each failure."""
    bases = preset_dicts()
    names = sorted(bases)
    rng = np.random.default_rng(seed)
    counts: Counter[str] = Counter()
    examples: dict[str, list[str]] = {}
    start = time.perf_counter()
    for k in range(cases):
        name = names[int(rng.integers(len(names)))]
        data, path, what = mutate(bases[name], rng)
        outcome, detail = run_case(data, path)
        counts[outcome] += 1
        if outcome not in ("named_error", "accepted_finite"):
            examples.setdefault(outcome, [])
            if len(examples[outcome]) < 10:
                examples[outcome].append(f"{name}: {what} -> {detail}")
        if not quiet and (k + 1) % 500 == 0:
            print(f"  {k + 1} cases, {dict(counts)}", file=sys.stderr)
    return {
        "cases": cases,
        "seed": seed,
        "counts": {o: counts.get(o, 0) for o in OUTCOMES},
        "examples": examples,
        "wall_s": round(time.perf_counter() - start, 1),
    }


def fuzz_markdown(result: dict[str, Any]) -> str:
    """The counts of a run as the README's Reliability table."""
    c = result["counts"]
    return (
        f"Written by `auv-formation fuzz --cases {result['cases']} --seed {result['seed']}`.\n\n"
        "| cases | named error | accepted, finite run | unnamed error | non-finite | crash | wall |\n"
        "|---|---|---|---|---|---|---|\n"
        f"| {result['cases']:,} | {c['named_error']:,} | {c['accepted_finite']:,} | {c['unnamed_error']:,} | "
        f"{c['non_finite']:,} | {c['crash']:,} | {result['wall_s']:.0f} s |\n"
    )
