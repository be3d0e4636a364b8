"""The pilot runs behind a learned row's recipe, on the validation split only: ``python -m studies.pilots``.

A pilot is one training seed of a candidate recipe at a short budget (its checkpoint folder under
``baselines/checkpoints/pilots/``, shipped so that this table can be rerun). Each is flown on the 8
validation tasks with the leaderboard's metrics (:func:`studies.score.score` with ``splits =
("validation",)``: no test task is touched) and written as one table to
``docs/results/benchmark/pilots.md`` and into docs/benchmark.md's ``pilots`` block. One seed per pilot:
the table chose a recipe; the recipe's five seeds are the leaderboard's row.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from baselines.helptext import command_parser

from . import protocol as bm
from .leaderboard import _ci, _share
from .score import score

PILOTS = bm.ROOT / "baselines" / "checkpoints" / "pilots"
OUT = bm.RESULTS / "pilots.md"


def _overrides(meta: dict[str, Any]) -> list[str]:
    """The ``--set`` overrides of a pilot's recorded command line, in order. The command joins its
    arguments with spaces, so a value may hold some: it is split at each option instead."""
    parts = re.split(r" (?=--)", str(meta.get("command", "")))
    return [p[len("--set ") :].strip() for p in parts if p.startswith("--set ")]


def _caps(meta: dict[str, Any]) -> str:
    """The CAPS weights a pilot's command line set (temporal / spatial), or 'off'."""
    got = dict(o[len("caps.") :].split("=", 1) for o in _overrides(meta) if o.startswith("caps."))
    return f"{got.get('temporal', '0')} / {got.get('spatial', '0')}" if got else "off"


def _change(meta: dict[str, Any]) -> str:
    """What a pilot changed on its config: its overrides other than its name and the CAPS weights (their
    own column), or "—"."""
    kept = [o for o in _overrides(meta) if not o.startswith(("name=", "caps."))]
    return ", ".join(f"`{o}`" for o in kept) if kept else "—"


def pilots_table(workers: int = 2, reps: int = 2000, scratch: Path | None = None) -> str:
    """Fly every pilot on the validation split; the markdown table (and each episode's metrics in
    ``pilots.json`` beside it, which a golden test re-flies)."""
    episodes: dict[str, Any] = {}
    lines = [
        "| pilot | CAPS temporal / spatial | other change | agent-steps | wall [s] | steady RMS [m] | force TV [N/s] | "
        "moment TV [N m/s] | raw action > 2 Hz | survived |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for folder in sorted(p for p in PILOTS.iterdir() if (p / "actor.json").is_file()):
        meta = json.loads((folder / "meta.json").read_text())
        out = (scratch or Path("/tmp")) / "pilots" / folder.name
        r = score([str(folder)], folder.name, out, workers=workers, reps=reps, splits=("validation",))["validation"]
        episodes[folder.name] = json.loads((out / "episodes.json").read_text())["splits"]["validation"]["0"]
        steps = meta.get("agent_steps", 0)
        lines.append(
            f"| {folder.name} | {_caps(meta)} | {_change(meta)} | {steps / 1e6:.0f} M | {meta.get('wall_s', 0):.0f} | {_ci(r['rms'])} | "
            f"{_ci(r['tv'], 1)} | {_ci(r['moment_tv'], 2)} | {_share(r['action_hf'])} | "
            f"{r['survived'][0]} of {r['survived'][1]} |"
        )
    from . import leaderboard as lb

    OUT.with_suffix(".json").write_text(json.dumps(episodes, indent=1, default=float) + "\n")

    board = json.loads((bm.RESULTS / "episodes.json").read_text())
    refs = {"bioinspired_smc": "the paper-gain bioinspired SMC (reference)",
            "scratch_general_v1": "scratch_general_v1 (no CAPS; 5 seeds)"}  # fmt: skip
    summary = lb.summarise(board, reps, rows=list(refs), sizes={"validation": bm.SPLIT_SIZES["validation"]})
    for row, text in refs.items():
        r = summary[row]["validation"]
        steps = f"{bm.METHODS[row].steps / 1e6:.0f} M" if row in bm.METHODS else "—"
        lines.append(
            f"| {text} | {'off' if row in bm.METHODS else '—'} | — | {steps} | — | {_ci(r['rms'])} | {_ci(r['tv'], 1)} | "
            f"{_ci(r['moment_tv'], 2)} | {_share(r['action_hf'])} | {r['survived'][0]} of {r['survived'][1]} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.pilots", __doc__)
    ap.add_argument("--workers", type=int, default=2, help="episodes at a time (one core each)")
    ap.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    args = ap.parse_args(argv)
    from .reporting import write_blocks

    text = pilots_table(args.workers, args.reps)
    OUT.write_text(text)
    write_blocks("pilots", text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
