"""Train an RL baseline: ``python -m baselines.train --config baselines/configs/ppo.toml``.

PPO / SAC with one shared policy over all agents (``FormationVecEnv``: every
agent of every fleet is one sub-environment), body-frame features, optional
behaviour-cloning warm start from the bioinspired controller, periodic
evaluation on the paper scenario (fixed seed) keeping the best checkpoint by
steady formation error, TensorBoard logs, a learning-curve CSV, and resume.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib
import torch as th
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor

from agents import BioinspiredSMC
from auv_formation_env import parallel_env
from auv_formation_env.metrics import episode_metrics
from auv_formation_env.rollout import rollout
from auv_formation_env.sb3_vec_env import FormationVecEnv

from .features import FEATURE_SPACE, body_features
from .policy import LearnedPolicy

ALGOS = {"ppo": PPO, "sac": SAC}


def make_vec_env(cfg: dict[str, Any], seed: int) -> FormationVecEnv:
    env_cfg = dict(cfg.get("env", {}))
    fleets = env_cfg.pop("num_fleets", 8)
    residual = cfg.get("residual", {})
    prior = None
    if residual.get("enabled"):
        probe = parallel_env(
            "paper", **{k: v for k, v in env_cfg.items() if k not in ("reward_weights", "start_time_range")}
        )
        prior = BioinspiredSMC(probe)
    return FormationVecEnv(
        num_fleets=fleets,
        obs_transform=body_features,
        observation_space=FEATURE_SPACE,
        prior=prior,
        residual_scale=residual.get("scale", 0.3),
        seed=seed,
        **env_cfg,
    )


def evaluate(model: Any, cfg: dict[str, Any], seed: int = 0) -> dict[str, float]:
    """Paper scenario (full 20 s, the evaluation seed): metrics of the deterministic policy."""
    env = parallel_env("paper")
    residual = cfg.get("residual", {})
    prior = BioinspiredSMC(env) if residual.get("enabled") else None
    pol = LearnedPolicy(model, env, prior=prior, residual_scale=residual.get("scale", 0.0))
    ep = rollout(env, pol, seed=seed)
    if ep.termination_reason is not None:  # it lost a vehicle: no steady window to measure
        keys = ("formation_pos_rms", "formation_pos_final", "force_tv")
        return {**dict.fromkeys(keys, float("inf")), "return": ep.episode_return, "steps_survived": len(ep.t)}
    m = episode_metrics(ep, t0=15.0)  # steady window: the last 5 s
    m["steps_survived"] = len(ep.t)
    return m


def behaviour_cloning(model: Any, cfg: dict[str, Any], seed: int) -> dict[str, float]:
    """Fit the actor's mean action to the bioinspired controller on randomised fleets."""
    bc = cfg["bc"]
    env_cfg = {k: v for k, v in cfg.get("env", {}).items() if k not in ("num_fleets", "reward_weights")}
    venv = FormationVecEnv(num_fleets=bc.get("fleets", 32), seed=seed + 1000, **env_cfg)
    expert = BioinspiredSMC(parallel_env("paper", **{k: v for k, v in env_cfg.items() if k != "start_time_range"}))
    raw = venv.reset().reshape(venv.num_fleets, venv.n_agents, -1)
    feats, acts = [], []
    rng = np.random.default_rng(seed)
    for _ in range(bc.get("rollout_steps", 2000)):
        a = expert.act(raw)
        feats.append(body_features(raw).reshape(-1, FEATURE_SPACE.shape[0]))
        acts.append(a.reshape(-1, 6))
        # DAgger-style noise so the data covers states off the expert's path
        noisy = np.clip(a + rng.normal(0, bc.get("noise", 0.1), a.shape), -1, 1)
        venv.step_async(noisy.reshape(-1, 6))
        obs, _, dones, _ = venv.step_wait()
        raw = obs.reshape(venv.num_fleets, venv.n_agents, -1)
        if dones.any():
            expert.reset(env_ids=np.flatnonzero(dones.reshape(venv.num_fleets, -1)[:, 0]))
    x = th.as_tensor(np.concatenate(feats))
    y = th.as_tensor(np.concatenate(acts), dtype=th.float32)
    policy = model.policy
    opt = th.optim.Adam(policy.parameters(), lr=bc.get("lr", 1e-3))
    n = len(x)
    for epoch in range(bc.get("epochs", 20)):
        perm = th.randperm(n)
        total = 0.0
        for k in range(0, n, 4096):
            idx = perm[k : k + 4096]
            if isinstance(model, SAC):
                pred = policy.actor(x[idx], deterministic=True)
            else:
                pred = policy.get_distribution(x[idx]).distribution.mean
            loss = ((pred - y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        print(f"  BC epoch {epoch + 1}: mse {total / n:.5f}", file=sys.stderr)
    return {"bc_samples": n, "bc_mse": total / n}


class EvalCallback(BaseCallback):
    """Evaluate every ``freq`` env steps; keep the best model by steady formation RMS; write a CSV curve."""

    def __init__(self, cfg: dict[str, Any], out: Path, freq: int) -> None:
        super().__init__()
        self.cfg, self.out, self.freq = cfg, out, freq
        self.best = np.inf
        self.next = 0
        self.curve = out / "learning_curve.csv"

    def _on_training_start(self) -> None:
        self.next = self.num_timesteps
        if not self.curve.exists():
            self.curve.write_text(
                "agent_steps,wall_s,formation_pos_rms,formation_pos_final,force_tv,return,steps_survived\n"
            )
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.freq
            m = evaluate(self.model, self.cfg)
            for k in ("formation_pos_rms", "formation_pos_final", "force_tv", "return"):
                self.logger.record(f"eval/{k}", m[k])
            with self.curve.open("a") as f:
                csv.writer(f).writerow(
                    [
                        self.num_timesteps,
                        round(time.perf_counter() - self.t0, 1),
                        m["formation_pos_rms"],
                        m["formation_pos_final"],
                        m["force_tv"],
                        m["return"],
                        m["steps_survived"],
                    ]
                )
            score = m["formation_pos_rms"] if m["steps_survived"] >= 2000 else np.inf
            if score < self.best:
                self.best = score
                self.model.save(self.out / "best_model.zip")
            self.model.save(self.out / "last_model.zip")
            print(
                f"\n  eval @ {self.num_timesteps}: formation rms {m['formation_pos_rms']:.3f} m, final {m['formation_pos_final']:.3f} m, TV {m['force_tv']:.0f}",
                file=sys.stderr,
            )
        return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m baselines.train", description=__doc__)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=None, help="checkpoint folder (default baselines/checkpoints/<name>)")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None, help="override total agent-steps")
    ap.add_argument("--resume", type=Path, default=None, help="continue from a saved model .zip")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    cfg = tomllib.loads(args.config.read_text())
    name = cfg.get("name", args.config.stem)
    seed = args.seed if args.seed is not None else cfg.get("seed", 0)
    steps = args.steps or cfg["total_steps"]
    out = args.out or Path(__file__).parent / "checkpoints" / name
    out.mkdir(parents=True, exist_ok=True)
    th.manual_seed(seed)
    th.set_num_threads(cfg.get("torch_threads", 2))
    venv = VecMonitor(make_vec_env(cfg, seed))
    algo = cfg["algo"]
    cls = ALGOS[algo]
    hp = dict(cfg.get("hyperparameters", {}))
    pk = hp.pop("policy_kwargs", {})
    start = time.perf_counter()
    info: dict[str, Any] = {}
    if args.resume:
        model = cls.load(str(args.resume), env=venv, device="cpu", tensorboard_log=str(out / "tb"))
    else:
        model = cls(
            "MlpPolicy",
            venv,
            seed=seed,
            device="cpu",
            tensorboard_log=str(out / "tb"),
            policy_kwargs=pk,
            verbose=0,
            **hp,
        )
        if cfg.get("bc", {}).get("enabled"):
            info.update(behaviour_cloning(model, cfg, seed))
            m = evaluate(model, cfg)
            info["after_bc_formation_pos_rms"] = m["formation_pos_rms"]
            print(
                f"  after BC: formation rms {m['formation_pos_rms']:.3f} m (survived {m['steps_survived']} steps)",
                file=sys.stderr,
            )
    cb = EvalCallback(cfg, out, cfg.get("eval_freq", 100_000))
    model.learn(
        total_timesteps=steps,
        callback=cb,
        progress_bar=not args.no_progress,
        reset_num_timesteps=args.resume is None,
        tb_log_name=name,
    )
    wall = time.perf_counter() - start
    if not (out / "best_model.zip").exists():
        model.save(out / "best_model.zip")
    meta = {
        "name": name,
        "algo": algo,
        "residual": bool(cfg.get("residual", {}).get("enabled")),
        "residual_scale": cfg.get("residual", {}).get("scale", 0.0),
        "seed": seed,
        "agent_steps": int(model.num_timesteps),
        "wall_s": round(wall, 1),
        "agent_steps_per_s": round(model.num_timesteps / wall, 1),
        "best_eval_formation_pos_rms": cb.best,
        "command": "python -m baselines.train " + " ".join(sys.argv[1:] if argv is None else argv),
        **info,
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    (out / "last_model.zip").unlink(missing_ok=True)
    print(json.dumps(meta, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
