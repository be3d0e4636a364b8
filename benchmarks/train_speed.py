"""End-to-end PPO training speed: own FormationVecEnv vs SuperSuit's conversion of the ParallelEnv.

``python benchmarks/train_speed.py [--steps 65536]`` trains the same PPO (64x64
MLP, n_steps 256, 16 fleets x 4 agents = 64 sub-environments, raw observations)
on both paths and prints agent-steps/s and the ratio, measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from auv_formation_env import parallel_env
from auv_formation_env.sb3_vec_env import FormationVecEnv


def supersuit_env(fleets: int):  # noqa: ANN201
    import supersuit as ss

    venv = ss.pettingzoo_env_to_vec_env_v1(parallel_env("paper", duration=8.0))
    return ss.concat_vec_envs_v1(venv, fleets, num_cpus=0, base_class="stable_baselines3")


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
    own = speed(FormationVecEnv(num_fleets=args.fleets, duration=8.0, seed=0), args.steps)
    print(f"own FormationVecEnv : {own:10,.0f} agent-steps/s")
    try:
        ss = speed(supersuit_env(args.fleets), args.steps)
    except Exception as exc:  # report, do not hide, a SuperSuit incompatibility
        print(f"SuperSuit path failed: {type(exc).__name__}: {exc}")
        return
    print(f"SuperSuit concat    : {ss:10,.0f} agent-steps/s")
    print(f"speed-up            : {own / ss:.2f}x")


if __name__ == "__main__":
    main()
