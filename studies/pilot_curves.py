"""The learning curves of a folder of pilot runs in one figure: ``python -m studies.pilot_curves FOLDER``.

Each subfolder of ``FOLDER`` with a ``learning_curve.csv`` (what ``baselines.train`` writes) is one pilot:
its validation RMS (mean over the validation tasks, log scale) and its largest force TV against the
agent-steps it had trained when evaluated, one line each, labelled with the subfolder's name; an
evaluation that lost a vehicle (no RMS) is an x along the top. Written to
``FOLDER/curves.png`` (or ``--out``). Nothing is trained or flown: the figure is what the runs recorded.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from baselines.helptext import command_parser


def read_curves(folder: Path) -> dict[str, dict[str, list[float]]]:
    """Every pilot under ``folder``: name -> agent-steps, RMS and force TV of its evaluations (the critic
    warm-up's, whose actor is the start's, left out after the first)."""
    out: dict[str, dict[str, list[float]]] = {}
    for csv_path in sorted(folder.glob("*/learning_curve.csv")):
        with csv_path.open() as f:
            rows = [r for r in csv.DictReader(f) if r["phase"] != "critic_warmup"]
        if rows:
            out[csv_path.parent.name] = {
                "steps": [int(r["agent_steps"]) / 1e6 for r in rows],
                "rms": [float(r["formation_pos_rms"]) for r in rows],
                "tv": [float(r["force_tv"]) for r in rows],
            }
    return out


def plot(curves: dict[str, dict[str, list[float]]], out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_rms, ax_tv) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    colours = plt.get_cmap("tab20").colors  # (the default cycle repeats after 10 pilots)
    for k, (name, c) in enumerate(curves.items()):
        (line,) = ax_rms.plot(
            c["steps"], c["rms"], marker=".", label=name, color=colours[(2 * k) % 20 + (2 * k) // 20 % 2]
        )
        ax_tv.plot(c["steps"], c["tv"], marker=".", color=line.get_color(), label=name)
        lost = [x for x, y in zip(c["steps"], c["rms"], strict=True) if not math.isfinite(y)]
        for ax in (ax_rms, ax_tv):  # an evaluation that lost a vehicle has no RMS: an x along the top
            ax.plot(lost, [0.97] * len(lost), "x", color=line.get_color(), transform=ax.get_xaxis_transform())
    ax_rms.set(yscale="log", xlabel="agent-steps [M]", ylabel="validation RMS, mean over tasks [m]")
    ax_tv.set(yscale="log", xlabel="agent-steps [M]", ylabel="largest force TV over the tasks [N/s]")
    for ax in (ax_rms, ax_tv):
        ax.grid(True, which="both", alpha=0.3)
    ax_rms.legend(title="pilot", fontsize=8, ncol=2)
    fig.suptitle(title, fontsize=10)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.pilot_curves", __doc__)
    ap.add_argument("folder", type=Path)
    ap.add_argument("--out", type=Path, default=None, help="the PNG (default FOLDER/curves.png)")
    ap.add_argument("--title", default=None)
    args = ap.parse_args(argv)
    curves = read_curves(args.folder)
    if not curves:
        raise SystemExit(f"{args.folder}: no subfolder holds a learning_curve.csv")
    out = args.out or args.folder / "curves.png"
    plot(curves, out, args.title or f"pilots in {args.folder}")
    print(f"{len(curves)} pilots -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
