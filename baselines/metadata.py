"""A run's ``meta.json``: the config, the interface (action level, features, accel_max), the results and
the commit."""

from __future__ import annotations

import dataclasses
import subprocess
from pathlib import Path
from typing import Any

from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

from .config import env_options, prior_spec, residual_scale, score_reference
from .evaluation import EvalCallback
from .features import FEATURE_VERSION
from .mixed import MixedVecEnv


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent)
        return out.stdout.strip() or None
    except OSError:
        return None


def _meta(cfg: dict[str, Any], task: Any, model: Any, cb: EvalCallback, **fields: Any) -> dict[str, Any]:
    """What a checkpoint records: its interface (action level, features), reward, starts, budget and result."""
    return {
        "name": fields.pop("name"),
        "algo": cfg["algo"],
        "residual": bool(cfg.get("residual", {}).get("enabled")),
        "residual_scale": residual_scale(cfg),
        "prior": prior_spec(cfg),  # the residual's controller and its gains (None: not a residual)
        "action_type": task.action_type,
        "accel_max": task.accel_max.tolist(),
        # the scale the policy's actions mean, where the config fixed it (a rung, or [env] accel_max): an env at
        # another scale is refused by load_policy (without it, the scenario's default scale is used)
        "accel_max_required": task.accel_max.tolist() if "accel_max" in env_options(cfg) else None,
        "feature_version": FEATURE_VERSION,
        # every env option the policy's actions and observations mean something under: load_policy refuses an
        # env that differs in any, and parallel_env(scenario, **env_options) builds one that does not
        "env_options": {**task.interface_options(), "env_version": task.env_version},
        "env_version": task.env_version,
        "reward_weights": dataclasses.asdict(task.reward_weights),
        "start": dataclasses.asdict(task.start),
        "start_time_range": task.start_time_range,
        "scenarios": cfg.get("scenarios"),  # the generalist's draws (None: the config's one scenario)
        "critic": cfg.get("critic"),  # "local" (IPPO) / "central" (MAPPO) for the split-critic runs
        "normalize_reward": bool(cfg.get("normalize_reward")),
        "agent_steps": int(model.num_timesteps),
        "best_eval_score": cb.best,
        "eval": (
            f"validation scenarios (score: geometric mean of RMS / {score_reference(cfg)}, times the TV beyond 2x "
            "its TV)"
        )
        if "scenarios" in cfg
        else f"{cfg.get('eval_scenario', 'paper')} episode (score: steady formation RMS, last quarter)",
        "best_eval_agent_steps": cb.best_steps,
        "final_eval_formation_pos_rms": cb.last.get("formation_pos_rms"),
        "final_eval_steps_survived": cb.last.get("steps_survived"),
        "commit": _git_commit(),
        **fields,
    }


def _task(venv: Any) -> Any:
    """The (first) batched task under the monitor (and the reward normaliser): its action level, reward and
    starts are every part's."""
    inner = venv.venv
    while not isinstance(inner, (MixedVecEnv, FormationVecEnv)):
        inner = inner.venv
    return inner.parts[0].task if isinstance(inner, MixedVecEnv) else inner.task
