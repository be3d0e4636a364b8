"""The IPPO vs MAPPO report (``python -m studies.marl_study report``): table, curves, every run's JSON.

Aggregation follows the rliable protocol for one task: the interquartile mean
(the 25 %-trimmed mean) over training seeds, with 95 % percentile-bootstrap
confidence intervals over the seeds, and the probability of improvement
``P(MAPPO run < IPPO run)`` (lower RMS is better) with its bootstrap interval.
scipy's ``stats.bootstrap`` and ``trim_mean`` compute them; rliable itself is not
used because its last release (1.2) needs ``arch < 8``, which fails to import with
pandas 3 (and over one task its stratified bootstrap is this plain one).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from agents import BioinspiredSMC
from agents.policy import load_policy
from auv_formation_env import parallel_env
from auv_formation_env.envs.ladder import RUNG_OPTIONS
from auv_formation_env.envs.rollout import rollout, rollout_batch
from auv_formation_env.scenarios.scenario import make_scenario
from baselines.evaluation import steady_metrics

from .marl_runs import CRITICS, HELD_OUT, RECIPES, SCENARIOS, run_dir
from .report import HELD_OUT as PAPER_HELD_OUT
from .reporting import write_blocks
from .stats import iqm_ci, probability_of_improvement
from .study_runs import RESULTS_VERSION, results_options

#: an evaluation that lost a vehicle counts as this steady RMS [m] in the aggregates (and is reported)
FAILED_RMS = 10.0
LABELS = {"ippo": "IPPO (local critic)", "mappo": "MAPPO (centralised critic)"}


def read_curve(folder: Path) -> list[dict[str, Any]]:
    with (folder / "learning_curve.csv").open() as f:
        rows = list(csv.DictReader(f))
    return [
        {
            "agent_steps": int(r["agent_steps"]),
            "phase": r["phase"],
            "formation_pos_rms": float(r["formation_pos_rms"]),
            "force_tv": float(r["force_tv"]),
        }
        for r in rows
    ]


def _steady(ep: Any, duration: float) -> dict[str, float]:
    """The last quarter's RMS and force TV (inf if a vehicle was lost), as the training evaluates."""
    m = steady_metrics(ep, t0=0.75 * duration)
    return {"formation_pos_rms": float(m["formation_pos_rms"]), "force_tv": float(m["force_tv"])}


def env_options(recipe: str) -> dict[str, Any]:
    """The env options of a recipe's evaluations: the acceleration level (cloned), or the ladder's rung
    defaults (scratch: 20 Hz, 4 m/s^2 and 1 rad/s^2), at the results' version 2."""
    if recipe == "cloned":
        return results_options({"action_type": "acceleration"})
    return {**RUNG_OPTIONS, "env_version": RESULTS_VERSION}


def held_out(make: Any, scenario: str, recipe: str = "cloned") -> list[dict[str, float]]:
    """The steady metrics (last quarter) of ``make(env)`` on the held-out episodes (seeds 1-4). The paper
    scenario starts every episode the same: its held-out episodes randomise the initial poses (+-3 m,
    +-0.1 rad, as ``studies.report``'s and the paper rung's); ring6 randomises its own (+-2 m, +-0.1 rad)."""
    sc = make_scenario(scenario, **(PAPER_HELD_OUT if scenario == "paper" else {}))
    eps = rollout_batch(sc, make, list(HELD_OUT), **env_options(recipe))
    return [_steady(ep, sc.duration) for ep in eps]


def _capped(x: list[float]) -> np.ndarray:
    return np.minimum(np.asarray(x, dtype=float), FAILED_RMS)


def report(scenarios: list[str], out: Path, reps: int = 2000, recipe: str = "cloned") -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    checkpoints = RECIPES[recipe][1]
    runs: list[dict[str, Any]] = []
    summary: dict[str, Any] = {}
    for key in scenarios:
        name = SCENARIOS[key]
        duration = make_scenario(name).duration
        label = "bioinspired" if recipe == "cloned" else "bioinspired, at the recipe's 20 Hz and 4 m/s^2"
        refs = {label: held_out(lambda env: BioinspiredSMC(env), name, recipe)}
        if recipe == "cloned":
            refs["start (generalist actor)"] = held_out(lambda env: load_policy("generalist", env), name)
        else:  # the controller at its own rate (100 Hz) and the actuator's full range, on the same poses
            refs["bioinspired, 100 Hz, full actuator range"] = held_out(lambda env: BioinspiredSMC(env), name)
        env0 = parallel_env(name, **env_options("cloned"))  # (the controller at its own 100 Hz, full range)
        bio_curve = _steady(rollout(env0, BioinspiredSMC(env0), seed=0), duration)["formation_pos_rms"]
        per_algo: dict[str, dict[str, Any]] = {}
        for algo in CRITICS:
            seeds = sorted(int(p.name.split("_")[1]) for p in (checkpoints / key / algo).glob("seed_*"))
            rows = []
            for s in seeds:
                folder = run_dir(key, algo, s, recipe)
                meta = json.loads((folder / "meta.json").read_text())
                if meta.get("status") != "done":
                    continue
                curve = read_curve(folder)
                ho = held_out(lambda env, f=folder: load_policy(str(f), env), name, recipe)
                row = {
                    "scenario": key,
                    "algo": algo,
                    "seed": s,
                    "wall_s": meta.get("wall_s"),
                    "agent_steps": meta.get("agent_steps"),
                    "best_eval_agent_steps": meta.get("best_eval_agent_steps"),
                    "held_out": ho,
                    "held_out_rms": float(np.mean([h["formation_pos_rms"] for h in ho])),
                    "final_eval_rms": curve[-1]["formation_pos_rms"],
                    "late_eval_rms": float(np.mean([c["formation_pos_rms"] for c in curve[-5:-1]])),
                    "curve": curve,
                }
                rows.append(row)
                runs.append(row)
            per_algo[algo] = {"rows": rows}
        entry: dict[str, Any] = {
            "scenario": name,
            "duration": duration,
            "bioinspired_eval_episode_rms": bio_curve,
            "references_held_out_rms": {
                k: float(np.mean([h["formation_pos_rms"] for h in v])) for k, v in refs.items()
            },
        }
        for algo, d in per_algo.items():
            rows = d["rows"]
            if not rows:
                continue
            entry[algo] = {
                "seeds": [r["seed"] for r in rows],
                "held_out_rms_iqm_ci": iqm_ci(_capped([r["held_out_rms"] for r in rows]), reps),
                "final_eval_rms_iqm_ci": iqm_ci(_capped([r["final_eval_rms"] for r in rows]), reps),
                "late_eval_rms_iqm_ci": iqm_ci(_capped([r["late_eval_rms"] for r in rows]), reps),
                "held_out_rms_median": float(np.median([r["held_out_rms"] for r in rows])),
                "held_out_rms_range": [
                    float(min(r["held_out_rms"] for r in rows)),
                    float(max(r["held_out_rms"] for r in rows)),
                ],
                "failed_held_out_episodes": int(
                    sum(np.isinf(h["formation_pos_rms"]) for r in rows for h in r["held_out"])
                ),
                "wall_s_median": float(np.median([r["wall_s"] for r in rows])),
            }
        if all(per_algo[a]["rows"] for a in CRITICS):
            m = {a: _capped([r["held_out_rms"] for r in per_algo[a]["rows"]]) for a in CRITICS}
            late = {a: _capped([r["late_eval_rms"] for r in per_algo[a]["rows"]]) for a in CRITICS}
            entry["p_mappo_better_held_out"] = probability_of_improvement(m["mappo"], m["ippo"], reps)
            entry["p_mappo_better_late_eval"] = probability_of_improvement(late["mappo"], late["ippo"], reps)
        summary[key] = entry
    (out / "marl.json").write_text(json.dumps({"summary": summary, "runs": runs}, indent=1))
    table = markdown(summary, recipe)
    (out / "marl.md").write_text(table)
    if recipe == "scratch":  # the documentation shows the from-scratch tables as written here
        write_blocks("marl_scratch_table", table)
    figure(summary, runs, out / "marl_curves.png", reps, recipe)
    return summary


def _fmt(t: tuple[float, float, float] | list[float]) -> str:
    return f"{t[0]:.3f} [{t[1]:.3f}, {t[2]:.3f}]"


def markdown(summary: dict[str, Any], recipe: str = "cloned") -> str:
    start = (
        "started from the generalist actor"
        if recipe == "cloned"
        else "from scratch: no cloning, version-2 reward, 20 Hz, acceleration level at 4 m/s^2"
    )
    lines = [
        f"IPPO vs MAPPO: the same shared actor ({start}), the same env, budget and "
        "PPO settings; only the critic's input differs. IQM over training seeds [95 % percentile-bootstrap CI]; "
        "steady formation RMS [m] over the last quarter of the episode (lower is better); a lost vehicle counts "
        f"{FAILED_RMS:g} m. `python -m studies.marl_study report --recipe {recipe}` writes this file.",
        "",
        "| scenario | critic | seeds | held-out episodes (seeds 1-4: other initial poses), selected checkpoint | "
        "eval episode, last 4 evaluations | eval episode, final model | median wall time per run [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in summary.values():
        for algo in CRITICS:
            if algo not in e:
                continue
            a = e[algo]
            lines.append(
                f"| {e['scenario']} | {LABELS[algo]} | {len(a['seeds'])} | {_fmt(a['held_out_rms_iqm_ci'])} | "
                f"{_fmt(a['late_eval_rms_iqm_ci'])} | {_fmt(a['final_eval_rms_iqm_ci'])} | {a['wall_s_median']:.0f} |"
            )
    lines += ["", "| scenario | reference on the held-out episodes | steady RMS [m] |", "|---|---|---|"]
    for e in summary.values():
        for k, v in e["references_held_out_rms"].items():
            lines.append(f"| {e['scenario']} | {k} | {v:.3f} |")
    lines += [
        "",
        "| scenario | P(MAPPO run beats IPPO run), held-out | P(...), last 4 evaluations |",
        "|---|---|---|",
    ]
    for e in summary.values():
        if "p_mappo_better_held_out" in e:
            lines.append(
                f"| {e['scenario']} | {_fmt(e['p_mappo_better_held_out'])} | {_fmt(e['p_mappo_better_late_eval'])} |"
            )
    return "\n".join(lines) + "\n"


def figure(summary: dict[str, Any], runs: list[dict[str, Any]], path: Path, reps: int, recipe: str = "cloned") -> None:
    from .reporting import pyplot, save_figure

    plt = pyplot()
    keys = list(summary)
    fig, axes = plt.subplots(1, len(keys), figsize=(6.0 * len(keys), 4.2), squeeze=False)
    for ax, key in zip(axes[0], keys, strict=True):
        e = summary[key]
        for algo, color in (("ippo", "tab:blue"), ("mappo", "tab:red")):
            rows = [r for r in runs if r["scenario"] == key and r["algo"] == algo]
            if not rows:
                continue
            steps = np.array([c["agent_steps"] for c in rows[0]["curve"]])
            y = np.array([_capped([c["formation_pos_rms"] for c in r["curve"]]) for r in rows])  # [seeds, T]
            mid, lo, hi = np.array([iqm_ci(y[:, t], reps) for t in range(y.shape[1])]).T
            ax.plot(steps / 1e6, mid, color=color, label=f"{LABELS[algo]}, IQM of {len(rows)} seeds")
            ax.fill_between(steps / 1e6, lo, hi, color=color, alpha=0.2)
        ax.axhline(e["bioinspired_eval_episode_rms"], color="k", ls="--", lw=1, label="bioinspired SMC (100 Hz)")
        if recipe == "cloned":  # (the critic warm-up of the cloned start)
            ax.axvline(0.25, color="grey", ls=":", lw=1)
            ax.text(0.26, 0.02, "actor released", transform=ax.get_xaxis_transform(), fontsize=7, va="bottom")
        else:
            ax.set_yscale("log")
        ax.set_title(f"{e['scenario']}: evaluation episode (seed 0)")
        ax.set_xlabel("agent-steps [M]")
        ax.set_ylabel("steady formation RMS [m] (last quarter)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    fig.suptitle("IPPO vs MAPPO: IQM over training seeds, 95 % bootstrap CI", fontsize=10)
    save_figure(fig, path)
