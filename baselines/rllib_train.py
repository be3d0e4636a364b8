"""Train a shared policy with RLlib on the PettingZoo env: ``python -m baselines.rllib_train``.

The path for a user whose training outgrows one machine: RLlib's PPO (new API stack) on
``ParallelPettingZooEnv`` with one RLModule shared by every agent (``policy_mapping_fn``
maps each AUV to it), env runners as Ray workers (``--env-runners K``, on a local Ray
instance or the cluster at ``--address``). Each agent acts on its own body-frame features
(:func:`baselines.features.body_features`, the SB3 baselines' features, applied by a thin
PettingZoo wrapper), at the acceleration level. After ``--iterations`` training iterations
the module's deterministic action is evaluated on the paper episode with the same metrics as
the SB3 baselines, and ``--out`` receives ``result.json`` (iterations, agent-steps, wall
time, the evaluation) and the RLlib checkpoint.

Needs the ``rllib`` extra (RLlib pins its own Gymnasium: 1.2.2 for Ray 2.61).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from auv_formation_env import parallel_env

from .features import FEATURE_SPACE, body_features
from .helptext import command_parser

ENV_NAME = "auv_formation_features"


class FeatureParallelEnv(ParallelEnv):
    """The PettingZoo ParallelEnv with each agent's observation mapped to its 33 features.

    The features are a function of that agent's own observation, so the policy stays
    decentralised; everything else (actions, rewards, infos, agents) passes through.
    """

    metadata = {"name": "auv_formation_features", "is_parallelizable": True}

    def __init__(self, **options: Any) -> None:
        self.env = parallel_env(options.pop("scenario", "paper"), **options)
        self.possible_agents = list(self.env.possible_agents)
        self.agents: list[str] = []
        self.render_mode = None

    @property
    def unwrapped(self) -> FeatureParallelEnv:
        return self

    def observation_space(self, agent: str) -> Any:
        return FEATURE_SPACE

    def action_space(self, agent: str) -> Any:
        return self.env.action_space(agent)

    def _features(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: body_features(o) for a, o in obs.items()}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.agents)
        return self._features(obs), infos

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        obs, rew, term, trunc, infos = self.env.step(actions)
        self.agents = list(self.env.agents)
        return self._features(obs), rew, term, trunc, infos

    def state(self) -> np.ndarray:
        return self.env.state()

    def close(self) -> None:
        self.env.close()


class RLlibPolicy:
    """The trained RLModule's deterministic action (the Gaussian's mean, clipped) on each agent's features."""

    def __init__(self, module: Any, env: Any) -> None:
        self.module = module
        self.agents = list(getattr(env, "unwrapped", env).possible_agents)

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        import torch

        feats = body_features(np.asarray(obs).reshape(-1, np.shape(obs)[-1]))
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(feats)})
        mean = out["action_dist_inputs"][:, :6].numpy().astype(float)
        return np.clip(mean, -1.0, 1.0).reshape(np.shape(obs)[:-1] + (6,))

    def __call__(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        names = list(observations)
        a = self.act(np.stack([observations[n] for n in names]))
        return {n: a[k].astype(np.float32) for k, n in enumerate(names)}


def build(env_runners: int, seed: int, train_batch: int) -> Any:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env

    # 8 s episodes with the training starts of the SB3 recipe (docs/rl.md), acceleration level
    options = {
        "action_type": "acceleration",
        "duration": 8.0,
        "start": {"scenario": 0.25, "near": 0.5, "offset": 0.25, "time_range": 20.0},
    }  # noqa: E501
    register_env(ENV_NAME, lambda cfg: ParallelPettingZooEnv(FeatureParallelEnv(**(options | dict(cfg)))))
    return (
        PPOConfig()
        .environment(ENV_NAME)
        .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *args, **kwargs: "shared")
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={"shared": RLModuleSpec(model_config=DefaultModelConfig(fcnet_hiddens=[256, 256]))}
            )
        )
        .training(
            train_batch_size_per_learner=train_batch,
            minibatch_size=min(train_batch, 1024),
            num_epochs=5,
            lr=3e-4,
            gamma=0.995,
        )  # fmt: skip
        .debugging(seed=seed)
    )


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m baselines.rllib_train", __doc__)
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--env-runners", type=int, default=1)
    ap.add_argument("--train-batch", type=int, default=4000, help="agent-steps per iteration")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--address", default=None, help="a running Ray cluster (default: a local instance)")
    ap.add_argument("--out", type=Path, default=Path("results/rllib"))
    args = ap.parse_args(argv)
    import ray

    from auv_formation_env.envs.rollout import rollout_batch
    from auv_formation_env.metrics import episode_metrics

    ray.init(address=args.address, num_cpus=None if args.address else args.env_runners + 1,
             include_dashboard=False, log_to_driver=False)  # fmt: skip
    try:
        algo = build(args.env_runners, args.seed, args.train_batch).build_algo()
        start = time.perf_counter()
        history = []
        for k in range(args.iterations):
            r = algo.train()
            steps = int(
                r.get(
                    "num_env_steps_sampled_lifetime", r.get("env_runners", {}).get("num_env_steps_sampled_lifetime", 0)
                )
            )
            history.append({"iteration": k + 1, "env_steps": steps, "wall_s": round(time.perf_counter() - start, 1)})
            print(f"  iteration {k + 1}: {steps} env steps, {history[-1]['wall_s']} s", flush=True)
        wall = time.perf_counter() - start
        module = algo.get_module("shared")
        args.out.mkdir(parents=True, exist_ok=True)
        algo.save_to_path(str((args.out / "checkpoint").resolve()))
    finally:
        ray.shutdown()
    ep = rollout_batch("paper", lambda env: RLlibPolicy(module, env), [0], action_type="acceleration")[0]
    if ep.termination_reason is None:
        m = episode_metrics(ep, t0=15.0)
        evaluation = {k: float(m[k]) for k in ("formation_pos_rms", "formation_pos_final", "force_tv")}
    else:
        evaluation = {"lost": ep.termination_reason, "steps_survived": len(ep.t)}
    result = {"iterations": args.iterations, "history": history, "wall_s": round(wall, 1),
              "env_runners": args.env_runners, "seed": args.seed, "paper_episode": evaluation}  # fmt: skip
    (args.out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
