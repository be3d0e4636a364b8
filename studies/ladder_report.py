"""The from-scratch ladder's report (``python -m studies.ladder_study report``): held-out episodes,
median and range over training seeds, learning curves. See :mod:`studies.ladder_study`."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from agents import BioinspiredSMC, ConventionalSMC
from agents.policy import load_policy
from auv_formation_env.envs.ladder import rung as get_rung
from auv_formation_env.envs.rollout import rollout_batch
from auv_formation_env.metrics import episode_metrics

from .ladder_runs import CHECKPOINTS, HELD_OUT, run_dir
from .reporting import (
    save_figure,
    write_between_markers,  # noqa: F401  (re-exported)
    write_blocks,
)
from .study_runs import read_meta, results_options, rung_options


def _episodes(scenario: str, make: Any, options: dict[str, Any]) -> dict[str, Any]:
    """Steady metrics (last quarter of each episode) of one policy on the held-out episodes."""
    eps = rollout_batch(scenario, make, list(HELD_OUT), **results_options(options))
    rms, tv, survived = [], [], []
    for ep in eps:
        lost = ep.termination_reason is not None
        survived.append(not lost)
        if lost:
            rms.append(float("inf"))
            tv.append(float("inf"))
            continue
        m = episode_metrics(ep, t0=0.75 * float(ep.t[-1]))
        rms.append(float(m["formation_pos_rms"]))
        tv.append(float(m["force_tv"]))
    return {
        "formation_pos_rms": float(np.mean(rms)),  # inf if any episode lost a vehicle
        "episode_rms": rms,
        "force_tv": float(np.mean(tv)),
        "survived": int(sum(survived)),
        "episodes": len(eps),
    }


def _curve(folder: Path) -> dict[str, list[float]]:
    path = folder / "learning_curve.csv"
    if not path.is_file():
        return {}
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if r["phase"] not in ("start",)]
    out = {k: [float(r[k]) for r in rows] for k in ("agent_steps", "wall_s", "formation_pos_rms", "force_tv")}
    wall, offset = out["wall_s"], 0.0
    for k in range(1, len(wall)):  # a resumed run's clock restarts at 0: make its wall time cumulative
        if wall[k] + offset < wall[k - 1]:
            offset = wall[k - 1]
        wall[k] += offset
    return out


def _summary(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}


def evaluate_rung(name: str) -> dict[str, Any]:
    """Every finished seed of a rung: its selected and final policy on the held-out episodes, and the
    bioinspired controller on the same episodes (at the rung's level, and at 100 Hz at the force level)."""
    r = get_rung(name)
    opts = rung_options(name)
    runs = []
    for folder in sorted((CHECKPOINTS / name).glob("seed_*")):
        meta = read_meta(folder)
        if meta.get("status") != "done":
            continue
        row: dict[str, Any] = {
            "seed": meta["seed"],
            "agent_steps": meta["agent_steps"],
            "wall_s": meta["wall_s"],
            "agent_steps_per_s": meta.get("agent_steps_per_s"),
            "selected_at": meta["best_eval_agent_steps"],
        }
        for which, path in (("selected", folder), ("final", folder / "final")):
            row[which] = _episodes(r.scenario, lambda env, p=path: load_policy(str(p), env), opts)
        row["curve"] = _curve(folder)
        runs.append(row)
    reference = {
        "bioinspired_rung_level": _episodes(r.scenario, BioinspiredSMC, opts),
        # the paper's controller as published: 100 Hz, force level, same initial poses
        "bioinspired_100hz": _episodes(r.scenario, BioinspiredSMC, r.options | {"dt": 0.01, "substeps": 1}),
        # the conventional SMC as the benchmark runs it: 100 Hz, force level, phi = 3 (docs/benchmark.md)
        "conventional_100hz": _episodes(
            r.scenario, lambda env: ConventionalSMC(env, phi=3.0), r.options | {"dt": 0.01, "substeps": 1}
        ),
    }
    return {"rung": name, "scenario": r.scenario, "target": r.target, "runs": runs, "reference": reference}


def _fmt(x: float) -> str:
    """A steady RMS for a table: ``lost`` (inf: a vehicle was lost), ``—`` (nan: not measured)."""
    if np.isnan(x):
        return "—"
    if not np.isfinite(x):
        return "lost"
    return f"{x:.1g}" if 0 < x < 0.001 else (f"{x:.3f}" if x < 10 else f"{x:.1f}")


def _tv(x: float) -> str:
    """A force TV [N/s] for a table."""
    return "lost" if not np.isfinite(x) else (f"{x:,.0f}" if x >= 10 else f"{x:.1f}")


def table(results: list[dict[str, Any]]) -> str:
    lines = [
        "| rung | target | seeds | selected: steady RMS [m], median (range) | all held-out survive | "
        "final: steady RMS [m], median (range) | force TV [N/s] (selected, median) | agent-steps | wall [s], median | "
        "bioinspired at the rung's level | bioinspired, 100 Hz force level | conventional (phi = 3), 100 Hz force level |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for res in results:
        runs = res["runs"]
        ref = res["reference"]
        if not runs:
            lines.append(f"| {res['rung']} | {res['target']:g} | 0 | not trained | | | | | | | | |")
            continue
        sel = _summary([x["selected"]["formation_pos_rms"] for x in runs])
        fin = _summary([x["final"]["formation_pos_rms"] for x in runs])
        surv = sum(x["selected"]["survived"] for x in runs)
        total = sum(x["selected"]["episodes"] for x in runs)
        tv = _summary([x["selected"]["force_tv"] for x in runs])
        wall = _summary([x["wall_s"] for x in runs])
        steps = max(x["agent_steps"] for x in runs)
        lines.append(
            f"| {res['rung']} | {res['target']:g} | {len(runs)} | {_fmt(sel['median'])} ({_fmt(sel['min'])}-"
            f"{_fmt(sel['max'])}) | {surv} of {total} | {_fmt(fin['median'])} ({_fmt(fin['min'])}-{_fmt(fin['max'])}) "
            f"| {_tv(tv['median'])} | {steps / 1e6:.0f} M | {wall['median']:.0f} | "
            f"{_fmt(ref['bioinspired_rung_level']['formation_pos_rms'])} "
            f"(TV {_tv(ref['bioinspired_rung_level']['force_tv'])}) | "
            f"{_fmt(ref['bioinspired_100hz']['formation_pos_rms'])} (TV {_tv(ref['bioinspired_100hz']['force_tv'])}) | "
            f"{_fmt(ref['conventional_100hz']['formation_pos_rms'])} (TV {_tv(ref['conventional_100hz']['force_tv'])}) |"
        )
    return "\n".join(lines)


def plot(results: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 2, figsize=(11, 2.6 * len(results)), squeeze=False)
    for row, res in zip(axes, results, strict=True):
        for ax, xkey, xlabel, scale in (
            (row[0], "agent_steps", "agent-steps [M]", 1e-6),
            (row[1], "wall_s", "wall time [min]", 1 / 60),
        ):
            for run in res["runs"]:
                c = run["curve"]
                if not c:
                    continue
                y = np.where(np.isfinite(c["formation_pos_rms"]), c["formation_pos_rms"], np.nan)
                ax.plot(np.asarray(c[xkey]) * scale, y, lw=1.2, label=f"seed {run['seed']}")
            ax.axhline(res["target"], color="k", ls="--", lw=0.8, label="target")
            ref = res["reference"]["bioinspired_100hz"]["formation_pos_rms"]
            if np.isfinite(ref):
                ax.axhline(ref, color="tab:red", ls=":", lw=1.0, label="bioinspired SMC, 100 Hz (held-out mean)")
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("steady RMS [m]")
            ax.set_title(f"{res['rung']}: evaluation episode (seed 0; gaps: a vehicle lost)", fontsize=9)
            ax.grid(alpha=0.3, which="both")
        row[0].legend(fontsize=7)
    save_figure(fig, path)


def report(rungs: list[str], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    results = [evaluate_rung(name) for name in rungs]
    md = [
        "# PPO from scratch on the task ladder",
        "",
        "Written by `python -m studies.ladder_study report`. Steady formation RMS over the last quarter of",
        f"each held-out episode (episode seeds {HELD_OUT[0]}-{HELD_OUT[-1]} of the rung's env; checkpoint",
        "selection saw only seed 0), averaged over the episodes of a run (`lost` if any lost a vehicle); median",
        "and range over the training seeds. *selected*: the checkpoint the run kept by its evaluation episode;",
        "*final*: the policy the run ended with. Reference controllers on the same initial poses.",
        "",
        table(results),
        "",
    ]
    (out / "ladder.md").write_text("\n".join(md))
    write_blocks("ladder_table", table(results))
    (out / "ladder.json").write_text(json.dumps(results, indent=1))
    plot(results, out / "ladder_curves.png")
    _select(results)
    print("\n".join(md))


def _select(results: list[dict[str, Any]]) -> None:
    """Each rung ships its median training seed (by the selected checkpoint's held-out RMS); the paper
    rung's is what ``load_policy("scratch")`` loads."""
    for res in results:
        runs = sorted(res["runs"], key=lambda x: x["selected"]["formation_pos_rms"])
        if not runs:
            continue
        med = runs[(len(runs) - 1) // 2]
        rule = "median held-out steady RMS over the training seeds"
        folder = run_dir(res["rung"], med["seed"])
        (folder.parent / "selected.json").write_text(
            json.dumps({"seed_folder": folder.name, "rule": rule}, indent=2) + "\n"
        )
        if res["rung"] == "paper":
            (CHECKPOINTS / "selected.json").write_text(
                json.dumps({"seed_folder": f"paper/{folder.name}", "rule": "the paper rung's " + rule}, indent=2) + "\n"
            )


ABLATIONS = Path(__file__).resolve().parent.parent / "docs" / "results" / "scratch" / "ablations"


def _at(curve: dict[str, list[float]], steps: float) -> float:
    """The evaluation at the last point at or before ``steps`` agent-steps (nan if the run stopped before)."""
    xs = np.asarray(curve["agent_steps"])
    if not len(xs) or xs[-1] < steps or xs[0] > steps:
        return float("nan")
    return float(np.asarray(curve["formation_pos_rms"])[np.flatnonzero(xs <= steps)[-1]])


def _span(steps: list[float]) -> str:
    """Agent-steps a run covered: ``12.0 M``, or ``9.5-14.5 M`` for a run resumed from another's model."""
    return f"{steps[-1] / 1e6:.1f} M" if steps[0] < 1e6 else f"{steps[0] / 1e6:.1f}-{steps[-1] / 1e6:.1f} M"


def ablation_table(folder: Path = ABLATIONS) -> str:
    """The pilot runs that chose the recipe (``index.json`` + each run's curve): what changed, and the
    evaluation episode's steady RMS at 8 M agent-steps, at its best and at its last evaluation."""
    index = json.loads((folder / "index.json").read_text())
    lines = [
        "| run | rung | velocity kernel | accel [m/s^2] | gamma | reward norm. | consensus kernel | smooth | "
        "agent-steps run | RMS at 8 M [m] | best RMS [m] (at M steps) | force TV there [N/s] | last RMS [m] | "
        "force TV, last [N/s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for run in index["runs"]:
        c = _curve(folder / run["name"])
        rms = np.asarray(c["formation_pos_rms"])
        k = int(np.argmin(rms))
        lines.append(
            f"| {run['name']} | {run['rung']} | {run['velocity_kernel']} | {run['accel']:g} | {run['gamma']:g} | "
            f"{'yes' if run['normalize_reward'] else 'no'} | {run['track_consensus']:g} | {run['smooth']:g} | "
            f"{_span(c['agent_steps'])} | {_fmt(_at(c, 8e6))} | {_fmt(rms[k])} ({c['agent_steps'][k] / 1e6:.1f}) | "
            f"{c['force_tv'][k]:.0f} | {_fmt(rms[-1])} | {c['force_tv'][-1]:.0f} |"
        )
    return "\n".join(lines)
