"""The per-step reward of simple policies under each reward version: ``python -m studies.reward_table``.

Writes ``docs/results/reward/reward_table.md`` and the same tables into docs/reward.md (between its markers):

* the mean per-step reward (per agent) of the zero action, of random actions and of the bioinspired
  controller from each start kind (the scenario's, near the reference, offset at rest), under the
  version-1 and version-2 rewards, on the paper scenario as published (100 Hz, force level) and on the
  paper rung of the task ladder (20 Hz, acceleration level at 2 m/s^2);
* the reward of one vehicle held at a distance d from its slot, d from 1 cm to 100 m: where the
  reward is flat (a plateau), only terminations carry a learning signal.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agents import BioinspiredSMC, ZeroPolicy
from auv_formation_env import RewardWeights, SinusoidalDisturbance, StraightLine, make_scenario, parallel_env, rung
from auv_formation_env.envs.rollout import rollout
from baselines.helptext import command_parser
from studies.reporting import write_between_markers

OUT = Path(__file__).resolve().parent.parent / "docs" / "results" / "reward"
DOC = Path(__file__).resolve().parent.parent / "docs" / "reward.md"
KINDS = ("scenario", "near", "offset")
SEEDS = (0, 1, 2)


class NoisePolicy:
    """Uniform random actions in [-1, 1] (seeded): what an untrained Gaussian policy roughly does."""

    def __init__(self, env: object, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        pass

    def __call__(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: self.rng.uniform(-1, 1, 6).astype(np.float32) for a in obs}


POLICIES = {"zero action": ZeroPolicy, "random actions": NoisePolicy, "bioinspired SMC": BioinspiredSMC}


def _mean_reward(options: dict, policy: str, kind: str, version: int) -> tuple[float, int]:
    """Mean per-agent, per-step reward over the seeds' episodes, and how many episodes lost a vehicle."""
    start = {"scenario": 1.0, "near": 0.0, "offset": 0.0} if kind == "scenario" else {kind: 1.0, "scenario": 0.0}
    start["time_range"] = 20.0
    env = parallel_env(**options, env_version=version, start=start, reward_weights=RewardWeights.for_version(version))
    rewards, lost = [], 0
    for seed in SEEDS:
        ep = rollout(env, POLICIES[policy](env), seed=seed)
        rewards.append(ep.reward.mean())
        lost += ep.termination_reason is not None
    return float(np.mean(rewards)), lost


def start_table() -> list[str]:
    settings = {
        "paper, 100 Hz, force": {"scenario": "paper"},
        "paper rung, 20 Hz, acceleration": {"scenario": rung("paper").scenario, **rung("paper").env_options},
    }
    for opts in settings.values():
        opts.pop("env_version", None)
    lines = [
        "| setting | policy | start | v1: mean reward per step | v2: mean reward per step | episodes that lost a vehicle (of 3; the same episodes under both versions) |",
        "|---|---|---|---|---|---|",
    ]
    for label, opts in settings.items():
        for policy in POLICIES:
            for kind in KINDS:
                r1, lost1 = _mean_reward(opts, policy, kind, 1)
                r2, _ = _mean_reward(opts, policy, kind, 2)
                lines.append(f"| {label} | {policy} | {kind} | {r1:.3f} | {r2:.3f} | {lost1} |")
    return lines


def distance_table() -> list[str]:
    """One pinned vehicle at rest on a reference at rest, displaced by d along x: its first step's reward."""
    lines = [
        "| distance to the slot [m] | v1 reward per step | v2 reward per step | v2 slope per doubling of d |",
        "|---|---|---|---|",
    ]
    base = make_scenario("ladder1_single_line").replace(
        trajectory=StraightLine(start=(0.0, 0.0, 10.0), velocity=(0.0, 0.0, 0.0)), init_pos_noise=0.0,
        init_att_noise=0.0, disturbance=SinusoidalDisturbance.none(),
    )  # fmt: skip

    def reward(d: float, version: int) -> float:
        eta = np.array([[d, 0.0, 10.0, 0.0, 0.0, 0.0]])
        env = parallel_env(base.replace(initial_eta=eta), env_version=version)
        env.reset(seed=0)
        _, rew, *_ = env.step({"auv_0": np.zeros(6, np.float32)})
        return float(rew["auv_0"])

    for d in (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0):
        r2, r2_double = reward(d, 2), reward(2 * d, 2)
        lines.append(f"| {d:g} | {reward(d, 1):.3f} | {r2:.4f} | {r2 - r2_double:.4f} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.reward_table", __doc__)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    md = [
        "<!-- written by python -m studies.reward_table -->",
        "### Per-step reward by policy and start kind",
        "",
        f"Mean over agents, steps and the episodes of seeds {SEEDS[0]}-{SEEDS[-1]}; near and offset starts at a "
        "random time in [0, 20] s.",
        "",
        *start_table(),
        "",
        "### Reward against distance",
        "",
        "One pinned vehicle at rest, displaced along x from a slot at rest; the reward of its first step "
        "(zero action, no disturbance).",
        "",
        *distance_table(),
        "",
    ]
    text = "\n".join(md)
    (args.out / "reward_table.md").write_text(text)
    write_between_markers(DOC, "reward_table", text.split("\n", 1)[1])  # (without the first comment line)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
