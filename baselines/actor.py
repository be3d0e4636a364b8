"""Writing the pickle-free actors from SB3 models (training's side); reading and running them is
:mod:`agents.actor`'s (re-exported here for the names checkpoints and scripts use)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from agents.actor import (  # noqa: F401  (re-exported)
    ACTIVATIONS,
    ACTOR_FORMAT,
    ACTOR_JSON,
    ACTOR_WEIGHTS,
    MAX_FILE_BYTES,
    MAX_HEADER_BYTES,
    MAX_JSON_BYTES,
    MAX_LAYERS,
    MAX_STACK,
    MAX_WIDTH,
    SQUASH,
    CheckpointError,
    NumpyActor,
    check_safetensors_header,
    read_actor,
    read_json_object,
    read_regular_file,
)
from auv_formation_env._fields import check_residual_scale
from auv_formation_env.envs.observation import MEMORY_DIM


def sb3_actor_tensors(model: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The actor's weights (name -> float32 array) and its description, from a PPO or SAC model."""
    import torch as th
    from stable_baselines3 import SAC

    if isinstance(model, SAC):
        net, head, activation, squash, algo = model.policy.actor.latent_pi, model.policy.actor.mu, None, "tanh", "sac"
    else:
        net, head, activation, squash, algo = (
            model.policy.mlp_extractor.policy_net,
            model.policy.action_net,
            None,
            "none",
            "ppo",
        )
    linears = [m for m in net if isinstance(m, th.nn.Linear)] + [head]
    acts = {type(m).__name__ for m in net if not isinstance(m, th.nn.Linear)}
    # FastTanh: the training-time nn.Tanh (baselines.learning.fast_activations)
    activation = {"Tanh": "tanh", "FastTanh": "tanh", "ReLU": "relu"}.get(next(iter(acts), "Tanh"))
    if activation is None or len(acts) > 1:
        raise ValueError(f"actor activation {sorted(acts)} is not one of {sorted(ACTIVATIONS)}")
    tensors: dict[str, np.ndarray] = {}
    names = []
    for k, lin in enumerate(linears):
        tensors[f"layer{k}.weight"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        tensors[f"layer{k}.bias"] = lin.bias.detach().cpu().numpy().astype(np.float32)
        names.append(f"layer{k}")
    desc = {"format": ACTOR_FORMAT, "algo": algo, "layers": names, "activation": activation, "squash": squash}
    return tensors, desc


def numpy_actor(model: Any) -> NumpyActor:
    """The deterministic actor of a live SB3 model as the shipped checkpoints run it (for evaluations
    of models whose observation rows carry more than the actor reads, such as a centralised critic's)."""
    tensors, desc = sb3_actor_tensors(model)
    layers = [(tensors[f"{n}.weight"], tensors[f"{n}.bias"]) for n in desc["layers"]]
    return NumpyActor(layers, desc["activation"], desc["squash"])


def _commands(meta: dict[str, Any], act_dim: int) -> int:
    """The command columns of a run whose meta.json records only its env options (one per action)."""
    options = meta.get("env_options")
    return act_dim if isinstance(options, dict) and command_in_options(options) else 0


def memory_time(meta: dict[str, Any]) -> float:
    """The error memory's time constant a run's meta.json records (0: none, or none recorded)."""
    options = meta.get("env_options")
    return float(options.get("error_memory", 0.0) or 0.0) if isinstance(options, dict) else 0.0


def command_in_options(options: dict[str, Any]) -> bool:
    """Whether env options hand each agent its last command (``observe_action``; rate and filter modes'
    default): the one reading of it for training's checkpoints and for exports of older runs."""
    from auv_formation_env.envs.options import check_smoothness

    mode, _, _, observe = check_smoothness(
        options.get("action_mode", "absolute"), options.get("action_rate", 10.0), options.get("action_tau", 0.2),
        options.get("observe_action"),
    )  # fmt: skip
    return observe


def export_actor(model: Any, folder: Path, meta: dict[str, Any]) -> None:
    """Write ``actor.safetensors`` and ``actor.json`` for ``model`` into ``folder`` (the meta's interface)."""
    from safetensors.numpy import save_file

    tensors, desc = sb3_actor_tensors(model)
    act_dim = int(tensors[f"{desc['layers'][-1]}.weight"].shape[0])
    desc |= {
        "obs_dim": int(tensors["layer0.weight"].shape[1]),
        "act_dim": act_dim,
        "name": meta.get("name"),
        "action_type": meta.get("action_type", "force"),
        "feature_version": meta.get("feature_version", 1),
        "residual": bool(meta.get("residual", False)),
        # one number, or one per channel (a tuple, which JSON writes as a list)
        "residual_scale": check_residual_scale(meta.get("residual_scale", 0.0), "residual_scale", None, 1e6),
        # the command's columns: training passes them; an older run's meta.json has only its env options
        "command_inputs": int(meta["command_inputs"]) if "command_inputs" in meta else _commands(meta, act_dim),
        # the error memory's features after the command (error_memory; a run's meta.json records it)
        "memory_inputs": int(meta.get("memory_inputs", MEMORY_DIM if memory_time(meta) else 0)),
        # a residual's controller and its gains, which load_policy rebuilds (None: not a residual)
        "prior": meta.get("prior"),
    }
    folder.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(folder / ACTOR_WEIGHTS))
    (folder / ACTOR_JSON).write_text(json.dumps(desc, indent=2) + "\n")
