"""Where the IPPO vs MAPPO study keeps its runs and results, and what it compares (shared by the study and
its report)."""

from __future__ import annotations

from pathlib import Path

from .study_runs import ROOT

CHECKPOINTS = ROOT / "baselines" / "checkpoints" / "marl"
RESULTS = ROOT / "docs" / "results" / "marl"
SCENARIOS = {"paper": "paper", "ring6": "ring6_hexagon_helix"}
CRITICS = {"ippo": "local", "mappo": "central"}
HELD_OUT = (1, 2, 3, 4)
#: The study's two recipes: ``cloned`` (0.5: the actor starts from the generalist's DAgger actor, version-1
#: reward, 100 Hz) and ``scratch`` (the ladder's from-scratch recipe: version-2 reward, 20 Hz, no cloning).
#: name -> (configs folder, checkpoints folder, results folder)
RECIPES = {
    "cloned": ("baselines/configs/marl", CHECKPOINTS, RESULTS),
    "scratch": ("baselines/configs/marl_scratch", ROOT / "baselines" / "checkpoints" / "marl_scratch",
                ROOT / "docs" / "results" / "marl_scratch"),
}  # fmt: skip


def run_dir(scenario: str, algo: str, seed: int, recipe: str = "cloned") -> Path:
    return RECIPES[recipe][1] / scenario / algo / f"seed_{seed}"
