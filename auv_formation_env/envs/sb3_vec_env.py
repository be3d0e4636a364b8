"""Stable-Baselines3 VecEnv over the batched task: one sub-environment per agent.

``B`` fleets of ``N`` agents give ``B * N`` sub-environments that all share one
policy (parameter sharing), each acting on its own agent's neighbour-local
observation. Fleets auto-reset as a whole; every agent of a finished fleet gets
``terminal_observation`` and ``TimeLimit.truncated`` in its info, as SB3 expects.
Optional hooks:

* ``obs_transform``: features computed from each agent's raw observation
  (a function of that observation only), with its ``observation_space``; the env's own
  ``observation_type="body"`` option gives the baselines' features without one;
* ``state_transform``: privileged columns for a centralised critic, a function of the
  global state ``[B, state_dim]`` (:meth:`FormationTask.states`) giving ``[B, N, C]``,
  appended after each agent row's own columns (terminal rows use the ended state);
* ``prior``: a policy with ``act(obs [B, N, D]) -> [B, N, 6]`` and
  ``reset(env_ids)`` whose action is added to ``residual_scale * action``
  (the residual formulation; ``residual_scale`` one number, or one per action channel).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .._fields import check_residual_scale, short
from ..scenarios.scenario import ScenarioLike
from .frontend import agent_action_space, agent_observation_space, array_action, check_seed, fleet_seeds
from .task import FormationTask


class InProcessVecEnv(VecEnv):
    """SB3's VecEnv plumbing for a VecEnv that is one object in this process (no sub-process envs to
    reach into): attributes and methods are the VecEnv's own, one value per sub-environment."""

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [self._attr(attr_name, "get_attr")] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        method = self._attr(method_name, "env_method")
        if not callable(method):
            raise TypeError(f"{type(self).__name__}.env_method: {method_name!r} is an attribute, not a method")
        return [method(*args, **kwargs)] * len(self._indices(indices))

    def _attr(self, name: str, caller: str) -> Any:
        """An attribute of the sub-environments (all of them: they are views of one batched task). Missing:
        SB3's AttributeError (``hasattr`` and SB3's wrappers rely on the type), with the name and the caller."""
        if not isinstance(name, str):
            raise TypeError(f"{type(self).__name__}.{caller}: the attribute name must be a str, got {short(name)}")
        try:
            return getattr(self, name)
        except AttributeError:
            raise AttributeError(
                f"{type(self).__name__}.{caller}: the sub-environments have no attribute {name!r}"
            ) from None

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


#: FormationVecEnv's own keywords (besides the env options), listed when an unknown one is given.
FRONT_END_OPTIONS = (
    "num_fleets", "obs_transform", "observation_space", "prior", "residual_scale", "seed", "state_transform",
)  # fmt: skip


class FormationVecEnv(InProcessVecEnv):
    """SB3 VecEnv with one sub-environment per agent of ``num_fleets`` fleets (parameter sharing).

    ## Description
    The formation task of :class:`~auv_formation_env.envs.parallel_env.AUVFormationParallelEnv`
    seen by SB3: row ``b * N + i`` is agent i of fleet b, acting on its own
    neighbour-local observation (or the features ``obs_transform`` computes from it).

    ## Action Space
    ``Box(-1, 1, (6,), float32)`` per row, at the level ``action_type`` chooses.

    ## Observation Space
    The agent's observation ``Box(-1e6, 1e6, (43 + 20 K,), float32)``, or ``observation_space``
    with ``obs_transform``.

    ## Rewards
    The agent's own reward (the env version's :class:`~auv_formation_env.envs.task.RewardWeights`).

    ## Starting State
    As the PettingZoo env; fleet b is seeded with ``seed + b`` (``seed=`` or ``VecEnv.seed``).

    ## Episode End
    A fleet ends as a whole: every agent row gets ``terminal_observation`` and
    ``TimeLimit.truncated`` in its info, and the fleet resets in the same step.

    ## Arguments
    ``num_fleets``, ``scenario``, ``obs_transform`` / ``observation_space``,
    ``prior`` / ``residual_scale`` (the residual formulation), ``seed``, and the
    options of the PettingZoo env (``reward_weights``, ``start``, ``action_type`` ...).

    ## Version History
    * v1 (package 0.3.0): every env option passes through (one list, ``TASK_OPTIONS``);
      actions checked like the other front ends'.
    * v0: initial release.
    """

    def __init__(
        self,
        num_fleets: int = 8,
        scenario: ScenarioLike = "paper",
        obs_transform: Callable[[np.ndarray], np.ndarray] | None = None,
        observation_space: spaces.Box | None = None,
        prior: Any = None,
        residual_scale: float | tuple[float, ...] = 0.3,
        seed: int | None = None,
        state_transform: Callable[[np.ndarray], np.ndarray] | None = None,
        **options: Any,
    ) -> None:
        self.task = FormationTask.build(
            scenario, num_fleets, autoreset=True, owner="FormationVecEnv", owner_options=FRONT_END_OPTIONS, **options
        )
        self.scenario = self.task.scenario
        self.num_fleets, self.n_agents = num_fleets, self.scenario.n_agents
        if obs_transform is not None and observation_space is None:
            raise ValueError("obs_transform needs the observation_space of what it computes")
        if obs_transform is not None and self.task.observation_type != "raw":
            raise ValueError(
                f"obs_transform computes features of the raw observation; this env has observation_type="
                f"{short(self.task.observation_type)} (use one of the two)"
            )
        self.obs_transform = obs_transform
        self.state_transform = state_transform
        self.render_mode = None
        obs_space = observation_space or agent_observation_space(self.task)
        super().__init__(num_fleets * self.n_agents, obs_space, agent_action_space(self.task))
        if prior is not None and self.task.action_type == "thrusters":
            raise ValueError(
                "prior: the residual adds to a controller's force or acceleration command (6 per agent); "
                "with action_type='thrusters' the action is one command per thruster (use no prior)"
            )
        self.prior = prior
        self.residual_scale = check_residual_scale(
            residual_scale, "residual_scale", None if prior is None else self.task.action_dim
        )
        # a number (kept a Python float: the scalar arithmetic of earlier releases, bit for bit) or one per channel
        self._scale = self.residual_scale if isinstance(self.residual_scale, float) else np.array(self.residual_scale)
        self._actions: np.ndarray | None = None
        self._raw = None
        self._next_seed = check_seed(seed)

    # ------------------------------------------------------------------
    def _out(
        self,
        raw: np.ndarray,
        states: np.ndarray | None = None,
        command: np.ndarray | None = None,
        memory: np.ndarray | None = None,
    ) -> np.ndarray:
        """[fleets, N, D] raw observations -> [fleets * N, F] (one row per agent sub-environment);
        with ``observe_action``, the agents' commands follow, with ``error_memory`` their memories'
        features (default: the current ones); with ``state_transform``, the critic's columns of ``states``
        (default: the current ones)."""
        command = self.task.command if command is None else command
        memory = self.task.memory if memory is None else memory
        if self.obs_transform is None:
            x = self.task.present(raw, command, memory)
        else:  # the features of the raw observation, then what the task appends to it
            x = np.asarray(self.obs_transform(raw), dtype=np.float32)
            own = self.task.own_columns(raw, command, memory)
            if own:
                x = np.concatenate([x, *own], axis=-1)
        x = np.asarray(x, dtype=np.float32)
        if self.state_transform is not None:
            extra = self.state_transform(self.task.states() if states is None else states)
            x = np.concatenate([x, np.asarray(extra, dtype=np.float32)], axis=-1)
        return x.reshape(raw.shape[0] * raw.shape[1], -1)

    def seed(self, seed: int | None = None) -> list[int | None]:
        """SB3's ``VecEnv.seed``: the next reset seeds sub-environment k with ``seed + k`` (fleet b with
        its first agent's), an int >= 0 or None; 1.5, True or "7" are refused, not truncated."""
        s = check_seed(seed)
        self._seeds = [None if s is None else s + k for k in range(self.num_envs)]
        return self._seeds

    def reset(self) -> np.ndarray:
        seeds = getattr(self, "_seeds", None) or []
        if seeds and seeds[0] is not None:
            seeds_ = [check_seed(seeds[b * self.n_agents]) for b in range(self.num_fleets)]
        else:
            seeds_ = fleet_seeds(self._next_seed, self.num_fleets)
        self._next_seed = None
        self._seeds = []
        self._raw = self.task.reset(seeds=seeds_)
        if self.prior is not None:
            self.prior.reset()
        return self._out(self._raw)

    def step_async(self, actions: np.ndarray) -> None:
        if self._raw is None:
            raise RuntimeError("step() called before reset(): no episode has started; call reset() first")
        dim = self.task.action_dim
        a = array_action(actions, (self.num_envs, dim), "actions")  # one row per agent sub-environment
        self._actions = a.reshape(self.num_fleets, self.n_agents, dim)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        a = self._actions
        if self.prior is not None:
            a = np.clip(self.prior.act(self._raw) + self._scale * np.clip(a, -1, 1), -1.0, 1.0)
        r = self.task.step(a)
        n = self.n_agents
        done_fleet = r.terminated | r.truncated
        dones = np.repeat(done_fleet, n)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if r.final_ids is not None:
            final = self._out(r.final_obs, r.final_state, r.final_command, r.final_memory).reshape(
                len(r.final_ids), n, -1
            )
            for k, b in enumerate(r.final_ids):
                trunc = bool(r.truncated[b])
                for i in range(n):
                    infos[b * n + i] = {"terminal_observation": final[k, i], "TimeLimit.truncated": trunc}
            if self.prior is not None:
                self.prior.reset(env_ids=r.final_ids)
        self._raw = r.obs
        return self._out(r.obs), r.reward.reshape(-1).astype(np.float32), dones, infos
