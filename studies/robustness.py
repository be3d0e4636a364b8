"""Monte Carlo robustness evaluation: policies x imperfect conditions x seeds, in parallel processes.

``auv-formation robust`` runs every chosen policy (reference controllers and RL
checkpoints) on a scenario under each chosen condition for several seeds (the
seed draws the initial poses, the perturbed plant and every random process)
and writes ``robustness.md`` / ``robustness.json`` (mean and standard deviation
of each metric over the seeds, and how many runs failed) and ``robustness.png``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from agents import make_policy
from agents.registry import policy_env_options
from auv_formation_env.scenarios.conditions import Conditions

from .reporting import fmt_pm, pyplot, save_figure
from .study_runs import results_options

#: named condition levels of the robustness table (each switches one imperfection on)
CONDITION_LEVELS: dict[str, tuple[str, Conditions]] = {
    "ideal": ("none (the paper)", Conditions()),
    "uncertainty": ("plant parameters ±30 % of nominal", Conditions(model_uncertainty=0.3)),
    "current": (
        "current (0.5, 0.3, 0) m/s + 0.1 m/s Gauss-Markov",
        Conditions(current=(0.5, 0.3, 0.0), current_variation=0.1),
    ),
    "loads": ("random loads 10 N / 2 N m (Gauss-Markov, 2 s)", Conditions(random_force=10.0, random_moment=2.0)),
    "noise": (
        "measurement noise 5 cm / 0.01 rad / 0.02 m/s",
        Conditions(noise_position=0.05, noise_attitude=0.01, noise_velocity=0.02),
    ),
    "delay": ("communication delay 5 steps (50 ms)", Conditions(delay_steps=5)),
    "loss": ("packet loss 30 % (hold last)", Conditions(packet_loss=0.3)),
    "rate": ("actuator rate limit 3000 N/s", Conditions(rate_limit=3000.0)),
}

#: the same imperfections at the scale of a 13.5 kg BlueROV2-class vehicle at dt = 0.02 s (its
#: thrusters give ~130 N of surge and ~20-40 N m of moment; the paper-scale levels above ask for
#: more than that: a 0.58 m/s current on top of 0.5 m/s cruise is beyond its thrust)
SMALL_VEHICLE_LEVELS: dict[str, tuple[str, Conditions]] = CONDITION_LEVELS | {
    "ideal": ("none", Conditions()),
    "current": (
        "current (0.2, 0.1, 0) m/s + 0.05 m/s Gauss-Markov",
        Conditions(current=(0.2, 0.1, 0.0), current_variation=0.05),
    ),
    "loads": ("random loads 2 N / 0.1 N m (Gauss-Markov, 2 s)", Conditions(random_force=2.0, random_moment=0.1)),
    "delay": ("communication delay 3 steps (60 ms at 0.02 s)", Conditions(delay_steps=3)),
    "rate": ("force rate limit 500 N/s", Conditions(rate_limit=500.0)),
}  # (uncertainty, noise and loss as at the paper's scale)
#: the condition level sets by name (``auv-formation robust --levels``)
LEVEL_SETS: dict[str, dict[str, tuple[str, Conditions]]] = {"paper": CONDITION_LEVELS, "small": SMALL_VEHICLE_LEVELS}

REFERENCE_POLICIES = ("bioinspired", "smc", "smc_phi3")
METRICS = ("formation_pos_rms", "formation_pos_final", "consensus_pos_rms", "force_tv", "force_effort", "attitude_rms")


def _one_thread() -> None:
    """Worker initialiser: one process per core, so torch (RL policies) must not spawn threads of its own.

    torch reads OMP_NUM_THREADS when it is imported (only RL policies import it);
    a torch the parent had already imported, and the fork inherited, is set directly.
    """
    os.environ["OMP_NUM_THREADS"] = "1"
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _run_cell(job: tuple[Any, ...]) -> list[dict[str, Any]]:
    """One (condition, policy) cell: every seed's episode in one batched rollout (in a worker process).

    The batched rollout gives each seed the episode a one-at-a-time rollout gives it (tested), so the
    table does not depend on how the work is split.
    """
    from auv_formation_env.envs.rollout import rollout_batch
    from auv_formation_env.metrics import episode_metrics
    from auv_formation_env.scenarios.scenario import make_scenario

    scenario, cond_name, cond, policy, seeds, init_pos, init_att = job
    sc = make_scenario(scenario)
    sc = sc.replace(conditions=cond, init_pos_noise=init_pos, init_att_noise=init_att)
    start = time.perf_counter()
    # each policy at its own interface (action level and scale, decision period, smoothness options); a
    # communication delay is a time: at another decision period it is the same time in that period's steps
    opts = results_options(policy_env_options(policy))
    if "dt" in opts and cond.delay_steps and not np.isclose(opts["dt"], sc.dt):
        sc = sc.replace(
            conditions=dataclasses.replace(cond, delay_steps=max(1, round(cond.delay_steps * sc.dt / opts["dt"])))
        )
    episodes = rollout_batch(sc, lambda env: make_policy(policy, env), seeds, **opts)
    wall = (time.perf_counter() - start) / len(seeds)
    rows = []
    for seed, ep in zip(seeds, episodes, strict=True):
        row: dict[str, Any] = {"condition": cond_name, "policy": policy, "seed": seed}
        row["failed"] = ep.termination_reason is not None
        row["termination_reason"] = ep.termination_reason
        if row["failed"]:
            row.update({k: float("nan") for k in METRICS})
        else:
            m = episode_metrics(ep, t0=sc.duration / 2)
            row.update({k: float(m[k]) for k in METRICS})
        row["wall_s"] = wall  # the cell's wall time per episode
        rows.append(row)
    return rows


def _run_on_ray(jobs: list[tuple[Any, ...]], address: str, workers: int, quiet: bool) -> list[dict[str, Any]]:
    """Every cell as one Ray task (one CPU each); rows in the order of ``jobs``."""
    from .study_runs import map_on_ray

    return [row for rows in map_on_ray(_run_cell, jobs, address, workers, quiet, "cells") for row in rows]


def run_robustness(
    out: Path,
    policies: list[str],
    conditions: list[str],
    seeds: int = 8,
    scenario: str = "paper",
    workers: int | None = None,
    init_pos_noise: float = 1.0,
    init_att_noise: float = 0.05,
    quiet: bool = False,
    ray_address: str | None = None,
    levels: str = "paper",
) -> dict[str, Any]:
    """Run the Monte Carlo study and write table, JSON and figure into ``out``.

    ``levels``: the condition levels, :data:`LEVEL_SETS` (``"paper"``: at the paper vehicle's scale;
    ``"small"``: at a BlueROV2-class vehicle's).

    ``ray_address``: run the cells as Ray tasks, on the cluster at that address, or on a local
    Ray instance started for the run (``"local"``, ``workers`` CPUs); the rows are the same as the
    local path's (each cell is one batched rollout, independent of where it runs).
    """
    if levels not in LEVEL_SETS:
        raise ValueError(f"unknown level set {levels!r}; known are {sorted(LEVEL_SETS)}")
    table = LEVEL_SETS[levels]
    unknown = [c for c in conditions if c not in table]
    if unknown:
        raise ValueError(f"unknown condition(s) {unknown}; known are {sorted(table)}")
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    out.mkdir(parents=True, exist_ok=True)
    jobs = [
        (scenario, c, table[c][1], p, list(range(seeds)), init_pos_noise, init_att_noise)
        for c in conditions
        for p in policies
    ]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    if ray_address is not None:
        rows = _run_on_ray(jobs, ray_address, workers, quiet)
    elif workers == 1:
        for k, job in enumerate(jobs):
            rows += _run_cell(job)
            if not quiet:
                print(f"\r  {k + 1}/{len(jobs)} cells", end="", flush=True)
    else:
        with ProcessPoolExecutor(max_workers=workers, initializer=_one_thread) as pool:
            for k, cell in enumerate(pool.map(_run_cell, jobs)):
                rows += cell
                if not quiet:
                    print(f"\r  {k + 1}/{len(jobs)} cells", end="", flush=True)
    if not quiet:
        print()
    summary = summarise(rows, policies, conditions)
    settings = {
        "scenario": scenario,
        "seeds": seeds,
        "init_pos_noise": init_pos_noise,
        "init_att_noise": init_att_noise,
        "workers": workers,
        "ray": ray_address,
        "wall_s": time.perf_counter() - start,
        "level_set": levels,
        "levels": {c: {"label": table[c][0], **table[c][1].to_dict()} for c in conditions},
    }
    (out / "robustness.json").write_text(json.dumps({"settings": settings, "summary": summary, "runs": rows}, indent=1))
    (out / "robustness.md").write_text(robustness_markdown(summary, policies, conditions, settings))
    robustness_figure(summary, policies, conditions, out / "robustness.png")
    return {"settings": settings, "summary": summary, "runs": rows}


def summarise(rows: list[dict[str, Any]], policies: list[str], conditions: list[str]) -> dict[str, Any]:
    """Mean, standard deviation (over the runs that did not fail) and failures per (condition, policy)."""
    out: dict[str, Any] = {}
    for c in conditions:
        for p in policies:
            sel = [r for r in rows if r["condition"] == c and r["policy"] == p]
            ok = [r for r in sel if not r["failed"]]
            entry: dict[str, Any] = {"runs": len(sel), "failed": len(sel) - len(ok)}
            for k in METRICS:
                vals = np.array([r[k] for r in ok], dtype=float)
                entry[k] = [float(vals.mean()), float(vals.std())] if len(vals) else [float("nan"), float("nan")]
            out[f"{c}/{p}"] = entry
    return out


def robustness_markdown(
    summary: dict[str, Any], policies: list[str], conditions: list[str], settings: dict[str, Any]
) -> str:
    labels = {c: settings.get("levels", {}).get(c, {}).get("label") or CONDITION_LEVELS[c][0] for c in conditions}
    lines = [
        f"Scenario `{settings['scenario']}`, {settings['seeds']} seeds per cell (initial poses ±{settings['init_pos_noise']:g} m, "
        f"±{settings['init_att_noise']:g} rad); steady window = second half of the episode; mean ± std over the runs "
        "that did not fail (a failure ends the episode early: pitch beyond 1.4 rad, a vehicle with restoring "
        "forces rolled past 90 degrees, or a state blow-up).",
        "",
        "| condition | level | policy | formation RMS [m] | final error, worst AUV [m] | force TV/s [N/s] "
        "| attitude RMS [rad] | failed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in conditions:
        for p in policies:
            e = summary[f"{c}/{p}"]
            lines.append(
                f"| {c} | {labels[c]} | {p} | {fmt_pm(e['formation_pos_rms'])} | "
                f"{fmt_pm(e['formation_pos_final'])} | {fmt_pm(e['force_tv'])} | {fmt_pm(e['attitude_rms'])} | "
                f"{e['failed']}/{e['runs']} |"
            )
    lines += ["", "Formation RMS [m] by condition and policy (mean ± std; failures named):", ""]
    lines += robustness_pivot(summary, policies, conditions, labels)
    return "\n".join(lines) + "\n"


def robustness_pivot(
    summary: dict[str, Any], policies: list[str], conditions: list[str], labels: dict[str, str] | None = None
) -> list[str]:
    """The formation RMS as a condition x policy table (the README's view of the study); ``labels``: each
    condition's level (default: the paper-scale levels)."""
    labels = labels or {c: CONDITION_LEVELS[c][0] for c in conditions}
    label = {p: p.rstrip("/").split("/")[-1] if "/" in p else p for p in policies}
    if len(set(label.values())) < len(policies):
        label = {p: p for p in policies}
    lines = ["| condition (level) | " + " | ".join(label[p] for p in policies) + " |", "|---|" + "---|" * len(policies)]
    for c in conditions:
        cells = []
        for p in policies:
            e = summary[f"{c}/{p}"]
            cell = fmt_pm(e["formation_pos_rms"])
            if e["failed"]:
                cell = (
                    f"{e['failed']}/{e['runs']} failed"
                    if e["failed"] == e["runs"]
                    else f"{cell}, {e['failed']}/{e['runs']} failed"
                )
            cells.append(cell)
        lines.append(f"| {c}: {labels[c]} | " + " | ".join(cells) + " |")
    return lines


def rewrite_markdown(folder: Path) -> None:
    """``robustness.md`` again from ``robustness.json`` (the study's rows, unchanged): for a change of
    the report's format without rerunning the study."""
    data = json.loads((folder / "robustness.json").read_text())
    keys = list(data["summary"])
    conditions = list(dict.fromkeys(k.split("/", 1)[0] for k in keys))
    policies = list(dict.fromkeys(k.split("/", 1)[1] for k in keys))
    (folder / "robustness.md").write_text(robustness_markdown(data["summary"], policies, conditions, data["settings"]))


def robustness_figure(summary: dict[str, Any], policies: list[str], conditions: list[str], path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(
        2, 1, figsize=(min(12.0, max(7.0, 0.3 * len(conditions) * len(policies))), 6.5), sharex=True
    )
    x = np.arange(len(conditions))
    w = 0.8 / max(len(policies), 1)
    for ax, key, label in (
        (axes[0], "formation_pos_rms", "formation RMS [m]"),
        (axes[1], "force_tv", "force TV / s [N/s]"),
    ):
        for k, p in enumerate(policies):
            m = np.array([summary[f"{c}/{p}"][key][0] for c in conditions])
            s = np.array([summary[f"{c}/{p}"][key][1] for c in conditions])
            xs = x + (k - (len(policies) - 1) / 2) * w
            ax.bar(xs, np.nan_to_num(m, nan=0.0), w, yerr=np.nan_to_num(s), label=p, capsize=2)
            for xi, c in zip(xs, conditions, strict=True):
                e = summary[f"{c}/{p}"]
                if e["failed"]:
                    ax.annotate(
                        f"{e['failed']}/{e['runs']}",
                        xy=(xi, 0.03),
                        xycoords=("data", "axes fraction"),
                        ha="center",
                        va="bottom",
                        rotation=90,
                        fontsize=7,
                        color="crimson",
                    )
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8, ncol=len(policies))
    axes[1].set_xticks(x)
    axes[1].set_xticklabels(conditions, rotation=20)
    axes[0].set_title("Robustness: mean ± std over seeds (red: runs that failed)")
    save_figure(fig, path)
