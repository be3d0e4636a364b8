"""Behaviour cloning by DAgger from the bioinspired controller, with the symmetric-log regression loss
(the start of every cloned policy)."""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC

from agents import BioinspiredSMC
from auv_formation_env.envs.sb3_vec_env import FormationVecEnv

from .config import (
    _parts,
    env_options,
    sampled_scenarios,
)
from .features import FEATURE_SPACE, body_features


def _mean_action(model: Any, feats: np.ndarray) -> np.ndarray:
    """The actor's deterministic action on features [M, F] (no gradient)."""
    with th.no_grad():
        x = th.as_tensor(feats)
        if isinstance(model, SAC):
            a = model.policy.actor(x, deterministic=True)
        else:
            a = model.policy.get_distribution(x).distribution.mean
    return np.clip(a.numpy().astype(float), -1.0, 1.0)


def fit_regression(params: Any, predict: Any, x: Any, y: Any, lr: float, symlog_scale: float, epochs: int) -> float:
    """Regress ``predict(x_batch)`` on ``y`` by Adam over ``params`` (batches of 4096, cosine decay to
    1 % of ``lr``: the last epochs refine the small steady-state actions); the last epoch's loss.

    With ``symlog_scale > 0`` prediction and target are compared as sign(a) log(1 + |a| / scale), so
    that a 10 % error of a steady-state action (~0.01) costs as much as one of a saturated transient
    action (1): plain MSE fits the transients. The behaviour cloning of every learned policy uses it.
    """
    x, y = th.as_tensor(x), th.as_tensor(y)
    opt = th.optim.Adam(params, lr=lr)
    sched = th.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(epochs, 1), eta_min=lr * 0.01)

    def transform(a: Any) -> Any:
        return th.sign(a) * th.log1p(th.abs(a) / symlog_scale) if symlog_scale > 0 else a

    n, total = len(x), 0.0
    for epoch in range(epochs):
        perm = th.randperm(n)
        total = 0.0
        for k in range(0, n, 4096):
            idx = perm[k : k + 4096]
            loss = ((transform(predict(x[idx])) - transform(y[idx])) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        sched.step()
        print(f"  BC epoch {epoch + 1}: loss {total / n:.6f}", file=sys.stderr, flush=True)
    return total / n


def _fit(model: Any, x: Any, y: Any, bc: dict[str, Any], epochs: int) -> float:
    """Regress the SB3 actor's mean action on (x, y); returns the last epoch's loss."""
    policy = model.policy

    def predict(xb: Any) -> Any:
        if isinstance(model, SAC):
            return policy.actor(xb, deterministic=True)
        return policy.get_distribution(xb).distribution.mean

    lr, scale = bc.get("lr", 1e-3), float(bc.get("symlog_scale", 0.0))
    return fit_regression(policy.parameters(), predict, x, y, lr, scale, epochs)


def behaviour_cloning(model: Any, cfg: dict[str, Any], seed: int) -> dict[str, Any]:
    """Fit the actor's mean action to the bioinspired controller (DAgger).

    Round 0 rolls out the expert (plus action noise, so the data covers states
    beside its path); each further round (``bc.dagger_rounds``) rolls out the
    current learner, labels the states it visits with the expert's action and
    refits on everything collected: the learner's own mistakes are then in the
    data, which plain cloning lacks (its errors compound along an episode).
    """
    bc = cfg["bc"]
    extra: dict[str, Any] = {"start": bc["start"]} if "start" in bc else {}  # the expert's own start mix
    if "scenarios" in cfg:  # the generalist: its own draw of scenarios, bc.fleets fleets each
        venvs = _parts(cfg, sampled_scenarios(cfg, "bc"), bc.get("fleets", 4), seed + 1000, **extra)
    else:
        options = env_options(cfg, "reward_weights") | extra
        venvs = [FormationVecEnv(num_fleets=bc.get("fleets", 32), seed=seed + 1000, **options)]
    experts = [BioinspiredSMC(v) for v in venvs]  # each scenario's nominal model, graph and action level
    rng = np.random.default_rng(seed)
    feats: list[np.ndarray] = []
    acts: list[np.ndarray] = []
    rounds = 1 + int(bc.get("dagger_rounds", 0))
    loss = float("nan")
    for rnd in range(rounds):
        raws = [v.reset().reshape(v.num_fleets, v.n_agents, -1) for v in venvs]
        for expert in experts:
            expert.reset()
        for _ in range(bc.get("rollout_steps", 2000)):
            for k, (venv, expert) in enumerate(zip(venvs, experts, strict=True)):
                a = expert.act(raws[k])
                f = body_features(raws[k]).reshape(-1, FEATURE_SPACE.shape[0])
                feats.append(f)
                acts.append(a.reshape(-1, 6))
                act = a.reshape(-1, 6) if rnd == 0 else _mean_action(model, f)
                noisy = np.clip(act + rng.normal(0, bc.get("noise", 0.1), act.shape), -1, 1)
                venv.step_async(noisy)
                obs, _, dones, _ = venv.step_wait()
                raws[k] = obs.reshape(venv.num_fleets, venv.n_agents, -1)
                if dones.any():
                    expert.reset(env_ids=np.flatnonzero(dones.reshape(venv.num_fleets, -1)[:, 0]))
        x = th.as_tensor(np.concatenate(feats))
        y = th.as_tensor(np.concatenate(acts), dtype=th.float32)
        epochs = bc.get("epochs", 20) if rnd == 0 else bc.get("dagger_epochs", bc.get("epochs", 20))
        loss = _fit(model, x, y, bc, epochs)
        print(f"  BC round {rnd}: {len(x)} samples, loss {loss:.6f}", file=sys.stderr)
    log_scale = float(bc.get("symlog_scale", 0.0))
    return {
        "bc_samples": int(len(x)),
        "bc_rounds": rounds,
        "bc_loss": loss,
        "bc_loss_kind": f"symlog({log_scale:g})" if log_scale > 0 else "mse",
    }
