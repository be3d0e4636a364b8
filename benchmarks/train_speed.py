"""End-to-end PPO training speed: own FormationVecEnv vs SuperSuit's conversion of the ParallelEnv.

``python benchmarks/train_speed.py [--steps 65536]`` trains the same PPO (64x64
MLP, n_steps 256, 16 fleets x 4 agents = 64 sub-environments, raw observations)
on both paths and prints agent-steps/s and the ratio, measured in the same run,
for the VecEnv step alone and for ``PPO.learn`` end to end (where the torch
update dominates).

``--recipe [RUNG ...]`` times the from-scratch recipe exactly as ``baselines.train`` builds it
(the rung's config in ``baselines/configs/scratch/``: its VecEnv, features, network and PPO settings,
one torch and one numba thread), end to end: rollouts, updates and the evaluation episodes the
config schedules, as agent-steps/s over ``--steps`` after one warm-up rollout. Run it on an idle
machine: the figure is one core's.

The time splits as ``--threads``'s does, with the evaluations in "rest".

``--floor [RUNG]`` bounds what a torch learner of the recipe can reach on this core: the rung's own
network, rollout and minibatches, timed as bare arithmetic with no learner around it (the VecEnv's
steps alone; the actor's and critic's forward passes on each step's rows; each minibatch's forward,
PPO loss, backward, gradient clipping and Adam step on a rollout's worth of data), summed per rollout.
The update is also timed with SB3's own ``nn.Tanh`` in place of training's ``FastTanh``, the two
interleaved in one process. Last, the update's matrix products in GFLOP (from the network's layer
shapes) against the rate they run at here, the rate they would need for 100 k agent-steps/s, and
what this core gives one large matrix product (about its practical peak).

``--ops`` prints one torch thread's throughput of the MLP's elementwise operations on a PPO minibatch:
the activation (tanh) is most of the update's elementwise time.

``--threads`` instead trains the pure policies' PPO (256x256, 128 sub-environments: 32 fleets x 4
agents, body-frame features) on the batched env at numba threads 1 and 2 (torch 1 and 2 threads
alike) and splits the wall time: the env's ``step_wait``, PPO's update (``train``), and the rest
(the policy's forward passes during the rollout, the buffer, the features).
"""

from __future__ import annotations

import argparse
import copy
import time
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecMonitor

from auv_formation_env import parallel_env
from auv_formation_env.envs.sb3_vec_env import FormationVecEnv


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


class UpdateClock(BaseCallback):
    """The wall time of PPO's updates: from each rollout's end to the next rollout's start, and after the
    last one to ``stop()`` (SB3 calls ``train`` between them). A callback, so the model stays picklable
    for the evaluations' saves."""

    def __init__(self) -> None:
        super().__init__()
        self.update, self._mark = 0.0, None

    def _on_rollout_end(self) -> None:
        self._mark = time.perf_counter()

    def _on_rollout_start(self) -> None:
        self.stop()

    def _on_step(self) -> bool:
        return True

    def stop(self) -> None:
        if self._mark is not None:
            self.update += time.perf_counter() - self._mark
            self._mark = None


def timed_learn(model, venv, steps: int, callback: Any = None) -> dict[str, float]:  # noqa: ANN001
    """``model.learn(steps)`` continued, with its wall time split: the env's ``step_wait`` (``venv``'s,
    wrapped), PPO's update (:class:`UpdateClock`) and the rest (forward passes, buffer, callbacks)."""
    clock, updates = {"env": 0.0}, UpdateClock()
    step_wait = venv.step_wait

    def timed_step_wait():  # noqa: ANN202
        t = time.perf_counter()
        out = step_wait()
        clock["env"] += time.perf_counter() - t
        return out

    venv.step_wait = timed_step_wait
    t = time.perf_counter()
    model.learn(
        steps, reset_num_timesteps=False, callback=updates if callback is None else CallbackList([callback, updates])
    )
    updates.stop()
    wall = time.perf_counter() - t
    return {"wall": wall, "env": clock["env"], "update": updates.update, "rest": wall - clock["env"] - updates.update}


def shares(r: dict[str, float]) -> str:
    """The env, update and rest columns: seconds and share of the wall time."""
    cells = [f"{r[x]:.1f} ({100 * r[x] / r['wall']:.0f} %)" for x in ("env", "update", "rest")]
    return " ".join(f"{c:>12s}" for c in cells)


def breakdown(threads: int, steps: int) -> dict[str, float]:
    """PPO.learn at ``threads`` (numba and torch): agent-steps/s and where the wall time goes."""
    from baselines.features import FEATURE_SPACE, body_features

    torch.set_num_threads(threads)
    venv = FormationVecEnv(
        num_fleets=32, duration=8.0, seed=0, threads=threads, obs_transform=body_features,
        observation_space=FEATURE_SPACE, action_type="acceleration",
    )  # fmt: skip
    model = PPO(
        "MlpPolicy", VecMonitor(venv), n_steps=256, batch_size=4096, n_epochs=5, seed=0, device="cpu", verbose=0,
        policy_kwargs={"net_arch": {"pi": [256, 256], "vf": [256, 256]}},
    )  # fmt: skip
    model.learn(256 * venv.num_envs)  # warm-up (compilation)
    r = timed_learn(model, venv, steps)
    return {"rate": steps / r["wall"], **r}


def recipe(rung: str, steps: int, learner: str = "sb3") -> dict[str, float]:
    """The from-scratch recipe of ``rung`` (its config, as baselines.train builds it): agent-steps/s end to end.
    ``learner``: ``sb3`` (SB3's PPO as the config has it) or ``bf16`` (the same with ``precision = "bfloat16"``)."""
    import tempfile
    from pathlib import Path

    import tomllib

    from baselines.config import make_vec_env
    from baselines.evaluation import EvalCallback
    from baselines.learning import _make_model

    cfg = tomllib.loads((Path(__file__).parent.parent / "baselines/configs/scratch" / f"{rung}.toml").read_text())
    cfg |= {"precision": LEARNERS[learner]}
    torch.set_num_threads(cfg.get("torch_threads", 1))
    venv = VecMonitor(make_vec_env(cfg, 0))
    with tempfile.TemporaryDirectory() as tmp:
        model, _ = _make_model(cfg, venv, 0, Path(tmp), None)
        rollout = cfg["hyperparameters"]["n_steps"] * venv.num_envs
        model.learn(rollout)  # warm-up (compilation, the first evaluation's env)
        r = timed_learn(model, venv.venv, steps, EvalCallback(cfg, Path(tmp), cfg.get("eval_freq", 100_000)))
    n = model.num_timesteps - rollout
    return {"rate": n / r["wall"], "steps": n, **r}


#: ``--learner``: each learner's ``precision`` (the same SB3 PPO; bf16's update in bfloat16)
LEARNERS = {"sb3": "float32", "bf16": "bfloat16"}


def _median_time(fn, repeats: int = 5) -> float:  # noqa: ANN001
    """Median wall time of ``fn()`` over ``repeats`` calls, after one untimed call."""
    fn()
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t)
    return float(np.median(runs))


def floor(rung: str) -> dict[str, float]:
    """Seconds per rollout of the recipe's bare arithmetic (see the module docstring) and the rate it bounds."""
    import tempfile
    from pathlib import Path

    import tomllib

    from baselines.config import make_vec_env
    from baselines.learning import FastTanh, _float32_head, _make_model

    cfg = tomllib.loads((Path(__file__).parent.parent / "baselines/configs/scratch" / f"{rung}.toml").read_text())
    torch.set_num_threads(cfg.get("torch_threads", 1))
    hp = cfg["hyperparameters"]
    venv = make_vec_env(cfg, 0)
    with tempfile.TemporaryDirectory() as tmp:
        model, _ = _make_model(cfg, VecMonitor(venv), 0, Path(tmp), None)
    pol, n_steps, n = model.policy, hp["n_steps"], venv.num_envs
    obs = venv.reset()
    acts = np.random.default_rng(0).uniform(-1, 1, (8, n, venv.action_space.shape[0])).astype(np.float32)

    def env() -> None:
        for k in range(n_steps):
            venv.step(acts[k % 8])

    rows = torch.as_tensor(obs)

    def forward() -> None:
        with torch.no_grad():
            for _ in range(n_steps):
                pi, vf = pol.mlp_extractor(rows)
                pol.action_net(pi), pol.value_net(vf)

    size, batch = n_steps * n, hp["batch_size"]
    x = torch.randn(batch, rows.shape[1])
    a = torch.as_tensor(acts[0][np.arange(batch) % n])
    adv, old_lp, ret = torch.randn(batch), torch.randn(batch), torch.randn(batch)
    clip = hp.get("clip_range", 0.2)

    def update(pol, bf16: bool = False) -> None:  # noqa: ANN001
        for _ in range(hp.get("n_epochs", 10) * (size // batch)):
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                values, log_prob, _ = pol.evaluate_actions(x, a)
            ratio = torch.exp(log_prob - old_lp)
            loss = -torch.min(adv * ratio, adv * torch.clamp(ratio, 1 - clip, 1 + clip)).mean()
            loss = loss + 0.5 * ((ret - values.flatten()) ** 2).mean()
            pol.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(pol.parameters(), hp.get("max_grad_norm", 0.5))
            pol.optimizer.step()

    # the update with SB3's own nn.Tanh too, interleaved with the training's FastTanh in one process
    plain = copy.deepcopy(pol)
    for m in list(plain.modules()):
        for name, child in list(m.named_children()):
            if isinstance(child, FastTanh):
                setattr(m, name, torch.nn.Tanh())
    # and in bfloat16 (precision = "bfloat16": the hidden layers under autocast, the heads in float32)
    half = copy.deepcopy(pol)
    for head in (half.action_net, half.value_net):
        head.forward = _float32_head.__get__(head)
    variants = {"update": pol, "update_tanh": plain, "update_bf16": half}
    for key, p in variants.items():
        update(p, key == "update_bf16")  # (untimed: the first update's allocations)
    rounds: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(5):
        for key, p in variants.items():
            t = time.perf_counter()
            update(p, key == "update_bf16")
            rounds[key].append(time.perf_counter() - t)
    r = {"env": _median_time(env), "forward": _median_time(forward), "size": size}
    r |= {k: float(np.median(v)) for k, v in rounds.items()}
    r["rate"] = size / (r["env"] + r["forward"] + r["update"])
    r["rate_bf16"] = size / (r["env"] + r["forward"] + r["update_bf16"])
    # the update's matrix products: per sample and linear layer, in x out multiply-adds forward and about
    # twice that backward (the gradients of the weights and of the layer's input), 2 flops each
    macs = sum(m.in_features * m.out_features for m in pol.modules() if isinstance(m, torch.nn.Linear))
    r["gflop_update"] = 6 * macs * hp.get("n_epochs", 10) * (size // batch) * batch / 1e9
    # what the update alone would have to sustain for 100 k agent-steps/s with this env and forward pass
    left = size / 100_000 - r["env"] - r["forward"]
    r["gflops_needed"] = r["gflop_update"] / left if left > 0 else float("inf")
    # against what this core gives one large matrix product, about its practical peak
    big = torch.randn(2048, 2048)
    r["gflops_peak"] = 2 * 2048**3 / 1e9 / _median_time(lambda: torch.mm(big, big))
    return r


def torch_ops() -> None:
    """One torch thread's throughput of the MLP's elementwise operations on a PPO minibatch (8192 x 64)."""
    torch.set_num_threads(1)
    x = torch.randn(8192, 64)
    from baselines.learning import FastTanh

    ops = {
        "tanh (the MLP's activation)": torch.tanh, "tanh as 2 sigmoid(2x) - 1 (FastTanh)": FastTanh(),
        "sigmoid": torch.sigmoid, "exp": torch.exp, "relu": torch.relu, "x * 2": lambda t: t * 2.0,
    }  # fmt: skip
    print(f"{'torch op on 8192 x 64 float32, one thread':42s} {'us':>8s} {'G values/s':>11s}")
    for name, op in ops.items():

        def fifty(op=op) -> None:  # noqa: ANN001  (no result kept: fresh buffers cost more than the ops here)
            for _ in range(50):
                op(x)

        dt = _median_time(fifty) / 50
        print(f"{name:42s} {dt * 1e6:8.0f} {x.numel() / dt / 1e9:11.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=65536)
    ap.add_argument("--fleets", type=int, default=16)
    ap.add_argument("--threads", action="store_true", help="PPO at 1 and 2 threads, with the time split")
    ap.add_argument("--recipe", nargs="*", metavar="RUNG", help="time the from-scratch recipe of these rungs")
    ap.add_argument("--ops", action="store_true", help="torch's elementwise throughput on a PPO minibatch")
    ap.add_argument("--floor", nargs="?", const="paper", metavar="RUNG", help="the recipe's bare arithmetic")
    ap.add_argument(
        "--learner", default="sb3", choices=[*LEARNERS, "all"],
        help="with --recipe: sb3, bf16 (its update in bfloat16) or all, alternated (--rounds each)",
    )  # fmt: skip
    ap.add_argument("--rounds", type=int, default=2, help="with --learner all: runs of each learner, alternated")
    args = ap.parse_args()
    if args.floor:
        r = floor(args.floor)
        print(f"the {args.floor} recipe's bare arithmetic, one rollout of {r['size']:,} agent-steps, one thread")
        rows = (
            ("env", "VecEnv steps"), ("forward", "rollout forward passes"), ("update", "PPO update (FastTanh)"),
            ("update_tanh", "  the same with nn.Tanh"), ("update_bf16", "  the same in bfloat16"),
        )  # fmt: skip
        for k, label in rows:
            print(f"  {label:28s} {r[k]:7.3f} s")
        print(f"  -> at most {r['rate']:,.0f} agent-steps/s for a torch learner of this recipe on this core")
        print(f"  -> at most {r['rate_bf16']:,.0f} agent-steps/s with the update in bfloat16")
        print(
            f"  the update's matrix products: {r['gflop_update']:.1f} GFLOP per rollout, "
            f"{r['gflop_update'] / r['update']:.0f} GFLOP/s here; 100 k agent-steps/s needs "
            f"{r['gflops_needed']:.0f} GFLOP/s in the update alone"
        )
        print(f"  one 2048 x 2048 matrix product on this core: {r['gflops_peak']:.0f} GFLOP/s")
        return
    if args.ops:
        torch_ops()
        return
    if args.recipe is not None:
        print(
            f"{'rung':12s} {'agent-steps':>12s} {'wall [s]':>9s} {'agent-steps/s':>14s} {'env':>12s} {'PPO update':>12s} {'rest':>12s}"
        )
        learners = list(LEARNERS) if args.learner == "all" else [args.learner]
        for rung in args.recipe or ["single_line", "paper"]:
            rates: dict[str, list[float]] = {k: [] for k in learners}
            for _ in range(args.rounds if len(learners) > 1 else 1):
                for learner in learners:
                    r = recipe(rung, args.steps, learner)
                    rates[learner].append(r["rate"])
                    label = rung if learner == "sb3" else f"{rung}/{learner}"
                    print(f"{label:12s} {r['steps']:12,.0f} {r['wall']:9.1f} {r['rate']:14,.0f} {shares(r)}")
            if len(learners) > 1:
                med = {k: float(np.median(v)) for k, v in rates.items()}
                print(f"  {rung}: median agent-steps/s " + ", ".join(f"{k} {v:,.0f}" for k, v in med.items())
                      + "; " + ", ".join(f"{k}/sb3 {v / med['sb3']:.2f}" for k, v in med.items() if k != "sb3"))  # fmt: skip
        return
    if args.threads:
        print(f"{'threads':>7s} {'agent-steps/s':>14s} {'wall [s]':>9s} {'env':>12s} {'PPO update':>12s} {'rest':>12s}")
        for k in (1, 2):
            r = breakdown(k, args.steps)
            print(f"{k:7d} {r['rate']:14,.0f} {r['wall']:9.1f} {shares(r)}")
        return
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
