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

import argparse
import csv
import dataclasses
import json
import subprocess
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
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from agents import BioinspiredSMC
from auv_formation_env import parallel_env, rung
from auv_formation_env.metrics import episode_metrics
from auv_formation_env.rollout import rollout
from auv_formation_env.sampling import ScenarioDistribution
from auv_formation_env.sb3_vec_env import FormationVecEnv
from auv_formation_env.scenario import make_scenario

from . import marl
from .actor import export_actor, numpy_actor
from .features import FEATURE_SPACE, FEATURE_VERSION, body_features
from .mixed import MixedVecEnv
from .policy import LearnedPolicy

ALGOS = {"ppo": PPO, "sac": SAC}


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent)
        return out.stdout.strip() or None
    except OSError:
        return None


#: Env options that define the policy's interface: the evaluation env and the expert share them.
INTERFACE_KEYS = ("action_type", "accel_max")


def eval_env(cfg: dict[str, Any]) -> Any:
    """The evaluation episode: a ladder rung's own env (``rung = "..."``), or ``eval_scenario`` (default the
    paper; its own duration and start) with the ``[eval_options]`` table, or by default at the training
    env's action level."""
    env_cfg = cfg.get("env", {})
    if "rung" in cfg:
        return rung(cfg["rung"]).parallel_env(**{k: env_cfg[k] for k in INTERFACE_KEYS if k in env_cfg})
    if "eval_options" in cfg:  # the evaluation env spelled out (decision period, action scale, ...)
        return parallel_env(cfg.get("eval_scenario", "paper"), **cfg["eval_options"])
    return parallel_env(cfg.get("eval_scenario", "paper"), **{k: env_cfg[k] for k in INTERFACE_KEYS if k in env_cfg})


def eval_actor(model: Any, cfg: dict[str, Any]) -> Any:
    """What evaluations run: the model, or for a split-critic model (rows wider than the actor's
    features) its actor alone, as the exported checkpoint runs it."""
    return numpy_actor(model) if "critic" in cfg else model


def residual_scale(cfg: dict[str, Any]) -> float:
    """The residual formulation's scale (0 when the run is not residual): one default for env, eval and meta."""
    residual = cfg.get("residual", {})
    return float(residual.get("scale", 0.3)) if residual.get("enabled") else 0.0


def sampled_scenarios(cfg: dict[str, Any], which: str) -> list[Any]:
    """The config's ``[scenarios]`` draws: ``"train"`` (count, seed), ``"bc"`` (bc_count, seed + 1) or
    ``"validation"`` (eval_count, eval_seed): three disjoint draws of one distribution."""
    sc = cfg["scenarios"]
    dist = ScenarioDistribution.from_dict(sc.get("distribution", {}))
    count, seed = {
        "train": (sc.get("count", 16), sc.get("seed", 0)),
        "bc": (sc.get("bc_count", sc.get("count", 16)), sc.get("seed", 0) + 1),
        "validation": (sc.get("eval_count", 6), sc.get("eval_seed", 10_000)),
    }[which]
    return dist.sample_many(count, seed, prefix=which)


def env_options(cfg: dict[str, Any], *drop: str) -> dict[str, Any]:
    """The ``[env]`` table as env options: without ``num_fleets`` (a training size) and ``drop``, and one
    numba thread unless ``[env] threads`` says otherwise (two training processes share the machine).
    With ``rung = "..."`` the rung's scenario, options and training starts come first ([env] overrides them)."""
    base: dict[str, Any] = {"threads": 1}
    if "rung" in cfg:
        r = rung(cfg["rung"])
        base |= {"scenario": r.scenario, **r.env_options, "start": r.train_start}
    opts = base | {k: v for k, v in cfg.get("env", {}).items() if k != "num_fleets"}
    return {k: v for k, v in opts.items() if k not in drop}


def _parts(cfg: dict[str, Any], scenarios: list[Any], fleets: int, seed: int, **kw: Any) -> list[FormationVecEnv]:
    """One FormationVecEnv per scenario, ``fleets`` fleets each, part k seeded ``seed + 1000 k``."""
    env_cfg = env_options(cfg, "scenario") | kw
    return [
        FormationVecEnv(num_fleets=fleets, scenario=sc, seed=seed + 1000 * k, **env_cfg)
        for k, sc in enumerate(scenarios)
    ]


def make_vec_env(cfg: dict[str, Any], seed: int) -> FormationVecEnv | MixedVecEnv:
    fleets = cfg.get("env", {}).get("num_fleets", 8)
    residual = cfg.get("residual", {})
    if "scenarios" in cfg:  # the generalist: many drawn scenarios side by side
        if residual.get("enabled"):
            raise ValueError("[scenarios] training has no residual prior (one controller per scenario)")
        scenarios = sampled_scenarios(cfg, "train")
        return MixedVecEnv(
            _parts(cfg, scenarios, fleets, seed, observation_type="body")
        )
    if "critic" in cfg:  # IPPO / MAPPO: the critic's privileged columns follow the actor's features
        scenario = make_scenario(env_options(cfg).get("scenario", "paper"))
        return FormationVecEnv(
            num_fleets=fleets,
            observation_type="body",
            observation_space=marl.observation_space(scenario.n_agents),
            state_transform=marl.state_transform(scenario.formation.offsets),
            seed=seed,
            **env_options(cfg),
        )
    prior = None
    if residual.get("enabled"):
        prior = BioinspiredSMC(eval_env(cfg))
    return FormationVecEnv(
        num_fleets=fleets,
        observation_type="body",  # the actor's features (the prior, if any, acts on the raw observation)
        prior=prior,
        residual_scale=residual_scale(cfg),
        seed=seed,
        **env_options(cfg),
    )


def steady_metrics(ep: Any, t0: float | None = None) -> dict[str, float]:
    """Metrics from ``t0`` on (default: the second half of the episode); inf if it lost a vehicle
    (no steady window). The one steady-window rule of the training, validation and MARL reports."""
    if ep.termination_reason is not None:
        keys = ("formation_pos_rms", "formation_pos_final", "force_tv")
        return {**dict.fromkeys(keys, float("inf")), "return": ep.episode_return, "steps_survived": len(ep.t)}
    m = episode_metrics(ep, t0=float(ep.t[-1]) / 2 if t0 is None else t0)
    m["steps_survived"] = len(ep.t)
    return m


class Validation:
    """The generalist's checkpoint selection: drawn validation scenarios (never the shipped presets).

    The score is the geometric mean over the scenarios of the policy's steady RMS
    (second half of each episode) divided by the bioinspired controller's on the
    same scenario and seed, so that a 5 cm and a 50 cm scenario weigh alike.
    """

    def __init__(self, cfg: dict[str, Any]) -> None:
        self.cfg = cfg
        level = {k: cfg.get("env", {})[k] for k in INTERFACE_KEYS if k in cfg.get("env", {})}
        duration = cfg["scenarios"].get("eval_duration", 20.0)
        self.envs = [
            parallel_env(sc.replace(duration=duration), **level) for sc in sampled_scenarios(cfg, "validation")
        ]
        self.reference = [
            steady_metrics(rollout(env, BioinspiredSMC(env), seed=0))["formation_pos_rms"] for env in self.envs
        ]

    def __call__(self, model: Any) -> dict[str, float]:
        rows = []
        for env in self.envs:
            pol = LearnedPolicy(eval_actor(model, self.cfg), env, action_type=env.task.action_type)
            rows.append(steady_metrics(rollout(env, pol, seed=0)))
        survived = all(r["formation_pos_rms"] < np.inf for r in rows)
        ratios = np.array([r["formation_pos_rms"] for r in rows]) / np.array(self.reference)
        return {
            "formation_pos_rms": float(np.mean([r["formation_pos_rms"] for r in rows])),
            "formation_pos_final": float(np.max([r["formation_pos_final"] for r in rows])),
            "force_tv": float(np.max([r["force_tv"] for r in rows])),
            "return": float(np.mean([r["return"] for r in rows])),
            "steps_survived": min(r["steps_survived"] for r in rows) if survived else 0,
            "survived": survived,
            "score": float(np.exp(np.mean(np.log(ratios)))) if survived else float("inf"),
            "worst_ratio": float(ratios.max()) if survived else float("inf"),
        }


def evaluate(model: Any, cfg: dict[str, Any], seed: int = 0) -> dict[str, float]:
    """The evaluation episode (the paper's 20 s by default, the evaluation seed): metrics of the
    deterministic policy over the last quarter (t >= 15 s on the paper)."""
    env = eval_env(cfg)
    residual = cfg.get("residual", {})
    prior = BioinspiredSMC(env) if residual.get("enabled") else None
    pol = LearnedPolicy(
        eval_actor(model, cfg), env, prior=prior, residual_scale=residual_scale(cfg), action_type=env.task.action_type
    )
    ep = rollout(env, pol, seed=seed)
    m = steady_metrics(ep, t0=0.75 * env.task.scenario.duration)  # the last quarter (paper: the last 5 s)
    lost = ep.termination_reason is not None  # no steady window to measure: inf
    m["survived"] = not lost and len(ep.t) >= env.task.max_steps
    m["score"] = float("inf") if lost else m["formation_pos_rms"]
    return m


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


class EvalCallback(BaseCallback):
    """Evaluate every ``freq`` env steps; keep the best model by steady formation RMS; write a CSV curve.

    The first evaluation is the start (a behaviour-cloning start, or the random
    initialisation) and evaluations while the actor is frozen (critic warm-up)
    see the same actor: neither may become the saved checkpoint, so a shipped
    model has always been changed by RL. They are in the curve (``phase``).
    """

    HEADER = "agent_steps,wall_s,phase,formation_pos_rms,formation_pos_final,force_tv,return,steps_survived,score\n"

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
    }
    export_actor(model, out, interface)


def actor_parameters(model: Any) -> list[Any]:
    """The parameters of an SB3 PPO actor (policy branch, action head, log std)."""
    pol = model.policy
    return list(pol.mlp_extractor.policy_net.parameters()) + list(pol.action_net.parameters()) + [pol.log_std]


def with_overrides(cfg: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``cfg`` with ``section.key=value`` entries replaced (values in TOML syntax), for ablations from one config."""
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        try:
            parsed = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            parsed = value  # a bare string
        *path, last = key.strip().split(".")
        node = cfg
        for part in path:
            node = node.setdefault(part, {})
        node[last] = parsed
    return cfg


def _make_model(
    cfg: dict[str, Any], venv: Any, seed: int, out: Path, resume: Path | None
) -> tuple[Any, dict[str, Any]]:
    """A fresh model (behaviour-cloned if the config says so) or the one to resume; and what BC reported."""
    cls = ALGOS[cfg["algo"]]
    if resume:
        return cls.load(str(resume), env=venv, device="cpu", tensorboard_log=str(out / "tb")), {}
    hp = dict(cfg.get("hyperparameters", {}))
    pk = hp.pop("policy_kwargs", {})
    policy: Any = "MlpPolicy"
    if "critic" in cfg:  # IPPO ("local") or MAPPO ("central"): the same actor, the critic's columns differ
        policy, pk = marl.SplitCriticPolicy, pk | {"critic": cfg["critic"]}
    model = cls(
        policy, venv, seed=seed, device="cpu", tensorboard_log=str(out / "tb"), policy_kwargs=pk, verbose=0, **hp
    )
    info: dict[str, Any] = {}
    if "init_actor" in cfg:  # start from a shipped actor (its weights; the critic starts fresh)
        marl.load_actor_weights(model, Path(__file__).parent.parent / cfg["init_actor"])
        info["init_actor"] = cfg["init_actor"]
    if cfg.get("bc", {}).get("enabled"):
        info |= behaviour_cloning(model, cfg, seed)
    return model, info


def _learn(
    model: Any, cfg: dict[str, Any], cb: EvalCallback, steps: int, name: str, fresh: bool, progress: bool
) -> None:
    """PPO/SAC learning, after an optional critic warm-up with the actor frozen (a fresh PPO run only)."""
    warmup = int(cfg.get("critic_warmup_steps", 0)) if fresh else 0
    if warmup:  # fit the value function to the start's returns before the actor moves
        if cfg["algo"] != "ppo":
            raise ValueError("critic_warmup_steps needs algo = 'ppo'")
        frozen = actor_parameters(model)
        for p in frozen:
            p.requires_grad_(False)
        cb.phase = "critic_warmup"
        model.learn(total_timesteps=warmup, callback=cb, progress_bar=progress, tb_log_name=name)
        for p in frozen:
            p.requires_grad_(True)
        cb.phase = "rl"
        cb.updates_before_rl = model._n_updates
    model.learn(
        total_timesteps=max(steps - model.num_timesteps, 0) if warmup else steps,
        callback=cb,
        progress_bar=progress,
        reset_num_timesteps=fresh and not warmup,
        tb_log_name=name,
    )


def _meta(cfg: dict[str, Any], task: Any, model: Any, cb: EvalCallback, **fields: Any) -> dict[str, Any]:
    """What a checkpoint records: its interface (action level, features), reward, starts, budget and result."""
    return {
        "name": fields.pop("name"),
        "algo": cfg["algo"],
        "residual": bool(cfg.get("residual", {}).get("enabled")),
        "residual_scale": residual_scale(cfg),
        "action_type": task.action_type,
        "accel_max": task.accel_max.tolist(),
        # the scale the policy's actions mean, where the config fixed it (a rung, or [env] accel_max): an env at
        # another scale is refused by load_policy (without it, the scenario's default scale is used)
        "accel_max_required": task.accel_max.tolist() if "accel_max" in env_options(cfg) else None,
        "feature_version": FEATURE_VERSION,
        "env_version": task.env_version,
        "reward_weights": dataclasses.asdict(task.reward_weights),
        "start": dataclasses.asdict(task.start),
        "start_time_range": task.start_time_range,
        "scenarios": cfg.get("scenarios"),  # the generalist's draws (None: the config's one scenario)
        "critic": cfg.get("critic"),  # "local" (IPPO) / "central" (MAPPO) for the split-critic runs
        "normalize_reward": bool(cfg.get("normalize_reward")),
        "agent_steps": int(model.num_timesteps),
        "best_eval_score": cb.best,
        "eval": "validation scenarios (score: geometric mean of RMS / bioinspired)"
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m baselines.train", description=__doc__)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=None, help="checkpoint folder (default baselines/checkpoints/<name>)")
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
    out = args.out or Path(__file__).parent / "checkpoints" / name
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
