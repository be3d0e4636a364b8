"""Compare reference controllers and RL checkpoints: ``python -m studies.evaluate [--out DIR]``.

Every policy runs on the same scenarios and seeds: the paper scenario exactly
(seed 0) and the paper scenario with randomised initial poses (+-3 m, +-0.1 rad;
seeds 1..K). Writes ``comparison.md`` / ``comparison.json`` (the metrics of
``auv_formation_env.metrics`` plus the episode return, steady window t >= 15 s)
and overlay figures.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from agents import make_policy
from agents.policy import ALGOS, checkpoint_meta, checkpoint_path
from auv_formation_env.envs.rollout import Episode, rollout_batch
from auv_formation_env.metrics import episode_metrics
from baselines.helptext import command_parser

from .reporting import fmt, pyplot, save_figure
from .study_runs import results_options

COLUMNS = [
    ("formation_pos_rms", "steady formation RMS [m]"),
    ("formation_pos_final", "final formation error, worst AUV [m]"),
    ("consensus_pos_rms", "steady consensus RMS [m]"),
    ("force_tv", "force TV/s [N/s]"),
    ("force_effort", "force effort [N² s]"),
    ("force_sat_frac", "force saturated (steady)"),
    ("return", "episode return"),
]


REFERENCE = {
    "zero": ("zero", "force"),
    "smc (phi=1)": ("smc", "force"),
    "smc (phi=3)": ("smc_phi3", "force"),
    "bioinspired": ("bioinspired", "force"),
    "bioinspired (acceleration level)": ("bioinspired", "acceleration"),
}


#: the randomised starts: the paper scenario with initial poses +-3 m, +-0.1 rad
RANDOM_INIT = {"init_pos_noise": 3.0, "init_att_noise": 0.1}


def policies(names: list[str]) -> dict[str, tuple[str, str]]:
    """label -> (policy name, action level): the reference controllers and the checkpoints ``names``,
    each at the level it acts at (a checkpoint's is in its meta.json)."""
    return REFERENCE | {n: (n, checkpoint_meta(n).get("action_type", "force")) for n in names}


def run(out: Path, names: list[str], n_random: int = 4, t0: float = 15.0) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    cases = [("paper", {}, 0)] + [(f"random init #{s}", RANDOM_INIT, s) for s in range(1, n_random + 1)]
    results: dict[str, dict[str, list[float]]] = {}
    paper_eps: dict[str, Episode] = {}
    for name, (policy, level) in policies(names).items():
        make = lambda env, policy=policy: make_policy(policy, env)  # noqa: E731
        # the paper episode, then every randomised start in one batched rollout (the same episodes as one
        # at a time)
        opts = results_options({"action_type": level})
        episodes = rollout_batch("paper", make, [0], **opts) + rollout_batch(
            "paper", make, [seed for _, _, seed in cases[1:]], **opts, **RANDOM_INIT
        )
        for (case, _, _), ep in zip(cases, episodes, strict=True):
            if ep.termination_reason is not None:  # ended early: no steady window
                m = {k: float("nan") for k, _ in COLUMNS} | {"return": ep.episode_return}
            else:
                m = episode_metrics(ep, t0=t0)
            for k, v in m.items():
                results.setdefault(name, {}).setdefault(k, []).append(v)
            if case == "paper":
                paper_eps[name] = ep
            print(
                f"  {case:16s} {name:14s} formation rms {m['formation_pos_rms']:.3f} m, TV {m['force_tv']:.0f}",
                file=sys.stderr,
            )
    summary = {n: {k: (float(np.nanmean(v)), float(np.nanstd(v))) for k, v in r.items()} for n, r in results.items()}
    paper = {n: {k: v[0] for k, v in r.items()} for n, r in results.items()}
    lines = [
        f"Paper scenario (seed 0); in brackets mean ± std over it and {n_random} randomised initial poses. Steady window t >= {t0:g} s.",
        "A multi-seed checkpoint (pure_*) is its shipped seed (selected.json); `python -m studies.report` gives every seed.",
        "",
        "| policy | " + " | ".join(lab for _, lab in COLUMNS) + " |",
        "|---|" + "---|" * len(COLUMNS),
    ]
    for n in results:
        cells = []
        for k, _ in COLUMNS:
            mu, sd = summary[n][k]
            cells.append(f"{fmt(paper[n][k])} ({fmt(mu)} ± {fmt(sd)})")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    (out / "comparison.md").write_text("\n".join(lines) + "\n")
    (out / "comparison.json").write_text(
        json.dumps({"paper": paper, "summary": summary, "t0": t0, "cases": [c[0] for c in cases]}, indent=2)
    )
    overlay(paper_eps, out)
    return {"paper": paper, "summary": summary}


def overlay(eps: dict[str, Episode], out: Path) -> None:
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6.5), sharex=True)
    colours = plt.cm.tab20(np.linspace(0, 1, 20))[: len(eps)]  # one colour per policy (more than 10 lines)
    for (name, ep), colour in zip(eps.items(), colours, strict=False):
        worst = np.linalg.norm(ep.formation_error[..., :3], axis=-1).max(axis=1)
        ax.semilogy(ep.t, worst, label=name, lw=1, color=colour)
        bx.plot(ep.t, ep.tau[:, 3, 1], label=name, lw=0.8, color=colour)
    ax.set_ylabel("worst formation error [m]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    bx.set_ylabel("AUV 4 sway force Y [N]")
    bx.set_xlabel("t [s]")
    bx.set_ylim(-320, 320)
    bx.grid(alpha=0.3)
    fig.suptitle("Paper scenario: reference controllers vs RL baselines")
    save_figure(fig, out / "comparison_overlay.png")


def learning_curves(names: list[str], out: Path) -> None:
    """Steady formation RMS of the periodic evaluations (paper scenario, seed 0) against agent-steps."""
    import csv

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for n in names:
        path = checkpoint_path(n) / "learning_curve.csv"
        if not path.exists() or checkpoint_meta(n).get("scenarios"):  # the generalist validates elsewhere
            continue
        rows = list(csv.DictReader(path.open()))
        steps = [int(r["agent_steps"]) for r in rows]
        rms = [float(r["formation_pos_rms"]) for r in rows]
        ax.semilogy(steps, rms, "o-", label=n)
    ax.set_xlabel("agent-steps")
    ax.set_ylabel("steady formation RMS [m] (t >= 15 s)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title("Learning curves (evaluation on the paper scenario)")
    save_figure(fig, out / "learning_curves.png")


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.evaluate", __doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/results/rl"))
    ap.add_argument("--checkpoints", nargs="*", default=[a for a in ALGOS if checkpoint_meta(a)])
    ap.add_argument("--random", type=int, default=4, help="number of randomised-initial-pose seeds")
    args = ap.parse_args(argv)
    run(args.out, args.checkpoints, args.random)
    learning_curves(args.checkpoints, args.out)
    print((args.out / "comparison.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
