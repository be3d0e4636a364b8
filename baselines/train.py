"""Train an RL baseline: ``python -m baselines.train --config baselines/configs/ppo.toml``.

PPO / SAC with one shared policy over all agents (``FormationVecEnv``: every
agent of every fleet is one sub-environment), body-frame features, optional
behaviour-cloning warm start from the bioinspired controller (at the config's
action level), an optional critic warm-up with the actor frozen, periodic
evaluation on the paper scenario keeping the best checkpoint by steady
formation error, TensorBoard logs, a learning-curve CSV, and resume.

The ``[env]`` table passes every env option (``action_type``, ``start``,
``reward_weights``, ``env_version``, scenario fields) to the training env; the
evaluation env is the paper scenario at the same action level. docs/rl.md
explains the recipe.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib
import torch as th
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from .cloning import _fit, _mean_action, behaviour_cloning, fit_regression  # noqa: F401  (the training API, by its earlier home)
from .config import (  # noqa: F401  (the training API, by its earlier home)
    INTERFACE_KEYS,
    _parts,
    env_options,
    eval_env,
    make_vec_env,
    residual_scale,
    sampled_scenarios,
    with_overrides,
)
from .evaluation import EvalCallback, Validation, eval_actor, evaluate, save_best, steady_metrics  # noqa: F401  (the training API, by its earlier home)
from .helptext import command_parser
from .learning import ALGOS, _learn, _make_model, actor_parameters  # noqa: F401  (the training API, by its earlier home)
from .metadata import _git_commit, _meta, _task  # noqa: F401  (the training API, by its earlier home)


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m baselines.train", __doc__)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="checkpoint folder (default runs/<name>: a run never writes over a shipped checkpoint unless told to)",
    )
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None, help="override total agent-steps")
    ap.add_argument("--resume", type=Path, default=None, help="continue from a saved model .zip")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config entry, e.g. --set bc.symlog_scale=0 --set 'env.start={near = 1.0}' (TOML values)",
    )
    ap.add_argument("--bc-only", action="store_true", help="stop after behaviour cloning and the start's evaluation")
    args = ap.parse_args(argv)
    cfg = with_overrides(tomllib.loads(args.config.read_text()), args.set)
    name = cfg.get("name", args.config.stem)
    seed = args.seed if args.seed is not None else cfg.get("seed", 0)
    steps = args.steps or cfg["total_steps"]
    out = args.out or Path("runs") / name
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m baselines.train " + " ".join(sys.argv[1:] if argv is None else argv)
    th.manual_seed(seed)
    th.set_num_threads(cfg.get("torch_threads", 2))
    venv = VecMonitor(make_vec_env(cfg, seed))
    if cfg.get("normalize_reward"):
        # value targets of order one whatever the reward's scale: PPO clips the gradient norm of actor and
        # critic together, so a critic fitting returns of ~50 would shrink the actor's steps (docs/rl.md)
        gamma = cfg.get("hyperparameters", {}).get("gamma", 0.99)
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=gamma)
    start = time.perf_counter()
    model, info = _make_model(cfg, venv, seed, out, args.resume)
    cb = EvalCallback(cfg, out, cfg.get("eval_freq", 100_000))
    cb.t0 = start
    if args.resume is None:
        m0 = cb.evaluate_now("start", model)  # the curve's first point: what RL starts from
        info.update(
            {
                f"start_{k}": m0[k]
                for k in ("formation_pos_rms", "formation_pos_final", "force_tv", "steps_survived", "score")
            }
        )
    else:
        cb.updates_before_rl = -1
        # a resumed run keeps its best so far: a later evaluation replaces the checkpoint only if it is better
        previous = json.loads((out / "meta.json").read_text()) if (out / "meta.json").is_file() else {}
        cb.best = float(previous.get("best_eval_score", np.inf))
        cb.best_steps = int(previous.get("best_eval_agent_steps", -1))
        info["wall_s_before_resume"] = float(previous.get("wall_s", 0.0))
        cb.t0 = start - info["wall_s_before_resume"]  # the curve's wall time goes on from the first segment
    if args.bc_only:
        save_best(model, cfg, out)
        wall = round(time.perf_counter() - start, 1)
        meta = _meta(
            cfg, _task(venv), model, cb, name=name, seed=seed, status="bc_only", wall_s=wall, command=command, **info
        )
        (out / "meta.json").write_text(json.dumps(meta, indent=2))
        print(json.dumps(meta, indent=2))
        return 0
    # a run stopped midway still says what it was (the curve and the best checkpoint are written as they come)
    running = _meta(cfg, _task(venv), model, cb, name=name, seed=seed, status="running", command=command, **info)
    (out / "meta.json").write_text(json.dumps(running, indent=2))
    _learn(model, cfg, cb, steps, name, fresh=args.resume is None, progress=not args.no_progress)
    cb.evaluate_now("final", model)
    wall = time.perf_counter() - start
    # the policy the run ended with, beside the selected one: out/final/ (actor) and out/last_model.zip
    model.save(out / "last_model.zip")
    save_best(model, cfg, out / "final", zip_name=None)
    if not (out / "best_model.zip").exists():
        save_best(model, cfg, out)
        cb.best_steps = int(model.num_timesteps)
    meta = _meta(
        cfg,
        _task(venv),
        model,
        cb,
        name=name,
        seed=seed,
        status="done",
        wall_s=round(wall + info.get("wall_s_before_resume", 0.0), 1),  # (a resumed run: both segments)
        agent_steps_per_s=round(model.num_timesteps / (wall + info.get("wall_s_before_resume", 0.0)), 1),
        command=command,
        **info,
    )
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    print(json.dumps(meta, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
