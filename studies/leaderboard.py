"""The leaderboard: per row and split, the IQM of every metric with bootstrap intervals over seeds and
tasks, P(better than each tuned controller), hypervolumes and the Pareto front, the tables (one per
split, the headline's, the front by TV budget), the Pareto figure and the learning curves."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from . import protocol
from .protocol import COMPARED, CONTROLLERS, METHODS, METRICS, REPORTED, SCORE_REFERENCE, SEEDS, SPLIT_SIZES, label


def _matrix(entry: dict[str, Any], split: str, metric: str, n: int | None = None) -> np.ndarray:
    """[seeds, tasks] of one metric (tasks in index order; the first ``n``, default the split's all)."""
    per_seed = entry["splits"][split]
    n = SPLIT_SIZES[split] if n is None else n
    return np.array([[per_seed[s][str(k)][metric] for k in range(n)] for s in entry["seeds"]], dtype=float)


def summarise(
    data: dict[str, Any], reps: int = 2000, rows: list[str] | None = None, sizes: dict[str, int] | None = None
) -> dict[str, Any]:
    """Per row (default every row) and reported split: IQM and 95 % CI of each metric, survival, P(better
    than each tuned controller), the row's hypervolume and whether it is on the front of the rows summarised.
    ``sizes``: the first so many tasks of each split (default all)."""
    from .stats import iqm, two_way_bootstrap

    def stat(v: np.ndarray) -> float:
        return float(iqm(v.reshape(-1)))

    splits = list(sizes) if sizes else list(REPORTED)  # (a user's own choice: validation to pick candidates)
    sizes = sizes or SPLIT_SIZES
    out: dict[str, Any] = {}
    for row, entry in data["rows"].items():
        if rows is not None and row not in rows:
            continue
        out[row] = {"seeds": len(entry["seeds"])}
        for split in splits:
            n = sizes[split]
            rec: dict[str, Any] = {}
            for metric in METRICS:
                rec[metric] = two_way_bootstrap(_matrix(entry, split, metric, n), stat, reps)
            surv = _matrix(entry, split, "survived", n)
            rec["survived"] = [int(surv.sum()), int(surv.size)]
            rms = _matrix(entry, split, "rms", n)
            for c in COMPARED:
                if c == row:
                    continue
                ref = _matrix(data["rows"][c], split, "rms", n)[0]
                rec[f"p_better_{c}"] = _p_boot(rms, ref, reps)
            rec["hypervolume"] = hypervolume([[rec[m][0] for m in PARETO_AXES]])
            out[row][split] = rec
    for split in splits:
        front = pareto_front({r: [out[r][split][m][0] for m in PARETO_AXES] for r in out})
        for r in out:
            out[r][split]["on_front"] = r in front
    return out


#: the Pareto figure's and the hypervolume's objectives (IQMs, all to be minimised), and the reference
#: point beyond which nothing counts: 10 m, 10^5 N/s, 10^4 N m/s (every row that survives is inside it)
PARETO_AXES = ("rms", "tv", "moment_tv")
HV_REFERENCE = (10.0, 1e5, 1e4)


def hypervolume(points: list[list[float]], ref: tuple[float, ...] = HV_REFERENCE) -> float:
    """The volume dominated by ``points`` (each a vector of :data:`PARETO_AXES` values, minimised) up to
    ``ref``, in decades of each axis (log10): one row's is the box between its point and ``ref``; a set's
    the union of the boxes (exact, on the grid of the points' coordinates: the benchmark's sets are
    small). Infinite or out-of-range points add nothing. Higher is better."""
    r = np.log10(np.asarray(ref, dtype=float))
    boxes = [np.log10(np.asarray(p, dtype=float)) for p in points]
    boxes = [x for x in boxes if np.all(np.isfinite(x)) and np.all(x < r)]
    if not boxes:
        return 0.0
    pts = np.array(boxes)
    edges = [np.unique(np.append(pts[:, d], r[d])) for d in range(len(r))]
    total = 0.0
    for cell in np.array(np.meshgrid(*[e[:-1] for e in edges], indexing="ij")).reshape(len(r), -1).T:
        if np.any(np.all(pts <= cell, axis=1)):  # a point dominates the whole cell above its lower corner
            size = [edges[d][np.searchsorted(edges[d], cell[d]) + 1] - cell[d] for d in range(len(r))]
            total += float(np.prod(size))
    return total


def pareto_front(points: dict[str, list[float]]) -> set[str]:
    """The rows no other row dominates (at most as large on every objective, smaller on one); rows with an
    infinite objective are never on it."""
    finite = {r: np.asarray(p, dtype=float) for r, p in points.items() if np.all(np.isfinite(p))}
    return {
        r for r, p in finite.items()
        if not any(np.all(q <= p) and np.any(q < p) for o, q in finite.items() if o != r)
    }  # fmt: skip


def _p_boot(rms: np.ndarray, ref: np.ndarray, reps: int, seed: int = 0) -> tuple[float, float, float]:
    """P(the row's RMS < the controller's on the same task), over (seed, task), with a bootstrap interval
    that resamples seeds and tasks (the task's controller value moves with its task)."""
    from .stats import two_way_bootstrap

    return two_way_bootstrap(rms, lambda m, cols: float(np.mean(m < ref[cols][None])), reps, seed, with_tasks=True)


def _ci(t: Any, digits: int = 3) -> str:
    v, lo, hi = t
    if not np.isfinite(v):
        return "inf"
    f = (lambda x: f"{x:.{digits}f}") if abs(v) < 10 else (lambda x: f"{x:,.0f}")
    hi_s = "inf" if not np.isfinite(hi) else f(hi)
    return f"{f(v)} ({f(lo)}-{hi_s})"


def _share(t: Any) -> str:
    """A share of power as a percentage with its interval."""
    v, lo, hi = t
    return "inf" if not np.isfinite(v) else f"{100 * v:.0f} % ({100 * lo:.0f}-{100 * hi:.0f})"


#: the README's rows: both controllers, the shipped generalist, plain PPO at the ablations' budget, the
#: earlier releases' single-task PPO and cloned generalist (docs/benchmark.md has every row)
HEADLINE = (
    "conventional_smc", "bioinspired_smc", "conventional_tuned", "bioinspired_tuned", "conventional_scheduled",
    "bioinspired_scheduled", "residual_general", "scratch_general", "scratch_general_v1", "ppo",
)  # fmt: skip
#: the headline's smoothness budgets: force and moment TV within these multiples of the paper-gain
#: bioinspired SMC's (IQM over the split)
BUDGETS = (2.0, 10.0, 100.0, np.inf)


def _most_accurate(rows: dict[str, Any], names: list[str]) -> str | None:
    """The name among ``names`` with the lowest RMS IQM in ``rows`` (None for no name)."""
    return min(names, key=lambda r: rows[r]["rms"][0], default=None)


def budget_table(summary: dict[str, Any]) -> str:
    """The Pareto front as a table: per split and TV budget, the most accurate row that survives every
    episode within it, the most accurate controller and the most accurate learned (or hybrid) row."""
    lines = []
    for split in REPORTED:
        ref = summary[SCORE_REFERENCE][split]
        lines += [
            f"**{split}** ({SPLIT_SIZES[split]} tasks): the lowest steady RMS (IQM) with force and moment TV "
            f"within the budget, as multiples of the paper-gain bioinspired SMC's {ref['tv'][0]:.1f} N/s and "
            f"{ref['moment_tv'][0]:.2f} N m/s; every episode survived:",
            "",
            "| TV budget | best row | its RMS [m] | force / moment TV | best controller | its RMS [m] | best learned or hybrid | its RMS [m] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for b in BUDGETS:
            ok = {
                r: v[split] for r, v in summary.items()
                if v[split]["survived"][0] == v[split]["survived"][1]
                and v[split]["tv"][0] <= b * ref["tv"][0] and v[split]["moment_tv"][0] <= b * ref["moment_tv"][0]
            }  # fmt: skip
            top = _most_accurate(ok, list(ok))
            ctl = _most_accurate(ok, [r for r in ok if r in CONTROLLERS])
            lrn = _most_accurate(ok, [r for r in ok if r not in CONTROLLERS])
            tvs = "—" if top is None else f"{ok[top]['tv'][0]:,.1f} / {ok[top]['moment_tv'][0]:,.2f}"
            bud = "none" if not np.isfinite(b) else f"{b:g}x"
            cells = [f"{r or '—'} | {'—' if r is None else format(ok[r]['rms'][0], '.3f')}" for r in (top, ctl, lrn)]
            lines.append(f"| {bud} | {cells[0]} | {tvs} | {cells[1]} | {cells[2]} |")
        lines.append("")
    return "\n".join(lines)


def markdown(
    summary: dict[str, Any], data: dict[str, Any], rows: tuple[str, ...] | None = None,
    sizes: dict[str, int] | None = None, labels: dict[str, str] | None = None,
) -> str:  # fmt: skip
    """The leaderboard: one table per reported split, then (all rows only) the training record. ``sizes``:
    the tasks each split's summary holds; ``labels``: rows that are neither a controller nor a method
    (a user's policy), by their label."""
    lines = []
    names = {"test": "test split (in range)", "test_extrapolation": "extrapolation split (outside the training ranges)",
             "validation": "validation split (for choosing between candidates; never a reported result)"}  # fmt: skip
    labels = labels or {}
    for split in list(sizes) if sizes else REPORTED:
        n = (sizes or SPLIT_SIZES)[split]
        lines += [
            f"**{names[split]}**, {n} tasks, IQM over (seed, task) with 95 % bootstrap CI (seeds and tasks resampled):",
            "",
            "| row | seeds | steady RMS [m] | force TV [N/s] | moment TV [N m/s] | force > 2 Hz | raw action > 2 Hz "
            "| CAPS Sm (raw action) | attitude RMS [rad] | survived | P(RMS < tuned conventional) "
            "| P(RMS < tuned bioinspired) | hypervolume |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for row in [*CONTROLLERS, *[m for m in METHODS if m in summary], *labels]:
            if row not in summary or (rows is not None and row not in rows):
                continue
            r = summary[row][split]
            pc, pb = (_ci(r[f"p_better_{c}"], 2) if f"p_better_{c}" in r else "—" for c in COMPARED)
            seeds = summary[row]["seeds"] if row not in CONTROLLERS else "—"
            text = labels[row] if row in labels else label(row)
            name = f"**{text}**" if r.get("on_front") else text
            lines.append(
                f"| {name} | {seeds} | {_ci(r['rms'])} | {_ci(r['tv'], 1)} | {_ci(r['moment_tv'], 2)} | "
                f"{_share(r['force_hf'])} | {_share(r['action_hf'])} | {_ci(r['action_caps'], 4)} | "
                f"{_ci(r['attitude'])} | {r['survived'][0]} of {r['survived'][1]} | {pc} | {pb} | "
                f"{r['hypervolume']:.2f} |"
            )
        lines.append("")
        lines.append(
            "Bold: on the Pareto front of (RMS, force TV, moment TV). Hypervolume: the box between the row's "
            "IQMs and (10 m, 10^5 N/s, 10^4 N m/s), in decades of each (higher is better). The shares are of "
            "the signal's power above 2 Hz in the steady window; CAPS Sm is Mysore et al.'s frequency-weighted "
            "amplitude, at each row's own rate."
        )
        lines.append("")
    if rows is not None:
        return "\n".join(lines)
    lines.append("Training of each learned row (per seed: agent-steps, wall time, validation score):")
    lines.append("")
    lines.append(
        "| method | agent-steps | wall [s], median (range) | agent-steps/s, median | validation score, median (range) | selected seed |"
    )
    lines.append("|---|---|---|---|---|---|")
    for m in METHODS:
        rec = data["rows"].get(m, {}).get("training")
        if not rec or not METHODS[m].trained_here:
            continue
        walls = [r["wall_s"] for r in rec.values() if r.get("wall_s")]
        speeds = [r["agent_steps_per_s"] for r in rec.values() if r.get("agent_steps_per_s")]
        scores = [r["best_eval_score"] for r in rec.values() if r.get("best_eval_score") is not None]
        sel = json.loads((protocol.CHECKPOINTS / METHODS[m].folder / "selected.json").read_text())["seed_folder"]
        steps = max(r["agent_steps"] for r in rec.values())
        lines.append(
            f"| {m} | {steps / 1e6:.0f} M | {np.median(walls):.0f} ({min(walls):.0f}-{max(walls):.0f}) | "
            f"{np.median(speeds):,.0f} | {np.median(scores):.2f} ({min(scores):.2f}-{max(scores):.2f}) | {sel} |"
        )
    return "\n".join(lines) + "\n"


def pareto_figure(summary: dict[str, Any], path: Path, extra: dict[str, Any] | None = None) -> None:
    """RMS against force TV (top) and moment TV (bottom) per row (IQM with CIs), one column per reported
    split, log-log; each row's hypervolume in the legend; ``extra`` rows (a user's policy, ``score``) drawn
    as large diamonds."""
    from auv_formation_env.envs.render import pyplot

    from .reporting import save_figure

    plt = pyplot()
    fig, axes = plt.subplots(2, len(REPORTED), figsize=(14, 10.5))
    colors = plt.get_cmap("tab20")
    table = dict(summary) | (extra or {})
    rows = [*CONTROLLERS, *[m for m in METHODS if m in summary], *(extra or {})]
    for col, split in enumerate(REPORTED):
        for line, axis in enumerate(("tv", "moment_tv")):
            ax = axes[line, col]
            for k, row in enumerate(rows):
                if row not in table:
                    continue
                r = table[row][split]
                (x, xl, xh), (y, yl, yh) = r[axis], r["rms"]
                if not (np.isfinite(x) and np.isfinite(y)):
                    continue
                xh = xh if np.isfinite(xh) else x * 3
                yh = yh if np.isfinite(yh) else y * 3
                # squares: controllers; star: scratch_general; pentagon: hybrid; triangles: earlier releases
                if extra and row in extra:
                    marker = "D"
                elif row in CONTROLLERS:
                    marker = "s"
                elif row == "scratch_general":
                    marker = "*"
                elif METHODS[row].hybrid:
                    marker = "p"
                else:
                    marker = "o" if METHODS[row].trained_here else "^"
                big = marker in ("*", "p", "D")
                name = f"{row} (HV {r['hypervolume']:.2f})" + (" front" if r.get("on_front") else "")
                ax.errorbar(
                    x, y, xerr=[[x - xl], [xh - x]], yerr=[[y - yl], [yh - y]], fmt=marker, ms=13 if big else 7,
                    color="k" if marker == "D" else colors((2 * k) % 20 if k < 10 else (2 * k + 1) % 20),
                    capsize=3, label=name, zorder=3 if big else 2,
                    mec="k" if r.get("on_front") else None,
                )  # fmt: skip
            ax.set_xscale("log")
            ax.set_yscale("log")
            unit = "N/s" if axis == "tv" else "N m/s"
            ax.set_xlabel(f"{'force' if axis == 'tv' else 'moment'} total variation [{unit}] (IQM, steady window)")
            ax.set_ylabel("steady formation RMS [m] (IQM)")
            ax.set_title(f"{split}: {SPLIT_SIZES[split]} tasks")
            ax.grid(True, which="both", alpha=0.3)
            if line == 0:
                ax.legend(fontsize=6.5, loc="upper left", ncol=2)
    fig.suptitle(
        "Accuracy against chattering, lower left is better (squares: the controllers at 100 Hz; star: scratch_general; "
        "pentagon: the hybrid; triangles: earlier releases; HV: hypervolume of (RMS, force TV, moment TV))",
        fontsize=9,
    )
    save_figure(fig, path)


def curves_figure(path: Path) -> None:
    """Validation score (geometric mean of RMS / bioinspired SMC's) against agent-steps, every seed."""
    import csv

    from auv_formation_env.envs.render import pyplot

    from .reporting import save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 5))
    colors = plt.get_cmap("tab20")
    trained = [
        (name, m) for name, m in METHODS.items() if m.trained_here and m.on_splits
    ]  # (the others' curves score another task)
    for k, (name, m) in enumerate(trained):
        for s in m.seeds:
            f = m.run_dir(s) / "learning_curve.csv"
            if not f.is_file():
                continue
            with f.open() as fh:
                rows = [r for r in csv.DictReader(fh) if r["phase"] in ("rl", "final")]
            x = [int(r["agent_steps"]) / 1e6 for r in rows]
            y = [float(r["score"]) for r in rows]
            ax.plot(x, y, color=colors(k % 20), alpha=0.7, lw=1.2, label=name if s == SEEDS[0] else None)
    ax.set_yscale("log")
    ax.set_xlabel("agent-steps [M]")
    ax.set_ylabel("validation score: RMS / paper-gain bioinspired SMC's\n"
                  "(geometric mean; residual_general, scratch_general: x TV beyond 2x)")  # fmt: skip
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Learning curves on the validation split, every seed (a lost vehicle: no point)")
    save_figure(fig, path)
