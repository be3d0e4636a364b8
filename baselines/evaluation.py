"""Evaluation and checkpoint selection during training: the steady-window metrics, the evaluation episode,
the generalist's validation scenarios, the callback that keeps the best model (never the cloned start)."""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents.policy import LearnedPolicy
from agents.smc import REFERENCE
from auv_formation_env import parallel_env
from auv_formation_env.envs.observation import MEMORY_DIM
from auv_formation_env.envs.rollout import rollout
from auv_formation_env.metrics import episode_metrics

from .actor import command_in_options, export_actor, numpy_actor
from .config import (
    INTERFACE_KEYS,
    env_options,
    eval_env,
    prior_spec,
    residual_prior,
    residual_scale,
    sampled_scenarios,
    score_reference,
)
from .features import FEATURE_VERSION


def steady_metrics(ep: Any, t0: float | None = None) -> dict[str, float]:
    """Metrics from ``t0`` on (default: the second half of the episode); inf if it lost a vehicle
    (no steady window). The one steady-window rule of the training, validation and MARL reports."""
    if ep.termination_reason is not None:
        keys = ("formation_pos_rms", "formation_pos_final", "force_tv", "moment_tv")
        return {**dict.fromkeys(keys, float("inf")), "return": ep.episode_return, "steps_survived": len(ep.t)}
    m = episode_metrics(ep, t0=float(ep.t[-1]) / 2 if t0 is None else t0)
    m["steps_survived"] = len(ep.t)
    return m


def eval_actor(model: Any, cfg: dict[str, Any]) -> Any:
    """What evaluations run: the model, or for a split-critic model (rows wider than the actor's
    features) its actor alone, as the exported checkpoint runs it."""
    return numpy_actor(model) if "critic" in cfg else model


class Validation:
    """The generalist's checkpoint selection: drawn validation scenarios (never the shipped presets).

    The score is the benchmark's smoothness-aware score (:func:`auv_formation_env.metrics.budget_score`):
    the geometric mean over the scenarios of the policy's steady RMS (second half of each episode) over
    the paper-gain bioinspired controller's on the same scenario and seed, so that a 5 cm and a 50 cm
    scenario weigh alike, times how far its force or moment TV exceeds twice that controller's. A
    checkpoint within the budget everywhere scores its plain RMS ratio.
    """

    def __init__(self, cfg: dict[str, Any]) -> None:
        self.cfg = cfg
        sc_cfg = cfg["scenarios"]
        if sc_cfg.get("split") or sc_cfg.get("presets"):  # the policy's own env; the controller at its own level
            opts = env_options(cfg, "start", "duration", "start_time_range")
            scenarios = sampled_scenarios(cfg, "validation")
            self.envs = [parallel_env(sc, **opts) for sc in scenarios]
            version = {k: opts[k] for k in ("env_version",) if k in opts}  # (the controller on the policy's version)
            references = [parallel_env(sc, **version) for sc in scenarios]
        else:
            level = {k: cfg.get("env", {})[k] for k in INTERFACE_KEYS if k in cfg.get("env", {})}
            duration = cfg["scenarios"].get("eval_duration", 20.0)
            self.envs = [
                parallel_env(sc.replace(duration=duration), **level) for sc in sampled_scenarios(cfg, "validation")
            ]
            references = self.envs
        self.priors = [residual_prior(cfg, env.scenario) for env in self.envs]
        make = REFERENCE[score_reference(cfg)]  # (the paper-gain bioinspired SMC unless the config names one)
        ref = [steady_metrics(rollout(env, make(env), seed=0)) for env in references]
        self.reference = [r["formation_pos_rms"] for r in ref]
        self.reference_tv = [(r["force_tv"], r["moment_tv"]) for r in ref]

    def __call__(self, model: Any) -> dict[str, float]:
        from auv_formation_env.metrics import budget_score

        rows = []
        for env, prior in zip(self.envs, self.priors, strict=True):
            pol = LearnedPolicy(
                eval_actor(model, self.cfg), env, prior=prior, residual_scale=residual_scale(self.cfg),
                action_type=env.task.action_type,
            )  # fmt: skip
            rows.append(steady_metrics(rollout(env, pol, seed=0)))
        survived = all(r["formation_pos_rms"] < np.inf for r in rows)
        rms = np.array([r["formation_pos_rms"] for r in rows])
        ratios = rms / np.array(self.reference)
        tv = [(r.get("force_tv", np.inf), r.get("moment_tv", np.inf)) for r in rows]
        score = budget_score(
            rms, [f for f, _ in tv], [m for _, m in tv], self.reference,
            [f for f, _ in self.reference_tv], [m for _, m in self.reference_tv],
        )  # fmt: skip
        return {
            "formation_pos_rms": float(np.mean(rms)),
            "formation_pos_final": float(np.max([r["formation_pos_final"] for r in rows])),
            "force_tv": float(np.max([f for f, _ in tv])),
            "moment_tv": float(np.max([m for _, m in tv])),
            "return": float(np.mean([r["return"] for r in rows])),
            "steps_survived": min(r["steps_survived"] for r in rows) if survived else 0,
            "survived": survived,
            "score": score if survived else float("inf"),
            "rms_ratio": float(np.exp(np.mean(np.log(ratios)))) if survived else float("inf"),
            "worst_ratio": float(ratios.max()) if survived else float("inf"),
        }


def evaluate(model: Any, cfg: dict[str, Any], seed: int = 0) -> dict[str, float]:
    """The evaluation episode (the paper's 20 s by default, the evaluation seed): metrics of the
    deterministic policy over the last quarter (t >= 15 s on the paper)."""
    env = eval_env(cfg)
    prior = residual_prior(cfg, env.scenario)
    pol = LearnedPolicy(
        eval_actor(model, cfg), env, prior=prior, residual_scale=residual_scale(cfg), action_type=env.task.action_type
    )
    ep = rollout(env, pol, seed=seed)
    m = steady_metrics(ep, t0=0.75 * env.task.scenario.duration)  # the last quarter (paper: the last 5 s)
    lost = ep.termination_reason is not None  # no steady window to measure: inf
    m["survived"] = not lost and len(ep.t) >= env.task.max_steps
    m["score"] = float("inf") if lost else m["formation_pos_rms"]
    return m


class EvalCallback(BaseCallback):
    """Evaluate every ``freq`` env steps; keep the best model by steady formation RMS; write a CSV curve.

    The first evaluation is the start (a behaviour-cloning start, or the random
    initialisation) and evaluations while the actor is frozen (critic warm-up)
    see the same actor: neither may become the saved checkpoint, so a shipped
    model has always been changed by RL. They are in the curve (``phase``).
    """

    HEADER = (
        "agent_steps,wall_s,phase,formation_pos_rms,formation_pos_final,force_tv,return,steps_survived,score,"
        "moment_tv\n"
    )

    def __init__(self, cfg: dict[str, Any], out: Path, freq: int) -> None:
        super().__init__()
        self.cfg, self.out, self.freq = cfg, out, freq
        self.best = np.inf
        self.best_steps = -1
        self.next = 0
        self.phase = "rl"
        self.updates_before_rl = 0  # the algorithm's update count when the actor was released
        self.curve = out / "learning_curve.csv"
        self.t0 = time.perf_counter()
        self.last: dict[str, float] = {}
        # the generalist is selected on drawn validation scenarios, every other run on the paper episode
        self.evaluator = Validation(cfg) if "scenarios" in cfg else (lambda model: evaluate(model, cfg))

    def _on_training_start(self) -> None:
        self.next = self.num_timesteps  # (evaluate_now writes the curve's header when the file is new)

    def evaluate_now(self, phase: str, model: Any = None) -> dict[str, float]:
        model = model or self.model
        m = self.evaluator(model)
        self.last = m
        if not self.curve.exists():
            self.curve.write_text(self.HEADER)
        with self.curve.open("a") as f:
            csv.writer(f).writerow(
                [
                    model.num_timesteps,
                    round(time.perf_counter() - self.t0, 1),
                    phase,
                    m["formation_pos_rms"],
                    m["formation_pos_final"],
                    m["force_tv"],
                    m["return"],
                    m["steps_survived"],
                    m["score"],
                    m.get("moment_tv", ""),
                ]
            )
        print(
            f"\n  eval @ {model.num_timesteps} ({phase}): formation rms {m['formation_pos_rms']:.4f} m, "
            f"final {m['formation_pos_final']:.3f} m, TV {m['force_tv']:.1f}, survived {m['steps_survived']}, "
            f"score {m['score']:.4f}",
            file=sys.stderr,
        )
        return m

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.freq
            # an actor RL has not yet changed (the start, or any point of the critic warm-up) is never saved
            changed = self.phase == "rl" and getattr(self.model, "_n_updates", 1) > self.updates_before_rl
            phase = self.phase if changed or self.phase != "rl" else "rl_not_updated"
            m = self.evaluate_now(phase)
            for k in ("formation_pos_rms", "formation_pos_final", "force_tv", "return"):
                self.logger.record(f"eval/{k}", m[k])
            smooth_enough = m["force_tv"] <= self.cfg.get("eval_max_force_tv", np.inf)
            score = m["score"] if m["survived"] and smooth_enough else np.inf
            if changed and score < self.best:
                self.best = score
                self.best_steps = int(self.num_timesteps)
                save_best(self.model, self.cfg, self.out)
            self.model.save(self.out / "last_model.zip")
        return True


def save_best(model: Any, cfg: dict[str, Any], out: Path, zip_name: str | None = "best_model.zip") -> None:
    """The checkpoint: the SB3 zip (for resuming; it unpickles; skipped with ``zip_name=None``) and the
    pickle-free actor load_policy reads."""
    out.mkdir(parents=True, exist_ok=True)
    if zip_name:
        model.save(out / zip_name)
    residual = cfg.get("residual", {})
    interface = {
        "name": cfg.get("name"),
        "action_type": env_options(cfg).get("action_type", "force"),
        "feature_version": FEATURE_VERSION,
        "residual": bool(residual.get("enabled")),
        "residual_scale": residual_scale(cfg),
        "prior": prior_spec(cfg),
        "command_inputs": int(model.action_space.shape[0]) if observes_command(cfg) else 0,  # 6, or per thruster
        "memory_inputs": MEMORY_DIM if env_options(cfg).get("error_memory") else 0,
    }
    export_actor(model, out, interface)


def observes_command(cfg: dict[str, Any]) -> bool:
    """Whether the config's env hands each agent its last command (``observe_action``; rate mode's default)."""
    return command_in_options(env_options(cfg))
