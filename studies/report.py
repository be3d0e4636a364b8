"""Multi-seed report of the pure learned policies: ``python -m studies.report``.

For each trained configuration (``pure_acceleration``, ``pure_force``) it reads
every seed's run folder ``baselines/checkpoints/<name>/seed_<k>/`` (written by
``python -m baselines.train --config baselines/configs/<name>.toml --seed k
--out baselines/checkpoints/<name>/seed_<k>``), evaluates each seed's saved
checkpoint on the paper scenario at its action level, and writes

* ``docs/results/rl/pure.md`` / ``pure.json``: per seed and as median [min, max]
  over seeds: the behaviour-cloning start, the checkpoint RL selected, and the
  final model of the run, beside the bioinspired controller at the same level;
* ``docs/results/rl/pure_curves.png``: the learning curves (median and range
  over seeds of the periodic evaluations).

The steady window is t >= 15 s of the 20 s paper episode; a run whose
evaluation loses a vehicle counts as a failure, not as a number.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents import BioinspiredSMC
from agents.policy import CHECKPOINTS, load_policy
from auv_formation_env import parallel_env
from auv_formation_env.envs.rollout import rollout
from auv_formation_env.metrics import episode_metrics
from baselines.helptext import command_parser

from .reporting import pyplot, save_figure
from .study_runs import results_options

NAMES = ("pure_acceleration", "pure_force")
T0 = 15.0


#: held-out episodes: the paper scenario with randomised initial poses (+-3 m, +-0.1 rad), seeds 1..4,
#: none of which the training's checkpoint selection saw (it evaluates the paper episode, seed 0)
HELD_OUT = {"init_pos_noise": 3.0, "init_att_noise": 0.1}
HELD_OUT_SEEDS = (1, 2, 3, 4)


def _metrics(env: Any, policy: Any, seed: int = 0) -> dict[str, float]:
    ep = rollout(env, policy, seed=seed)
    if ep.termination_reason is not None:
        return {"formation_pos_rms": float("nan"), "force_tv": float("nan"), "survived": len(ep.t)}
    m = episode_metrics(ep, t0=T0)
    return {"formation_pos_rms": m["formation_pos_rms"], "force_tv": m["force_tv"], "survived": len(ep.t)}


def _held_out(level: str, make: Any) -> dict[str, float]:
    """Mean steady RMS over the held-out episodes (NaN if any episode lost a vehicle) and the failures."""
    env = parallel_env("paper", **results_options({"action_type": level}), **HELD_OUT)
    rows = [_metrics(env, make(env), seed=s) for s in HELD_OUT_SEEDS]
    rms = [r["formation_pos_rms"] for r in rows]
    return {"formation_pos_rms": float(np.mean(rms)), "failed": int(np.sum(~np.isfinite(rms)))}


def _curve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = [r for r in csv.DictReader(path.open()) if r["phase"] in ("start", "rl", "final")]
    return np.array([int(r["agent_steps"]) for r in rows]), np.array([float(r["formation_pos_rms"]) for r in rows])


def seed_runs(name: str) -> list[Path]:
    done = (p for p in (CHECKPOINTS / name).glob("seed_*") if (p / "meta.json").exists())
    return sorted(p for p in done if json.loads((p / "meta.json").read_text()).get("status", "done") == "done")


def run(out: Path) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {}
    for name in NAMES:
        runs = seed_runs(name)
        if not runs:
            continue
        level = json.loads((runs[0] / "meta.json").read_text()).get("action_type", "force")
        env = parallel_env("paper", **results_options({"action_type": level}))
        ref = _metrics(env, BioinspiredSMC(env))
        ref["held_out_rms"] = _held_out(level, BioinspiredSMC)["formation_pos_rms"]
        seeds = []
        for r in runs:
            meta = json.loads((r / "meta.json").read_text())
            m = _metrics(env, load_policy(str(r), env))
            held = _held_out(level, lambda e, r=r: load_policy(str(r), e))
            seeds.append(
                {
                    "seed": meta["seed"],
                    "start_rms": meta.get("start_formation_pos_rms"),
                    "checkpoint_rms": m["formation_pos_rms"],
                    "checkpoint_tv": m["force_tv"],
                    "checkpoint_survived": m["survived"],
                    "held_out_rms": held["formation_pos_rms"],
                    "held_out_failed": held["failed"],
                    "checkpoint_agent_steps": meta.get("best_eval_agent_steps"),
                    "final_rms": meta.get("final_eval_formation_pos_rms"),
                    "agent_steps": meta["agent_steps"],
                    "wall_s": meta["wall_s"],
                }
            )
            print(f"  {name} seed {meta['seed']}: {seeds[-1]}", file=sys.stderr)
        result[name] = {"action_type": level, "bioinspired": ref, "seeds": seeds}
        # ship the seed with the median held-out error (a representative run, not the best one)
        held = np.array([x["held_out_rms"] if np.isfinite(x["held_out_rms"]) else np.inf for x in seeds])
        pick = int(np.argsort(held)[(len(held) - 1) // 2])
        selected = {"seed_folder": runs[pick].name, "rule": "median held-out steady formation RMS over seeds"}
        (CHECKPOINTS / name / "selected.json").write_text(json.dumps(selected, indent=2) + "\n")
        result[name]["shipped"] = runs[pick].name
    (out / "pure.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    (out / "pure.md").write_text(_table(result))
    _plot(result, out / "pure_curves.png")
    return result


def _spread(values: list[float | None]) -> str:
    v = np.array([np.nan if x is None else x for x in values], dtype=float)
    ok = v[np.isfinite(v)]
    failed = len(v) - len(ok)
    if not len(ok):
        return f"all {len(v)} failed"
    s = f"{np.median(ok):.3g} [{ok.min():.3g}, {ok.max():.3g}]"
    return s + (f", {failed} failed" if failed else "")


def _table(result: dict[str, Any]) -> str:
    lines = [
        "Steady formation RMS [m] (t >= 15 s); median [min, max] over training seeds. Paper: the paper",
        "episode (seed 0), on which training selected its checkpoint; held out: mean over the paper scenario",
        "with randomised initial poses (+-3 m, +-0.1 rad, seeds 1-4), which no selection saw.",
        "",
        "| policy | level | seeds | BC start (paper) | checkpoint (paper) | checkpoint (held out) | final model (paper) "
        "| checkpoint force TV/s [N/s] | bioinspired, same level (paper / held out) | agent-steps per run | wall per run [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in result.items():
        s = r["seeds"]
        lines.append(
            f"| {name} | {r['action_type']} | {len(s)} | {_spread([x['start_rms'] for x in s])} "
            f"| {_spread([x['checkpoint_rms'] for x in s])} | {_spread([x['held_out_rms'] for x in s])} "
            f"| {_spread([x['final_rms'] for x in s])} "
            f"| {_spread([x['checkpoint_tv'] for x in s])} "
            f"| {r['bioinspired']['formation_pos_rms']:.3g} / {r['bioinspired']['held_out_rms']:.3g} "
            f"(TV {r['bioinspired']['force_tv']:.3g}) "
            f"| {int(np.median([x['agent_steps'] for x in s])):,} | {np.median([x['wall_s'] for x in s]):.0f} |"
        )
    return "\n".join(lines) + "\n"


def _plot(result: dict[str, Any], path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, max(len(result), 1), figsize=(6 * max(len(result), 1), 4), squeeze=False)
    for ax, (name, r) in zip(axes[0], result.items(), strict=False):
        curves = [_curve(p / "learning_curve.csv") for p in seed_runs(name)]
        for k, (x, y) in enumerate(curves):
            ax.semilogy(x, np.where(np.isfinite(y), y, np.nan), "-", lw=0.8, alpha=0.6, label=f"seed {k}")
        n = min(len(x) for x, _ in curves)
        ys = np.array([y[:n] for _, y in curves])
        ax.semilogy(
            curves[0][0][:n], np.nanmedian(np.where(np.isfinite(ys), ys, np.nan), axis=0), "k-", lw=2, label="median"
        )
        ax.axhline(r["bioinspired"]["formation_pos_rms"], color="tab:red", ls="--", label="bioinspired (same level)")
        scratch = CHECKPOINTS / f"scratch_{r['action_type']}" / "learning_curve.csv"
        if scratch.exists():  # PPO from scratch, same setup without cloning: where its evaluations survived
            rows = list(csv.DictReader(scratch.open()))
            x = np.array([int(q["agent_steps"]) for q in rows])
            y = np.array([float(q["formation_pos_rms"]) for q in rows])
            alive = int(sum(int(q["steps_survived"]) >= 2000 for q in rows))
            ax.semilogy(x, np.where(np.isfinite(y), y, np.nan), "x", color="grey",
                        label=f"from scratch ({alive} of {len(rows)} evaluations survived)")  # fmt: skip
        ax.set_title(f"{name} ({r['action_type']} level)")
        ax.set_xlabel("agent-steps")
        ax.set_ylabel("steady formation RMS [m], paper scenario")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.report", __doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/results/rl"))
    args = ap.parse_args(argv)
    run(args.out)
    print((args.out / "pure.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
