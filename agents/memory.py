"""The memory policy at run time: an actor on a stack of the last observations' features (numpy only).

Training it (DAgger from the bioinspired controller under imperfect conditions) is
:mod:`baselines.memory`'s; this module is what ``load_policy("memory", env)`` needs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from auv_formation_env.envs.kernel import split_observation
from auv_formation_env.envs.observation import body_features

from .actor import NumpyActor


class History:
    """The last ``stack`` feature rows of each of ``rows`` agents, oldest first; a reset row is filled with
    its first frame (so a fresh episode's input is its first observation repeated)."""

    def __init__(self, stack: int) -> None:
        self.stack = int(stack)
        self.buf: np.ndarray | None = None

    def clear(self) -> None:
        self.buf = None

    def push(self, feats: np.ndarray, fresh: np.ndarray | None = None) -> np.ndarray:
        """``feats`` [..., 33] (one row per agent); ``fresh`` [...] bool marks rows whose episode just began.
        Returns the stacked input [..., stack * 33]."""
        f = np.asarray(feats, dtype=np.float32)
        if self.buf is None or self.buf.shape[:-2] != f.shape[:-1]:
            self.buf = np.repeat(f[..., None, :], self.stack, axis=-2)
        else:
            self.buf = np.concatenate([self.buf[..., 1:, :], f[..., None, :]], axis=-2)
            if fresh is not None and fresh.any():
                self.buf[fresh] = f[fresh][..., None, :]
        return self.buf.reshape(*f.shape[:-1], self.stack * f.shape[-1])


#: the nominal delay input is delay_steps / DELAY_SCALE
DELAY_SCALE = 10.0
#: constant inputs a memory policy may read besides its history (see :func:`extra_inputs`)
EXTRA_INPUTS = ("delay", "degree", "pinning")


def nominal_delay(env: Any) -> int:
    """The communication latency the env's scenario is built with (control steps): a design constant of
    the link, as the nominal vehicle model is of the plant, read once when the policy is made."""
    base = getattr(env, "unwrapped", env)
    return int(base.task.scenario.conditions.delay_steps)


def extra_inputs(obs: np.ndarray, names: tuple[str, ...] | list[str], delay_steps: int) -> np.ndarray:
    """The constant inputs ``names`` per agent row, [..., len(names)]: ``delay`` (the link's nominal
    latency / 10 steps), ``degree`` (the sum of the agent's link weights a_ij) and ``pinning`` (b_i), the
    last two from the agent's own observation. A delay biases the consensus error by about
    delay x degree x velocity (docs/rl.md); the history holds the velocity, these the other two."""
    p = split_observation(np.asarray(obs, dtype=float))
    cols = {
        "delay": np.full(obs.shape[:-1], delay_steps / DELAY_SCALE),
        "degree": (p["neighbours"]["weight"] * p["neighbours"]["mask"]).sum(-1),
        "pinning": p["pinning"],
    }
    return np.stack([cols[n] for n in names], axis=-1).astype(np.float32) if names else np.zeros(obs.shape[:-1] + (0,))


class MemoryPolicy:
    """A stacked-observation actor behind the reference policies' interface (``reset()``, ``act``, dict call).

    Each agent row keeps its own history of features computed from its own observations only;
    ``reset()`` clears every history (call it at each episode start: ``rollout`` does). ``inputs``
    (:func:`extra_inputs`) adds constant inputs: the link's nominal latency (:func:`nominal_delay`;
    from local observations alone a constant delay cannot be told apart from a formation error,
    docs/rl.md, as a Smith predictor also needs its delay) and the agent's own link weights.
    """

    def __init__(
        self, actor: NumpyActor | Any, env: Any, stack: int, name: str = "memory", inputs: tuple[str, ...] = ()
    ) -> None:
        base = getattr(env, "unwrapped", env)
        if not hasattr(base, "possible_agents"):
            raise TypeError(
                f"policy {name!r} acts on a PettingZoo ParallelEnv (auv_formation_env.parallel_env(...)), got "
                f"{type(base).__name__}"
            )
        level = getattr(getattr(base, "task", None), "action_type", "force")
        if level != "acceleration":
            raise ValueError(
                f"policy {name!r} was trained at the 'acceleration' action level; this env has "
                f"action_type={level!r} (build it with action_type='acceleration')"
            )
        if getattr(getattr(base, "task", None), "observation_type", "raw") != "raw":
            raise ValueError(
                f"policy {name!r} reads the raw observation (its extra inputs: link weights, pinning); this env has "
                "observation_type='body' (build it with observation_type='raw')"
            )
        self.actor, self.stack, self.name = actor, int(stack), name
        self.agents = list(base.possible_agents)
        self.history = History(stack)
        unknown = [n for n in inputs if n not in EXTRA_INPUTS]
        if unknown:
            raise ValueError(f"policy {name!r}: unknown inputs {unknown}; known are {EXTRA_INPUTS}")
        self.inputs = tuple(inputs)
        self.delay = nominal_delay(env) if "delay" in self.inputs else 0

    def reset(self) -> None:
        self.history.clear()

    def act(self, obs: np.ndarray) -> np.ndarray:
        """obs [B, N, D] -> actions [B, N, 6] (each row from its own observation history)."""
        obs = np.asarray(obs)
        x = self.history.push(body_features(obs))
        x = np.concatenate([x, extra_inputs(obs, self.inputs, self.delay)], axis=-1)
        a = self.actor(x.reshape(-1, x.shape[-1]))
        return np.clip(np.asarray(a, dtype=float).reshape(obs.shape[:-1] + (6,)), -1.0, 1.0)

    def __call__(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        names = list(observations)
        a = self.act(np.stack([observations[n] for n in names])[None])[0]
        return {n: a[k].astype(np.float32) for k, n in enumerate(names)}


# ----------------------------------------------------------------------------------------------
