"""Where a policy's formation error is: ``python -m studies.error_anatomy POLICY [POLICY ...]``.

A steady RMS says how far the vehicles are from their slots, not why. This command flies each POLICY
(a reference controller's name, or a checkpoint folder or shipped policy's name, flown with the env
options its ``meta.json`` records, as ``studies.score`` does) on the first tasks of a task split, episode
seed 0, and splits each vehicle's position error over the steady window (the second half) in the
reference's path frame: along the reference's velocity (negative: behind its slot), across it in the
horizontal plane (positive: to starboard, the right of the direction of travel, as a body y axis in the
Earth frame's north-east-down axes), and vertical (Earth z, down). For each task it prints the
steady RMS, the fleet's mean offset in each of the three directions, and the share of the mean square
error that a constant offset per vehicle in that frame explains (1: a steady lag or offset, as a
proportional law leaves; 0: a cycle or a wander around the slot). With the task's size, its pinned
vehicles (the only ones that observe the reference) and its current.

    python -m studies.error_anatomy bioinspired_observer_scheduled_bluerov2 \\
        docs/results/benchmark/scratch_thrusters_pilots/K --vehicle bluerov2_heavy --split validation
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from baselines.helptext import command_parser

#: the splits and vehicles ``task_split`` takes here
SPLITS = ("train", "validation", "test", "test_extrapolation")
VEHICLES = ("paper", "bluerov2_heavy")


def path_frame_errors(ep: Any, trajectory: Any) -> np.ndarray:
    """[T, N, 3] position errors (along, across, vertical) of an episode's formation error in the path
    frame of ``trajectory`` at each step's time: along its velocity's direction, the horizontal normal to
    starboard of it (north-east-down: (-t_y, t_x) of a heading t), and Earth z (an error along z is already vertical; along and across are horizontal)."""
    xi = np.asarray(ep.formation_error, float)[..., :3]
    _, vel, _ = trajectory(np.asarray(ep.t, float))
    v = np.asarray(vel, float)[:, :2]  # horizontal direction of travel
    speed = np.linalg.norm(v, axis=1, keepdims=True)
    t_hat = np.where(speed > 1e-9, v / np.maximum(speed, 1e-12), np.array([1.0, 0.0]))
    n_hat = np.stack([-t_hat[:, 1], t_hat[:, 0]], axis=1)  # to starboard (z down)
    along = np.einsum("tnk,tk->tn", xi[..., :2], t_hat)
    across = np.einsum("tnk,tk->tn", xi[..., :2], n_hat)
    return np.stack([along, across, xi[..., 2]], axis=-1)


def anatomy(ep: Any, trajectory: Any) -> dict[str, float]:
    """The steady window's (second half) RMS, the fleet's mean offset along, across and vertical, and
    the share of the mean square error the vehicles' constant offsets explain; inf if a vehicle was lost."""
    if ep.termination_reason is not None:
        return dict.fromkeys(("rms", "along", "across", "vertical", "offset_share"), float("inf"))
    t = np.asarray(ep.t, float)
    window = t >= t[-1] / 2
    e = path_frame_errors(ep, trajectory)[window]  # [T, N, 3]
    mean_square = float(np.mean(np.sum(e**2, axis=-1)))
    offsets = e.mean(axis=0)  # [N, 3]: each vehicle's constant offset in the path frame
    share = float(np.mean(np.sum(offsets**2, axis=-1)) / mean_square) if mean_square > 0 else 0.0
    fleet = offsets.mean(axis=0)
    return {"rms": mean_square**0.5, "along": float(fleet[0]), "across": float(fleet[1]),
            "vertical": float(fleet[2]), "offset_share": share}  # fmt: skip


def fly(spec: str, scenario: Any) -> Any:
    """One episode (seed 0) of ``spec`` on ``scenario``, in the env the policy acts in
    (:func:`agents.registry.policy_env`: the force level for a controller, a checkpoint's recorded options)."""
    from agents.registry import make_policy, policy_env
    from auv_formation_env.envs.rollout import rollout

    env = policy_env(spec, scenario)
    return rollout(env, make_policy(spec, env), seed=0)


def table(specs: list[str], split: str, tasks: int, vehicle: str) -> str:
    """The markdown table: one row per (policy, task)."""
    from auv_formation_env import task_split

    scenarios = task_split(split, tasks, vehicle=vehicle)
    lines = [
        f"`task_split({split!r}, {tasks}, vehicle={vehicle!r})`, episode seed 0, the second half of each episode;"
        " offsets in the reference's path frame [m] (along < 0: behind the slot; across > 0: to starboard of it; "
        "vertical > 0: below it)",
        "",
        "| policy | task | vehicles (pinned) | reference | current [m/s] | steady RMS [m] | along | across | "
        "vertical | share of the error a constant offset explains |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for spec in specs:
        for k, sc in enumerate(scenarios):
            a = anatomy(fly(spec, sc), sc.trajectory)
            current = float(np.hypot(*sc.conditions.current[:2])) if sc.conditions.current is not None else 0.0
            pinned = int(np.count_nonzero(sc.graph.pinning))
            speed = _speed(sc.trajectory)
            lines.append(
                f"| `{Path(spec).name}` | {k} | {sc.n_agents} ({pinned}) | {type(sc.trajectory).__name__}, "
                f"{speed:.2f} m/s | {current:.2f} | {a['rms']:.3f} | {a['along']:+.3f} | {a['across']:+.3f} | "
                f"{a['vertical']:+.3f} | {a['offset_share']:.2f} |"
            )
            print(lines[-1], flush=True)
    return "\n".join(lines) + "\n"


def _speed(trajectory: Any) -> float:
    """The reference's speed at t = 30 s (every built-in kind here is at constant speed by then)."""
    _, vel, _ = trajectory(np.array([30.0]))
    return float(np.linalg.norm(np.asarray(vel)[0, :3]))


def main(argv: list[str] | None = None) -> int:
    ap = command_parser("python -m studies.error_anatomy", __doc__)
    ap.add_argument("policies", nargs="+", help="reference controllers' names or checkpoint folders")
    ap.add_argument("--split", default="validation", choices=SPLITS)
    ap.add_argument("--tasks", type=int, default=8, help="the split's first TASKS tasks (default 8)")
    ap.add_argument("--vehicle", default="bluerov2_heavy", choices=VEHICLES)
    ap.add_argument("--out", type=Path, help="also write the table (markdown) to this file")
    args = ap.parse_args(argv)
    if not 1 <= args.tasks <= 64:
        ap.error(f"--tasks must be between 1 and 64, got {args.tasks}")
    text = table(args.policies, args.split, args.tasks, args.vehicle)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
