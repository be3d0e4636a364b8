"""End-to-end PPO training speed: own FormationVecEnv vs SuperSuit's conversion of the ParallelEnv.

``python benchmarks/train_speed.py [--steps 65536]`` trains the same PPO (64x64
MLP, n_steps 256, 16 fleets x 4 agents = 64 sub-environments, raw observations)
on both paths and prints agent-steps/s and the ratio, measured in the same run,
for the VecEnv step alone and for ``PPO.learn`` end to end (where the torch
update dominates).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from auv_formation_env import parallel_env
from auv_formation_env.sb3_vec_env import FormationVecEnv


def supersuit_env(fleets: int):  # noqa: ANN201
    import supersuit as ss

    venv = ss.pettingzoo_env_to_vec_env_v1(parallel_env("paper", duration=8.0))
    venv = ss.concat_vec_envs_v1(venv, fleets, num_cpus=0, base_class="stable_baselines3")
    # SuperSuit 3.11's ConcatVecEnv has no seed(), which SB3 >= 2 calls in learn():
    # seed its copies through reset instead (the speed measurement does not depend on it)
    inner = venv.venv

    def seed(seed: int | None = None) -> list[int | None]:
        inner.reset(seed=seed)
        return [seed] * venv.num_envs

    venv.seed = seed
    return venv


def step_rate(venv, steps: int) -> float:  # noqa: ANN001
    """agent-steps/s of the VecEnv alone under random actions (no learning)."""
    venv.reset()
    acts = np.random.default_rng(0).uniform(-0.2, 0.2, (8, venv.num_envs, 6)).astype(np.float32)
    for k in range(20):
        venv.step(acts[k % 8])
    n = max(steps // venv.num_envs, 1)
    t = time.perf_counter()
    for k in range(n):
        venv.step(acts[k % 8])
    return n * venv.num_envs / (time.perf_counter() - t)


def speed(venv, steps: int) -> float:  # noqa: ANN001
    model = PPO(
        "MlpPolicy", VecMonitor(venv), n_steps=256, batch_size=4096, n_epochs=5, seed=0, device="cpu", verbose=0
    )
    model.learn(256 * venv.num_envs)  # warm-up
    t = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=65536)
    ap.add_argument("--fleets", type=int, default=16)
    args = ap.parse_args()
    torch.set_num_threads(1)
    own_env = FormationVecEnv(num_fleets=args.fleets, duration=8.0, seed=0)
    ss_env = supersuit_env(args.fleets)
    print(f"{'agent-steps/s':24s} {'own FormationVecEnv':>20s} {'SuperSuit concat':>17s} {'ratio':>7s}")
    a, b = step_rate(own_env, args.steps * 4), step_rate(ss_env, args.steps * 4)
    print(f"{'VecEnv.step alone':24s} {a:20,.0f} {b:17,.0f} {a / b:6.2f}x")
    a, b = speed(own_env, args.steps), speed(ss_env, args.steps)
    print(f"{'PPO training (learn)':24s} {a:20,.0f} {b:17,.0f} {a / b:6.2f}x")


if __name__ == "__main__":
    main()
