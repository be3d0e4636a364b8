"""The memory policy: a stack of the last k local observations, trained under delay and noise.

``python -m baselines.memory --config baselines/configs/memory.toml --seed 0`` trains it; the
shipped one loads as ``load_policy("memory", env)`` (any env built with ``conditions=``; its
``reset()`` clears the memory).

How it is trained (docs/rl.md, "Memory under imperfect conditions"): DAgger with a
*privileged teacher*. The teacher is the bioinspired controller acting on what the
agent would observe with ideal sensing and communication
(:meth:`~auv_formation_env.envs.task.FormationTask.ideal_observations`); the student sees
only its own, degraded observations (noisy measurements, delayed or lost neighbour
messages): the body-frame features of its last ``stack`` observations. Round 0 rolls
out the teacher; each further round rolls out the current student, labels the
states it visits with the teacher's action and refits on everything collected. The
rollouts run in parallel under a mix of condition levels (domain randomisation: the
student never knows which one it is in), so the student learns to act as the
controller would if it saw the truth: to filter the noise and to account for the
delay from the history. Each round's student is scored on validation episodes
(episode seeds that the robustness study does not use) and the best round is kept.
"""

from __future__ import annotations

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

from agents import BioinspiredSMC
from agents.actor import ACTOR_FORMAT, ACTOR_JSON, ACTOR_WEIGHTS, NumpyActor
from agents.memory import DELAY_SCALE, EXTRA_INPUTS, History, MemoryPolicy, extra_inputs, nominal_delay  # noqa: F401
from auv_formation_env.envs.rollout import rollout_batch
from auv_formation_env.envs.sb3_vec_env import FormationVecEnv
from auv_formation_env.scenarios.conditions import Conditions
from auv_formation_env.scenarios.scenario import make_scenario

from .cloning import fit_regression
from .evaluation import steady_metrics
from .features import FEATURE_DIM, FEATURE_VERSION, body_features
from .helptext import command_parser

ROOT = Path(__file__).resolve().parent.parent


def student_net(stack: int, hidden: list[int], extra: int = 0) -> th.nn.Sequential:
    layers: list[th.nn.Module] = []
    width = stack * FEATURE_DIM + extra
    for w in hidden:
        layers += [th.nn.Linear(width, w), th.nn.Tanh()]
        width = w
    return th.nn.Sequential(*layers, th.nn.Linear(width, 6))


def _layers(net: th.nn.Sequential) -> list[tuple[np.ndarray, np.ndarray]]:
    """The network's (weight, bias) pairs as float32 copies, in order."""
    lins = [m for m in net if isinstance(m, th.nn.Linear)]
    return [(m.weight.detach().numpy().astype(np.float32), m.bias.detach().numpy().astype(np.float32)) for m in lins]


def _numpy(net: th.nn.Sequential) -> NumpyActor:
    return NumpyActor(_layers(net), "tanh", "none")


def export_memory(net: th.nn.Sequential, folder: Path, stack: int, name: str, inputs: tuple[str, ...] = ()) -> None:
    """The pickle-free checkpoint (the format of :mod:`baselines.actor`, with ``stack``)."""
    from safetensors.numpy import save_file

    layers = _layers(net)
    tensors: dict[str, np.ndarray] = {}
    for k, (w, b) in enumerate(layers):
        tensors[f"layer{k}.weight"], tensors[f"layer{k}.bias"] = w, b
    desc = {
        "format": ACTOR_FORMAT,
        "algo": "dagger",
        "layers": [f"layer{k}" for k in range(len(layers))],
        "activation": "tanh",
        "squash": "none",
        "obs_dim": stack * FEATURE_DIM + len(inputs),
        "act_dim": 6,
        "stack": stack,
        "inputs": list(inputs),
        "name": name,
        "action_type": "acceleration",
        "feature_version": FEATURE_VERSION,
        "residual": False,
        "residual_scale": 0.0,
    }
    folder.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(folder / ACTOR_WEIGHTS))
    (folder / ACTOR_JSON).write_text(json.dumps(desc, indent=2) + "\n")


def _fit(net: th.nn.Sequential, x: np.ndarray, y: np.ndarray, cfg: dict[str, Any], epochs: int) -> float:
    """Regress ``net`` on (x, y) with the symmetric-log loss (docs/rl.md); the last epoch's loss."""
    lr, scale = cfg.get("lr", 1e-3), float(cfg.get("symlog_scale", 0.01))
    return fit_regression(net.parameters(), net, x, y, lr, scale, epochs)


def training_conditions(cfg: dict[str, Any]) -> list[tuple[str, Conditions]]:
    """The domain randomisation: ``[[conditions]]`` tables (a ``name`` and Conditions fields)."""
    out = []
    for entry in cfg["conditions"]:
        fields = {k: v for k, v in entry.items() if k != "name"}
        out.append((str(entry["name"]), Conditions.from_dict(fields)))
    return out


def _version(cfg: dict[str, Any]) -> int:
    """The env version of the rollouts (the config pins the one its checkpoints were trained on)."""
    from auv_formation_env.envs.options import ENV_VERSION, check_env_version

    return int(check_env_version(cfg.get("env_version", ENV_VERSION)))


def _scenario(cfg: dict[str, Any]) -> Any:
    sc = make_scenario(cfg.get("scenario", "paper"))
    return sc.replace(init_pos_noise=cfg.get("init_pos_noise", 1.0), init_att_noise=cfg.get("init_att_noise", 0.05))


def validate(actor: Any, cfg: dict[str, Any]) -> dict[str, float]:
    """Steady formation RMS (second half) on the validation conditions and seeds; inf where a run failed."""
    sc = _scenario(cfg)
    seeds = list(cfg.get("validation_seeds", [100, 101]))
    out: dict[str, float] = {}
    for name, cond in training_conditions({"conditions": cfg["validation"]}):
        eps = rollout_batch(
            sc.replace(conditions=cond),
            lambda env: MemoryPolicy(actor, env, cfg["stack"], inputs=tuple(cfg.get("inputs", ()))),
            seeds,
            action_type="acceleration",
            env_version=_version(cfg),
        )
        vals = [steady_metrics(ep, t0=sc.duration / 2)["formation_pos_rms"] for ep in eps]  # inf if lost
        out[f"val_{name}"] = float(np.mean(vals))
    out["score"] = float(np.exp(np.mean(np.log(list(out.values())))))
    return out


def train(cfg: dict[str, Any], seed: int, out: Path) -> dict[str, Any]:
    """DAgger with the privileged teacher over the condition mix; writes the best round's checkpoint."""
    th.manual_seed(seed)
    rng = np.random.default_rng(seed)
    stack = int(cfg["stack"])
    sc = _scenario(cfg)
    conds = training_conditions(cfg)
    fleets = int(cfg.get("fleets", 4))
    start = cfg.get("start", {"scenario": 0.4, "near": 0.4, "offset": 0.2, "time_range": 20.0})
    venvs = [
        FormationVecEnv(
            num_fleets=fleets,
            scenario=sc.replace(conditions=c),
            seed=seed * 100_000 + 1000 * k,
            action_type="acceleration",
            start=start,
            threads=1,
            env_version=_version(cfg),
        )
        for k, (_, c) in enumerate(conds)
    ]
    teachers = [BioinspiredSMC(v) for v in venvs]
    N = venvs[0].n_agents
    inputs = tuple(cfg.get("inputs", ()))
    net = student_net(stack, list(cfg.get("hidden", [256, 256])), len(inputs))
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    rounds = 1 + int(cfg.get("dagger_rounds", 3))
    every = int(cfg.get("record_every", 2))
    history: list[dict[str, Any]] = []
    best = (np.inf, -1)
    t_start = time.perf_counter()
    for rnd in range(rounds):
        student = _numpy(net) if rnd else None
        hists = [History(stack) for _ in venvs]
        raws = [v.reset().reshape(v.num_fleets, N, -1) for v in venvs]
        for t in teachers:
            t.reset()
        fresh = [np.zeros((v.num_fleets, N), dtype=bool) for v in venvs]
        for step in range(int(cfg.get("rollout_steps", 2000))):
            for k, (venv, teacher) in enumerate(zip(venvs, teachers, strict=True)):
                label = teacher.act(venv.task.ideal_observations())  # the privileged teacher
                x = hists[k].push(body_features(raws[k]), fresh[k]).reshape(-1, stack * FEATURE_DIM)
                x = np.concatenate([x, extra_inputs(raws[k], inputs, conds[k][1].delay_steps).reshape(len(x), -1)], 1)
                if step % every == 0:
                    xs.append(x.copy())
                    ys.append(label.reshape(-1, 6).astype(np.float32))
                act = label.reshape(-1, 6) if student is None else student(x)
                noisy = np.clip(act + rng.normal(0, cfg.get("noise", 0.03), act.shape), -1, 1)
                venv.step_async(noisy)
                obs, _, dones, _ = venv.step_wait()
                raws[k] = obs.reshape(venv.num_fleets, N, -1)
                done_fleets = dones.reshape(venv.num_fleets, N)[:, 0]
                fresh[k] = np.repeat(done_fleets[:, None], N, axis=1)
                if done_fleets.any():
                    teacher.reset(env_ids=np.flatnonzero(done_fleets))
        epochs = cfg.get("epochs", 30) if rnd == 0 else cfg.get("dagger_epochs", 15)
        loss = _fit(net, np.concatenate(xs), np.concatenate(ys), cfg, int(epochs))
        val = validate(_numpy(net), cfg)
        history.append({"round": rnd, "samples": int(sum(len(x) for x in xs)), "loss": loss, **val})
        print(f"round {rnd}: {history[-1]}", file=sys.stderr, flush=True)
        if val["score"] < best[0]:
            best = (val["score"], rnd)
            export_memory(net, out, stack, cfg.get("name", "memory"), inputs)
    if best[1] < 0:  # no round survived every validation episode: keep the last one, and say so
        print("warning: no round survived validation; writing the last round's student", file=sys.stderr)
        export_memory(net, out, stack, cfg.get("name", "memory"), inputs)
    return {
        "rounds": history,
        "best_round": best[1] if best[1] >= 0 else None,
        "best_validation_score": best[0],
        "wall_s": round(time.perf_counter() - t_start, 1),
    }


def select(folder: Path) -> dict[str, Any]:
    """Write ``selected.json``: the training seed with the median validation score (never the best)."""
    scores = {}
    for meta_path in sorted(folder.glob("seed_*/meta.json")):
        meta = json.loads(meta_path.read_text())
        scores[meta_path.parent.name] = float(meta["best_validation_score"])
    if not scores:
        raise FileNotFoundError(f"no trained seeds (seed_*/meta.json) under {folder}")
    order = sorted(scores, key=scores.get)
    chosen = order[(len(order) - 1) // 2]
    sel = {"seed_folder": chosen, "rule": "median validation score over seeds", "validation_scores": scores}
    (folder / "selected.json").write_text(json.dumps(sel, indent=2) + "\n")
    return sel


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m baselines.memory", __doc__)
    ap.add_argument("--config", type=Path, default=ROOT / "baselines" / "configs" / "memory.toml")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--select", action="store_true", help="only write selected.json (the median seed) and stop")
    args = ap.parse_args(argv)
    cfg = tomllib.loads(args.config.read_text())
    if args.select:
        print(json.dumps(select(ROOT / "baselines" / "checkpoints" / cfg.get("name", "memory")), indent=2))
        return 0
    seed = cfg.get("seed", 0) if args.seed is None else args.seed
    out = args.out or ROOT / "baselines" / "checkpoints" / cfg.get("name", "memory") / f"seed_{seed}"
    out.mkdir(parents=True, exist_ok=True)
    th.set_num_threads(int(cfg.get("torch_threads", 1)))
    command = "python -m baselines.memory " + " ".join(sys.argv[1:] if argv is None else argv)
    result = train(cfg, seed, out)
    meta = {
        "name": cfg.get("name", "memory"),
        "algo": "dagger",
        "teacher": "bioinspired SMC on ideal observations (privileged)",
        "action_type": "acceleration",
        "env_version": _version(cfg),
        "feature_version": FEATURE_VERSION,
        "residual": False,
        "stack": int(cfg["stack"]),
        "inputs": list(cfg.get("inputs", [])),
        "seed": seed,
        "config": cfg,
        "command": command,
        **result,
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    print(json.dumps({k: v for k, v in meta.items() if k != "config"}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
