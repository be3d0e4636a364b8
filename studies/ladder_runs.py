"""Where the task ladder's from-scratch study keeps its runs and results (shared by the study and its report)."""

from __future__ import annotations

from pathlib import Path

from .study_runs import ROOT

CHECKPOINTS = ROOT / "baselines" / "checkpoints" / "scratch"
RESULTS = ROOT / "docs" / "results" / "scratch"
HELD_OUT = tuple(range(1001, 1011))


def run_dir(rung: str, seed: int) -> Path:
    return CHECKPOINTS / rung / f"seed_{seed}"
