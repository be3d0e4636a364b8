"""The benchmark's protocol: its task splits, its rows (the learned methods of :data:`METHODS` and the
reference controllers of :data:`CONTROLLERS`), the metrics of one episode and how one episode of a row
is flown. :mod:`studies.benchmark` trains and rolls out the rows, :mod:`studies.leaderboard` aggregates
them, :mod:`studies.score` scores a user's policy the same way; docs/benchmark.md describes the protocol.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .study_runs import ROOT, read_meta, results_options  # noqa: F401  (ROOT: the repository, for the modules above)

CHECKPOINTS = ROOT / "baselines" / "checkpoints"
RESULTS = ROOT / "docs" / "results" / "benchmark"
#: tasks per split (the first n of each: task_split is a prefix-stable list); validation's are the
#: training's selection tasks (the configs' eval_count), the test splits' the leaderboard's
SPLIT_SIZES = {"validation": 8, "test": 24, "test_extrapolation": 12}
REPORTED = ("test", "test_extrapolation")
#: what ``run`` rolls out: the reported splits, and validation for the shipped seed's selection
ROLLED = ("validation", *REPORTED)
SEEDS = (0, 1, 2, 3, 4)
#: the steady window: the second half of each 40 s episode
STEADY_FROM = 0.5


@dataclass(frozen=True)
class Method:
    """A learned row: a config, ``--set`` overrides over it, a budget, and where its seeds live. A row of
    an earlier release's shipped checkpoints has no config (``steps`` 0: not trained here) and names the
    env options its checkpoints were trained under (their meta.json predates ``env_options``)."""

    label: str
    config: str
    overrides: tuple[str, ...]
    steps: int
    folder: str  # under baselines/checkpoints
    seeds: tuple[int, ...] = SEEDS
    options: dict[str, Any] | None = None
    on_splits: bool = True  # False: a policy for other vehicles (the thrusters level), scored by studies.inputs
    hybrid: bool = False  # a learned correction on a reference controller (labelled so on every table)

    def run_dir(self, seed: int) -> Path:
        return CHECKPOINTS / self.folder / f"seed_{seed}"

    @property
    def trained_here(self) -> bool:
        return self.steps > 0

    @property
    def selected_on_splits(self) -> bool:
        """Whether the method trains on the benchmark's train split, so that ``run`` selects its shipped
        seed on the validation split (a rung's policy, like ``scratch_force``, keeps its rung's selection)."""
        if not self.trained_here:
            return False
        try:
            import tomllib
        except ImportError:  # Python 3.10
            import tomli as tomllib
        cfg = tomllib.loads((ROOT / self.config).read_text())
        return cfg.get("scenarios", {}).get("split") == "benchmark"


_PPO = "baselines/configs/benchmark/ppo.toml"


def _earlier(label: str, folder: str, options: dict[str, Any]) -> Method:
    """A row of an earlier release's shipped checkpoints (3 seeds, not trained here) at its interface."""
    return Method(label, "", (), 0, folder, (0, 1, 2), options)


#: the paper vehicle's default acceleration scale (tau_max / diag(M)), which the cloned generalists act at
_PAPER_ACCEL = (11.1111, 10.7143, 11.5385, 7.5, 5.0, 4.28571)
#: The learned rows: the shipped generalist (the combination the ablations chose) at the full budget, and
#: one row per smoothness option added alone to plain PPO at a shorter budget (how fast each one learns).
METHODS: dict[str, Method] = {
    "scratch_general": Method(
        "scratch_general: PPO + filtered actions + CAPS (0.1 / 0.1) (shipped)",
        "baselines/configs/benchmark/scratch_general.toml",
        (),
        20_000_000,  # (seed 0: 10 M as the pilot caps_0.1_10M, then resumed from its last model to 20 M)
        "scratch_general",
    ),
    "scratch_general_v1": Method(
        "scratch_general_v1: PPO + filtered actions (0.13-0.14's scratch_general: a 10 Hz limit cycle)",
        "baselines/configs/benchmark/scratch_general_v1.toml",
        (),
        20_000_000,
        "scratch_general_v1",
    ),
    "residual_general": Method(
        "Hybrid: residual_general, a PPO correction (0.1 tau_max) on the tuned bioinspired SMC (shipped)",
        "baselines/configs/benchmark/residual_general.toml",
        (),
        1_000_000,  # (seeds 0 and 1: 0.5 M, then resumed from their last model to 1 M)
        "residual_general",
        hybrid=True,
    ),
    "scratch_force": Method(
        "scratch_force: PPO from scratch at the force level, paper rung, filtered actions (shipped)",
        "baselines/configs/scratch/paper.toml",
        (
            'env.action_type="force"',
            'name="scratch_force"',
            'env.action_mode="filter"',
            "env.action_tau=0.2",
            "hyperparameters.policy_kwargs.log_std_init=-2.0",  # exploration of the cruise force's size (below)
        ),
        20_000_000,
        "scratch_force",
    ),
    "scratch_thrusters": Method(
        "scratch_thrusters: PPO + filtered actions at the thrusters level, BlueROV2 fleets (shipped)",
        "baselines/configs/scratch_thrusters.toml",
        (),
        36_000_000,  # (the shipped seeds: 24 M, then resumed from their last model to 36 M)
        "scratch_thrusters",
        on_splits=False,
    ),
    "ppo": Method("PPO (plain)", _PPO, (), 4_000_000, "benchmark/ppo"),
    "observe_action": Method(
        "PPO + last command observed", _PPO, ("env.observe_action=true",), 4_000_000, "benchmark/observe_action"
    ),
    "rate": Method(
        "PPO + rate actions (2 full scales/s)",
        _PPO,
        ('env.action_mode="rate"', "env.action_rate=2.0"),
        4_000_000,
        "benchmark/rate",
    ),
    "filter": Method(
        "PPO + filtered actions (0.2 s lag)",
        _PPO,
        ('env.action_mode="filter"', "env.action_tau=0.2"),
        4_000_000,
        "benchmark/filter",
    ),
    "gsde": Method("PPO + gSDE", _PPO, ("hyperparameters.use_sde=true",), 4_000_000, "benchmark/gsde"),
    "caps": Method(
        "PPO + CAPS (0.01 / 0.01)", _PPO, ("caps.temporal=0.01", "caps.spatial=0.01"), 4_000_000, "benchmark/caps"
    ),
    "reward_smooth": Method(
        "PPO + reward smoothness x10 (0.5)",
        _PPO,
        ("env.reward_weights.smooth=0.5",),
        4_000_000,
        "benchmark/reward_smooth",
    ),
    # the earlier releases' policies, as shipped (3 seeds each): what they do on tasks they never saw
    "scratch_paper": _earlier(
        "PPO from scratch on the paper rung alone (0.7, ladder)",
        "scratch/paper",
        {"dt": 0.05, "substeps": 5, "action_type": "acceleration", "accel_max": [4.0, 4.0, 4.0, 1.0, 1.0, 1.0]},
    ),
    "generalist": _earlier(
        "Generalist cloned from the bioinspired SMC by DAgger (0.4)",
        "generalist",
        {"action_type": "acceleration", "accel_max": list(_PAPER_ACCEL)},
    ),
    "generalist_envelope": _earlier(
        "Envelope generalist, cloned (0.5)",
        "generalist_envelope",
        {"action_type": "acceleration", "accel_max": list(_PAPER_ACCEL)},
    ),
}


@dataclass(frozen=True)
class ControllerRow:
    """A reference row: a law of :data:`agents.smc.LAWS` with the gains given (the rest the class's
    defaults), at its own 100 Hz force level on each task's vehicles (nominal model = own model). Its
    label prints the gains the object really uses (:func:`controller_label`)."""

    law: str
    gains: dict[str, float]
    note: str


def _tuned(law: str) -> dict[str, float]:
    from agents.smc import TUNED

    return dict(TUNED[law])


#: The reference rows: both laws at the gains earlier releases reported (the paper's, and the chattering
#: map's boundary layer with the class's beta0), and both tuned on validation under the TV budget
#: (agents.smc.TUNED, ``python -m studies.tuning``).
CONTROLLERS: dict[str, ControllerRow] = {
    "conventional_smc": ControllerRow("conventional", {"phi": 3.0}, "untuned: the chattering map's boundary layer"),
    "bioinspired_smc": ControllerRow("bioinspired", {}, "the paper's gains"),
    "conventional_tuned": ControllerRow("conventional", _tuned("conventional"), "tuned on validation"),
    "bioinspired_tuned": ControllerRow("bioinspired", _tuned("bioinspired"), "tuned on validation"),
    "conventional_scheduled": ControllerRow(
        "conventional", _tuned("conventional_scheduled"), "scheduled on each vehicle's degree, tuned on validation"
    ),
    "bioinspired_scheduled": ControllerRow(
        "bioinspired", _tuned("bioinspired_scheduled"), "scheduled on each vehicle's degree, tuned on validation"
    ),
}
#: the rows every learned row is compared with, task by task (P(RMS < ...)): the tuned controllers
COMPARED = ("conventional_tuned", "bioinspired_tuned")
#: the reference of the smoothness-aware score and of its TV budget: the paper-gain bioinspired SMC
SCORE_REFERENCE = "bioinspired_smc"


def controller(name: str, env: Any) -> Any:
    """The controller of row ``name`` on ``env``."""
    from agents.smc import controller as build

    row = CONTROLLERS[name]
    return build(row.law, env, row.gains)


def controller_label(name: str) -> str:
    """``Bioinspired SMC (tuned on validation: k1 = 20, ...)``: the gains read back from the object."""
    from agents.smc import gains_text
    from auv_formation_env import parallel_env

    row = CONTROLLERS[name]
    if name not in _LABELS:
        _LABELS[name] = (
            f"{row.law.capitalize()} SMC ({row.note}: {gains_text(controller(name, parallel_env('paper', **results_options())).gains)})"
        )
    return _LABELS[name]


_LABELS: dict[str, str] = {}


#: the frequency above which a signal's power counts as high-frequency content (the share of it
#: reported beside the TV): above any formation manoeuvre's bandwidth, below a 20 Hz loop's Nyquist rate
HF_CUT = 2.0
#: every metric an episode row holds (``inf`` for a lost episode), in the leaderboard's order
METRICS = (
    "rms", "tv", "moment_tv", "force_hf", "action_hf", "action_caps", "attitude", "energy",
)  # fmt: skip


def episode_row(ep: Any, duration: float) -> dict[str, float]:
    """The benchmark's metrics of one episode over the steady window: formation RMS [m]; force and moment
    TV [N/s, N m/s] and the share of the applied force's power above :data:`HF_CUT`; the raw action's
    (the policy's output in [-1, 1], before any filter in the env) high-frequency share and CAPS
    smoothness score; attitude RMS (roll and pitch) [rad]; control energy over the episode; survival."""
    from auv_formation_env.metrics import control_metrics, episode_metrics

    if ep.termination_reason is not None:
        return {**dict.fromkeys(METRICS, np.inf), "survived": 0.0}
    t0 = STEADY_FROM * duration
    m = episode_metrics(ep, t0=t0, f_cut=HF_CUT)
    raw = control_metrics(ep.t, ep.action, ep.dt, 1.0, t0, HF_CUT)
    energy = float(np.mean((ep.tau**2).sum(axis=(0, 2)) * ep.dt))
    return {
        "rms": float(m["formation_pos_rms"]),
        "tv": float(m["force_tv"]),
        "moment_tv": float(m["moment_tv"]),
        "force_hf": float(m["force_hf"]),
        "action_hf": float(raw["hf"]),
        "action_caps": float(raw["caps"]),
        "attitude": float(m["attitude_rms"]),
        "energy": energy,
        "survived": 1.0,
    }


def _evaluate(job: tuple[str, int | None, str, int]) -> tuple[str, int | None, str, int, dict[str, float]]:
    """One (row, seed, split, task index) episode: built from names only, so it runs in a worker process."""
    from agents import load_policy
    from agents.policy import checkpoint_meta
    from auv_formation_env import task_split
    from auv_formation_env.envs.rollout import rollout_batch

    row, seed, split, k = job
    scenario = task_split(split, SPLIT_SIZES[split])[k]
    if row in CONTROLLERS:
        options = results_options()

        def make(env: Any) -> Any:
            return controller(row, env)
    else:
        m = METHODS[row]
        folder = str(m.run_dir(int(seed)))  # type: ignore[arg-type]
        options = results_options(m.options or checkpoint_meta(folder)["env_options"])

        def make(env: Any) -> Any:
            return load_policy(folder, env)

    # (one fleet through the batched task: the episode rollout() gives, bit for bit, without its dicts)
    ep = rollout_batch(scenario, make, [0], **options)[0]
    return row, seed, split, k, episode_row(ep, scenario.duration)


def fingerprint(row: str, seed: int | None) -> str:
    """What an episode's result depends on besides the task: a checkpoint's weights (their hash), or the
    controller's name and gains. ``run`` re-evaluates a row whose fingerprint changed (a seed retrained)."""
    import hashlib

    if row in CONTROLLERS:
        return controller_label(row)
    folder = METHODS[row].run_dir(int(seed))  # type: ignore[arg-type]
    h = hashlib.sha256((folder / "actor.safetensors").read_bytes())
    prior = json.loads((folder / "actor.json").read_text()).get("prior")
    if prior:  # (a residual's controller and gains are part of what it flies)
        h.update(json.dumps(prior, sort_keys=True).encode())
    return h.hexdigest()[:16]


def _ready(row: str, seed: int) -> bool:
    """A learned seed's checkpoint exists, and a run trained here has finished (a running one's best so far
    is not its result)."""
    m = METHODS[row]
    folder = m.run_dir(seed)
    if not (folder / "actor.json").is_file():
        return False
    return not m.trained_here or read_meta(folder).get("status") == "done"


def label(row: str) -> str:
    return controller_label(row) if row in CONTROLLERS else METHODS[row].label
