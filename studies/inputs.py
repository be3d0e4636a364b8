"""Learning at the vehicle's own inputs: ``python -m studies.inputs run``, then ``... report``.

Two shipped policies learn from scratch below the acceleration level, where nothing turns a wanted
motion into force for them (``python -m studies.benchmark train --methods scratch_force
scratch_thrusters`` trains both, 5 seeds each; checkpoints selected on validation episodes only):

* ``scratch_force`` acts at the force level (tau = 300 N a) and is scored here on the ladder's paper rung
  (the benchmark's splits score it on every other task). Against both reference controllers at their
  own 100 Hz force level (the benchmark's rows).
* ``scratch_thrusters`` gives 8 thruster commands per agent on the BlueROV2 rungs ``bluerov2_lawnmower``
  and ``bluerov2_helix``. Against both controllers with the presets' gains at the presets' 50 Hz,
  flying through the same allocation, 0.15 s lag and limits, as the paper gives them and with their
  observer (``observer=True``); the targets compare with the best of the four.

``run`` rolls out every row on episode seeds 1001-1010 (starts the selection, which used seed 0, never
saw) and writes ``docs/results/inputs/episodes.json``. ``report`` aggregates per rung and row: the IQM
over (training seed, episode) with a 95 % bootstrap interval that resamples both, of the steady
formation RMS (the last quarter on the paper rung, as the ladder's target; the second half of the
BlueROV2 rungs' 90 s), the commanded and the achieved force TV/s, the thrust TV per thruster,
the share of agent-steps with a saturated command and the attitude RMS, and the survival; it writes
``inputs.md`` (and the README's and docs' blocks), ``inputs.json``, ``inputs.png`` and ``curves.png``.
docs/benchmark.md explains the protocol.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.helptext import command_parser

from .study_runs import ROOT, read_meta, results_options

CHECKPOINTS = ROOT / "baselines" / "checkpoints"
RESULTS = ROOT / "docs" / "results" / "inputs"
EPISODE_SEEDS = tuple(range(1001, 1011))
SEEDS = (0, 1, 2, 3, 4)
#: rung -> (the learned row, its checkpoint folder): the paper rung at the force level, the BlueROV2
#: rungs at the thrusters level
RUNGS: dict[str, tuple[str, str]] = {
    "paper": ("scratch_force", "scratch_force"),
    "bluerov2_lawnmower": ("scratch_thrusters", "scratch_thrusters"),
    "bluerov2_helix": ("scratch_thrusters", "scratch_thrusters"),
}
CONTROLLERS = ("conventional_smc", "bioinspired_smc")
#: on the BlueROV2 rungs also the controllers' observer forms (agents.smc.CurrentObserver): each vehicle's
#: disturbance estimate and the computed torque on the water-relative velocity
OBSERVER_ROWS = ("conventional_smc_observer", "bioinspired_smc_observer")


def controller_rows(rung_name: str) -> tuple[str, ...]:
    return CONTROLLERS if rung_name == "paper" else CONTROLLERS + OBSERVER_ROWS


METRICS = ("rms", "tv", "achieved_tv", "thrust_tv", "saturated", "attitude")


def controller_label(name: str, rung_name: str) -> str:
    """Which gains each controller flies with on a rung (the tables say it)."""
    if rung_name == "paper":
        from .protocol import controller_label

        return controller_label(name)
    labels = {
        "conventional_smc": "Conventional SMC (the preset's gains: k1 = 2, beta0 = 4, phi = 0.5; 50 Hz)",
        "bioinspired_smc": "Bioinspired SMC (the preset's gains: k1 = 2, beta0 = 4, A = 4, B = D = 2; 50 Hz)",
    }
    base = name.removesuffix("_observer")
    return labels[base] if base == name else labels[base].replace("; 50 Hz)", "; 50 Hz) with its observer")


def _controller_env(rung_name: str) -> tuple[str, dict[str, Any]]:
    """The scenario and options the controllers fly a rung with: the rung's scenario and starts at their
    own rate and the force level (on the BlueROV2 presets, allocated to the same thrusters)."""
    from auv_formation_env import rung

    r = rung(rung_name)
    fields = {k: v for k, v in r.options.items() if k.startswith("init_")}  # (the rung's seeded starts)
    return r.scenario, results_options(fields)


def _make_controller(name: str, rung_name: str) -> Any:
    from agents import BioinspiredSMC, ConventionalSMC

    if rung_name == "paper":  # the benchmark's rows: phi = 3 for the conventional one
        from .protocol import controller

        return lambda env: controller(name, env)
    law = ConventionalSMC if name.startswith("conventional") else BioinspiredSMC
    observer = name.endswith("_observer")
    return lambda env: law(env, observer=observer)


#: the steady window of each rung, as a fraction of its episode: the ladder's last quarter on the paper rung
#: (its target's definition), the second half of the BlueROV2 rungs' 90 s (the actuators study's)
STEADY_FROM = {"paper": 0.75, "bluerov2_lawnmower": 0.5, "bluerov2_helix": 0.5}


def episode_metrics_row(ep: Any, steady_from: float = 0.5) -> dict[str, float]:
    """The study's metrics of one episode over its steady window; a lost vehicle is inf and survived 0."""
    from auv_formation_env.metrics import episode_metrics

    if ep.termination_reason is not None:
        return {**dict.fromkeys(METRICS, float("inf")), "survived": 0.0, "reason": ep.termination_reason}
    m = episode_metrics(ep, t0=steady_from * float(ep.t[-1]))
    return {
        "rms": float(m["formation_pos_rms"]),
        "tv": float(m["force_tv"]),
        "achieved_tv": float(m.get("achieved_force_tv", m["force_tv"])),
        "thrust_tv": float(m.get("thrust_tv", float("nan"))),
        "saturated": float(m["saturated_share"]),
        "attitude": float(m["attitude_rms"]),
        "survived": 1.0,
    }


def run_row(rung_name: str, row: str, seed: int | None) -> list[dict[str, float]]:
    """One row's episodes on a rung (a learned row: one training seed), batched over the episode seeds."""
    from agents import load_policy
    from auv_formation_env import rung
    from auv_formation_env.envs.rollout import rollout_batch

    seeds = list(EPISODE_SEEDS)
    if row in CONTROLLERS + OBSERVER_ROWS:
        scenario, options = _controller_env(rung_name)
        eps = rollout_batch(scenario, _make_controller(row, rung_name), seeds, **options)
    else:
        folder = CHECKPOINTS / RUNGS[rung_name][1] / f"seed_{seed}"
        r = rung(rung_name)
        # the rung's scenario and starts at the policy's own interface (scratch_force: the force level,
        # filtered; the thrusters rungs' are the policy's)
        options = results_options(r.env_options | read_meta(folder)["env_options"])
        eps = rollout_batch(r.scenario, lambda env: load_policy(folder, env), seeds, **options)
    return [episode_metrics_row(ep, STEADY_FROM[rung_name]) for ep in eps]


def run(out: Path) -> dict[str, Any]:
    """Every rung's rows: both controllers and every trained seed of its learned row; each learned policy's
    ``selected.json`` (its median seed on validation, as the benchmark's)."""
    from .benchmark import write_selected
    from .protocol import METHODS

    for learned in sorted({r for r, _ in RUNGS.values()}):
        if not METHODS[learned].selected_on_splits:  # (the benchmark's run selects those on its validation split)
            write_selected(learned)
    data: dict[str, Any] = {"episode_seeds": list(EPISODE_SEEDS), "rungs": {}}
    start = time.perf_counter()
    for rung_name, (learned, folder) in RUNGS.items():
        rows: dict[str, Any] = {}
        for c in controller_rows(rung_name):
            rows[c] = {
                "label": controller_label(c, rung_name),
                "seeds": [None],
                "episodes": [run_row(rung_name, c, None)],
            }
            print(f"  {rung_name} {c}: done", flush=True)
        seeds = [s for s in SEEDS if (CHECKPOINTS / folder / f"seed_{s}" / "actor.json").is_file()]
        if seeds:
            rows[learned] = {
                "label": f"{learned} (PPO from scratch, {len(seeds)} seeds)",
                "seeds": seeds,
                "episodes": [run_row(rung_name, learned, s) for s in seeds],
                "training": training_record(folder, seeds),
            }
            print(f"  {rung_name} {learned}: {len(seeds)} seeds", flush=True)
        data["rungs"][rung_name] = rows
    data["wall_s"] = round(time.perf_counter() - start, 1)
    out.mkdir(parents=True, exist_ok=True)
    (out / "episodes.json").write_text(json.dumps(data, indent=1, allow_nan=True) + "\n")
    return data


def training_record(folder: str, seeds: list[int]) -> dict[str, Any]:
    metas = {s: read_meta(CHECKPOINTS / folder / f"seed_{s}") for s in seeds}
    return {
        f"seed_{s}": {
            "agent_steps": m.get("agent_steps"),
            "wall_s": m.get("wall_s"),
            "agent_steps_per_s": m.get("agent_steps_per_s"),
            "validation_score": m.get("best_eval_score"),
            "selected_at": m.get("best_eval_agent_steps"),
            "status": m.get("status"),
        }
        for s, m in metas.items()
    }


# ------------------------------------------------------------------------------------------------ report
def _matrix(entry: dict[str, Any], metric: str) -> np.ndarray:
    return np.array([[ep[metric] for ep in per_seed] for per_seed in entry["episodes"]], dtype=float)


def summarise(data: dict[str, Any], reps: int = 2000) -> dict[str, Any]:
    from .stats import iqm, two_way_bootstrap

    def stat(v: np.ndarray) -> float:
        return float(iqm(v.reshape(-1)))

    out: dict[str, Any] = {}
    for rung_name, rows in data["rungs"].items():
        out[rung_name] = {}
        for row, entry in rows.items():
            rec: dict[str, Any] = {"label": entry["label"], "seeds": len(entry["seeds"])}
            for metric in METRICS:
                m = _matrix(entry, metric)
                rec[metric] = (float("nan"),) * 3 if np.isnan(m).all() else two_way_bootstrap(m, stat, reps)
            surv = _matrix(entry, "survived")
            rec["survived"] = [int(surv.sum()), int(surv.size)]
            out[rung_name][row] = rec
        learned = RUNGS[rung_name][0]
        if learned in out[rung_name]:
            out[rung_name][learned]["targets"] = targets(out[rung_name], learned, rung_name)
    return out


def targets(rows: dict[str, Any], learned: str, rung_name: str) -> dict[str, Any]:
    """The issue's targets on this rung: which were met, against the better controller on RMS."""
    r = rows[learned]
    all_survived = r["survived"][0] == r["survived"][1]
    if rung_name == "paper":
        return {"rms <= 0.3 m": bool(r["rms"][0] <= 0.3), "every episode survives": all_survived}
    better = min(controller_rows(rung_name), key=lambda c: rows[c]["rms"][0])
    ref = rows[better]
    return {
        "better controller": better,
        "rms <= better controller's": bool(r["rms"][0] <= ref["rms"][0]),
        "achieved TV <= 10x its": bool(r["achieved_tv"][0] <= 10 * ref["achieved_tv"][0]),
        "every episode survives": all_survived,
        "aim: rms <= half, TV <= 3x": bool(
            r["rms"][0] <= 0.5 * ref["rms"][0] and r["achieved_tv"][0] <= 3 * ref["achieved_tv"][0]
        ),
    }


def _ci(t: Any, digits: int = 3) -> str:
    from .leaderboard import _ci as ci

    return "—" if not np.isfinite(t[0]) and t[0] != np.inf else ci(t, digits)


def markdown(summary: dict[str, Any]) -> str:
    lines = []
    names = {
        "paper": "**paper rung at the force level** (`scratch_force` at 20 Hz, filtered; the controllers at 100 Hz, force level)",
        "bluerov2_lawnmower": "**`bluerov2_lawnmower`**, 4 BlueROV2 Heavy through 8 thrusters each (`scratch_thrusters`)",
        "bluerov2_helix": "**`bluerov2_helix`**, 6 BlueROV2 Heavy through 8 thrusters each (`scratch_thrusters`)",
    }
    for rung_name, rows in summary.items():
        lines += [
            f"{names[rung_name]}: {len(EPISODE_SEEDS)} held-out episodes per seed, IQM over (seed, episode), 95 % CI:",
            "",
            "| row | steady RMS [m] | commanded force TV [N/s] | achieved force TV [N/s] | thrust TV per thruster [N/s] "
            "| saturated share | attitude RMS [rad] | survived |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for _row, r in rows.items():
            lines.append(
                f"| {r['label']} | {_ci(r['rms'])} | {_ci(r['tv'], 1)} | {_ci(r['achieved_tv'], 1)} | "
                f"{_ci(r['thrust_tv'], 1)} | {_ci(r['saturated'], 2)} | {_ci(r['attitude'])} | "
                f"{r['survived'][0]} of {r['survived'][1]} |"
            )
        lines.append("")
    return "\n".join(lines)


def targets_markdown(summary: dict[str, Any]) -> str:
    lines = ["| rung | target | met |", "|---|---|---|"]
    for rung_name, rows in summary.items():
        for k, v in rows.get(RUNGS[rung_name][0], {}).get("targets", {}).items():
            if k != "better controller":
                lines.append(f"| `{rung_name}` | {k} | {'yes' if v else 'no'} |")
    return "\n".join(lines) + "\n"


def training_markdown(data: dict[str, Any]) -> str:
    lines = [
        "| policy | seed | agent-steps | wall [s] | agent-steps/s | validation score | selected at |",
        "|---|---|---|---|---|---|---|",
    ]
    seen = set()
    for rows in data["rungs"].values():
        for row, entry in rows.items():
            if "training" not in entry or row in seen:
                continue
            seen.add(row)
            for seed, t in entry["training"].items():
                lines.append(
                    f"| {row} | {seed} | {t['agent_steps']:,} | {t['wall_s']:.0f} | {t['agent_steps_per_s']:,.0f} | "
                    f"{t['validation_score']:.3f} | {t['selected_at']:,} |"
                )
    return "\n".join(lines) + "\n"


def figure(summary: dict[str, Any], data: dict[str, Any], path: Path) -> None:
    """Per rung: steady RMS against achieved force TV, every (seed, episode) of the learned row and each
    controller's episodes, with the IQMs marked."""
    from matplotlib import ticker

    from .reporting import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, len(summary), figsize=(4.6 * len(summary), 4.0))
    colors = {
        "conventional_smc": "tab:red", "bioinspired_smc": "tab:green", "conventional_smc_observer": "tab:orange",
        "bioinspired_smc_observer": "tab:olive",
    }  # fmt: skip
    for ax, (rung_name, rows) in zip(np.atleast_1d(axes), summary.items(), strict=False):
        for row, r in rows.items():
            entry = data["rungs"][rung_name][row]
            rms, tv = _matrix(entry, "rms").ravel(), _matrix(entry, "achieved_tv").ravel()
            ok = np.isfinite(rms)
            color = colors.get(row, "tab:blue")
            ax.scatter(tv[ok], rms[ok], s=10, alpha=0.35, color=color)
            ax.scatter([r["achieved_tv"][0]], [r["rms"][0]], s=90, marker="*", color=color, label=row, zorder=3)
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):  # plain numbers, no crowded minor labels on a narrow decade
            axis.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(ticker.NullFormatter())
        ax.set_xlabel("achieved force TV [N/s]")
        ax.set_ylabel("steady formation RMS [m]")
        ax.set_title(rung_name)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    save_figure(fig, path)


def curves_figure(path: Path) -> None:
    """Every seed's validation score during training (lower is better): the paper rung's episode RMS for
    scratch_force, the geometric mean of RMS / the bioinspired SMC's over both presets for scratch_thrusters."""
    import csv

    from .reporting import pyplot, save_figure

    plt = pyplot()
    folders = sorted({f for _, f in RUNGS.values()})
    fig, axes = plt.subplots(1, len(folders), figsize=(5.2 * len(folders), 3.8))
    for ax, folder in zip(np.atleast_1d(axes), folders, strict=False):
        for s in SEEDS:
            curve = CHECKPOINTS / folder / f"seed_{s}" / "learning_curve.csv"
            if not curve.is_file():
                continue
            rows = [r for r in csv.DictReader(curve.open()) if r["phase"] in ("rl", "final")]
            x = np.array([float(r["agent_steps"]) for r in rows]) / 1e6
            y = np.array([float(r["score"]) for r in rows])
            ax.plot(x, np.where(np.isfinite(y), y, np.nan), marker=".", label=f"seed {s}")
        on_rung = folder == "scratch_force"  # selected on the paper rung's episode: its RMS; else a ratio
        ax.axhline(0.3 if on_rung else 1.0, color="k", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_xlabel("agent-steps [M]")
        ax.set_ylabel(
            "validation RMS [m], paper rung (- - 0.3 m)" if on_rung else "validation score (RMS / bioinspired SMC's)"
        )
        ax.set_title(f"{folder}: validation during training")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    save_figure(fig, path)


def report(out: Path, reps: int = 2000) -> dict[str, Any]:
    from .reporting import write_blocks

    data = json.loads((out / "episodes.json").read_text())
    for rung_name, rung_rows in data["rungs"].items():  # (labels read from the objects, as flown)
        for c in controller_rows(rung_name):
            if c in rung_rows:
                rung_rows[c]["label"] = controller_label(c, rung_name)
    summary = summarise(data, reps)
    text = markdown(summary)
    (out / "inputs.json").write_text(json.dumps(summary, indent=1, allow_nan=True) + "\n")
    note = (
        "Written by `python -m studies.inputs report` from `episodes.json` (`python -m studies.inputs run`, "
        f"{data['wall_s']:.0f} s on this machine).\n\n"
    )
    (out / "inputs.md").write_text(
        note + text + "\nTargets:\n\n" + targets_markdown(summary) + "\nTraining:\n\n" + training_markdown(data)
    )
    figure(summary, data, out / "inputs.png")
    curves_figure(out / "curves.png")
    write_blocks("inputs", text)
    write_blocks("inputs_targets", targets_markdown(summary))
    write_blocks("inputs_training", training_markdown(data))
    print(text)
    print(targets_markdown(summary))
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.inputs", __doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, text in (("run", "roll every row out on the held-out episodes"), ("report", "aggregate and write")):
        p = sub.add_parser(name, help=text)
        p.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    if args.cmd == "run":
        run(args.out)
        return 0
    report(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
