"""Gymnasium views: a centralised single-agent env and a batched vector env.

Both run on :class:`~auv_formation_env.envs.task.FormationTask`, the same code as
the PettingZoo env. The single-agent env concatenates the agents'
neighbour-local observations (``N * D`` values) and actions (``N * 6``) and
returns the mean of the agents' rewards.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from .._fields import FieldError, short
from ..scenarios.scenario import ScenarioLike
from .frontend import (
    INFO_KEYS,
    FleetView,
    array_action,
    check_render_mode,
    check_seed,
    check_split,
    fleet_seeds,
    joint_info,
    joint_spaces,
    render_metadata,
    vector_infos,
)
from .kernel import split_observation
from .options import reset_start
from .task import FormationTask


class AUVFormationEnv(gym.Env):
    """Centralised view of the formation task (``gymnasium.make("AUVFormation-v3")``).

    ## Description
    The same task as the PettingZoo env
    (:class:`~auv_formation_env.envs.parallel_env.AUVFormationParallelEnv`: N AUVs,
    6-DOF Fossen dynamics, a communication graph, a formation to hold along a
    reference), seen by one controller that receives every agent's
    neighbour-local observation and commands every vehicle.

    ## Action Space
    ``Box(-1, 1, (N*6,), float32)``: agent i's normalised action is
    ``action[6i:6i+6]``, at the level ``action_type`` chooses (``"force"``:
    ``tau = tau_max a``; ``"acceleration"``: a commanded body acceleration
    through the nominal inverse dynamics; see docs/reward.md); with ``action_type="thrusters"``
    (vehicles with M thrusters) ``Box(-1, 1, (N*M,), float32)``, a command per thruster.

    ## Observation Space
    ``Box`` of ``N*D`` float32 values: agent i's neighbour-local observation is
    ``obs[D*i : D*(i+1)]``, with the PettingZoo env's per-agent bounds (``observation_type="raw"``,
    D = 43 + 20 K; :meth:`split_observation` names the parts) or its 33 body features in [-10, 10]
    (``observation_type="body"``, D = 33).

    ## Rewards
    Mean over agents of the per-agent reward of the PettingZoo env.

    ## Starting State
    As the PettingZoo env (``start_time_range``, ``start``,
    ``reset(options={"start": ...})``).

    ## Episode End
    As the PettingZoo env; ``info["termination_code"]`` says why (0 unless terminated).
    Stepping after the episode ended raises until :meth:`reset` is called.

    ## Info
    The same keys at every step: ``e1``, ``e1_dot``, ``formation_error``, ``tau``,
    ``saturated``: [N, 6] arrays; ``t``; ``termination_code`` (int, 0 unless terminated); with
    thrusters also ``thrust`` [N, M] and ``tau_achieved`` [N, 6] (``saturated`` [N, M] at the
    thrusters level).

    ## Arguments
    ``gymnasium.make("AUVFormation-v3", scenario="paper", render_mode=None, **options)``
    with the options of the PettingZoo env (``reward_weights``, ``pitch_limit``,
    ``start_time_range``, ``start``, ``action_type``, ``accel_max``, ``observation_type``,
    ``action_mode``, ``action_rate``, ``action_tau``, ``observe_action``, ``threads``, scenario fields).

    ## Version History
    * v3, package 0.20.0 (default behaviour unchanged): ``error_memory`` (each agent's integral of its
      own neighbourhood error follows its observation and command).
    * v3, package 0.11.0 (the default from 0.17.0): angles wrapped into (-pi, pi] and the declared
      bounds the episode's limits guarantee; reward and dynamics as v2 (docs/usage.md).
    * v2, package 0.9.0 (default behaviour unchanged): the smoothness options ``action_mode``
      ("rate": the action changes the command; "filter": a first-order lag), ``observe_action``
      (each agent's command follows its observation).
    * v2, package 0.8.0 (default behaviour unchanged): vehicles with thrusters
      (``action_type="thrusters"``, infos ``thrust`` and ``tau_achieved``).
    * v2, package 0.7.0 (default behaviour unchanged): ``observation_type``, exact bounds where
      known; ``termination_code`` (an int) in every step's info replaces the ``termination_reason``
      string of terminated steps; reset infos carry a step's keys.
    * v2 (package 0.6.0): version-2 reward (positive multi-scale tracking kernels,
      docs/reward.md); dynamics, observations and spaces unchanged.
    * v1 (package 0.3.0): version-1 reward (formation error, clip 10, penalty
      2000), ``action_type`` and ``start`` options, frames at the control rate,
      the env seeds its task with the reset seed itself (as the PettingZoo env).
    * v0: initial release, still registered with its reward.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 100}

    def __init__(self, scenario: ScenarioLike = "paper", render_mode: str | None = None, **options: Any) -> None:
        self.render_mode = check_render_mode(render_mode)
        self.task = FormationTask.build(
            scenario, 1, autoreset=False, owner="AUVFormationEnv", owner_options=("render_mode",), **options
        )
        self.metadata = {**self.metadata, **render_metadata(self.task)}
        self.scenario = self.task.scenario
        self.n_agents = self.scenario.n_agents
        self.observation_space, self.action_space = joint_spaces(self.task)
        self._view = FleetView(self.task, render_mode)
        self._running = False

    def split_observation(self, obs: np.ndarray) -> dict[str, Any]:
        """Named parts of a joint observation [..., N*D]: each part gets an agent axis [..., N, ...]."""
        width = self.n_agents * self.task.obs_dim
        obs = check_split(self.task, obs, width, f"a joint observation ({self.n_agents} agents x {self.task.obs_dim})")
        return split_observation(obs.reshape(obs.shape[:-1] + (self.n_agents, self.task.obs_dim)), self.task.max_degree)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=check_seed(seed))
        obs = self.task.reset(seeds=[seed], start=reset_start(options))
        self._running = True
        self._view.restart()
        return self.task.present(obs[0], self.task.command[0], self.task.memory[0]).reshape(-1), joint_info(
            self.task.reset_result, 0
        )

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._running:
            raise RuntimeError("step() called before reset() or after the episode ended; call reset() first")
        a = array_action(action, self.action_space.shape)
        r = self.task._step(a.reshape(1, self.n_agents, self.task.action_dim))
        term, trunc = bool(r.terminated[0]), bool(r.truncated[0])
        self._running = not (term or trunc)
        self._view.after_step()
        return (
            self.task.present(r.obs[0], self.task.command[0], self.task.memory[0]).reshape(-1),
            float(r.reward[0].mean()),
            term,
            trunc,
            joint_info(r, 0),
        )

    def render(self) -> np.ndarray | None:
        return self._view.render()

    def close(self) -> None:
        self._view.close()


class AUVFormationVectorEnv(VectorEnv):
    """``B`` centralised envs stepped in one call (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``).

    ## Description
    Sub-environment ``b`` behaves exactly like ``AUVFormationEnv`` reset with
    seed ``seed + b``; all of them run in one batched task.

    ## Arguments
    ``num_envs``, ``scenario``, ``autoreset_mode`` (Gymnasium's
    ``AutoresetMode`` or its name; default ``NEXT_STEP``, Gymnasium's default,
    which its vector wrappers expect; ``SAME_STEP`` puts the last observation of
    an ended episode in ``infos["final_obs"]`` and returns the next episode's
    first), ``render_mode`` (draws the first sub-environment), and the options of
    the single env. In ``NEXT_STEP`` mode an ended sub-environment is still
    advanced once with the batch (its result discarded) before it resets, so
    with random conditions (noise, loss, random loads) its next episodes draw
    from its generator a step later than Gymnasium's sync mode would: other,
    equally seeded episodes. Without random conditions the two are equal step
    for step (tested).

    ## Info
    The keys of the sync and async vector modes: ``e1``, ``e1_dot``,
    ``formation_error``, ``tau``, ``saturated`` [B, N, 6], ``t`` [B],
    ``termination_code`` (int64, 0 where nothing ended), each with its ``_key`` mask; reset infos
    carry the same keys.

    ## Version History
    * v1 (package 0.3.0): ``autoreset_mode`` (default next-step), rendering,
      infos as the sync mode's; seeds as the single env's.
    * v0: same-step autoreset only.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["human", "rgb_array"], "render_fps": 100}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: ScenarioLike = "paper",
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        mode = _autoreset_mode(autoreset_mode)
        self.task = FormationTask.build(
            scenario,
            num_envs,
            autoreset=mode == AutoresetMode.SAME_STEP,
            owner="AUVFormationVectorEnv",
            owner_options=("num_envs", "autoreset_mode", "render_mode"),
            **options,
        )
        self.metadata = {**self.metadata, **render_metadata(self.task), "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.render_mode = check_render_mode(render_mode)
        self.scenario = self.task.scenario
        self.num_envs = num_envs
        self.n_agents = self.scenario.n_agents
        self.single_observation_space, self.single_action_space = joint_spaces(self.task)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._view = FleetView(self.task, render_mode)
        self._needs_reset = np.zeros(num_envs, dtype=bool)  # next-step autoreset: ended at the last step
        self._started = False

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        obs = self.task.reset(seeds=fleet_seeds(seed, self.num_envs), start=reset_start(options))
        self._needs_reset[:] = False
        self._started = True
        self._view.restart()
        return self.task.present(obs, self.task.command, self.task.memory).reshape(self.num_envs, -1), vector_infos(
            self.task.reset_result
        )

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("step() called before reset(); call reset() first")
        B = self.num_envs
        a = array_action(actions, (B, self.n_agents * self.task.action_dim), "actions")
        r = self.task._step(a.reshape(B, self.n_agents, self.task.action_dim))
        infos = vector_infos(r)
        obs, reward = r.obs, r.reward.mean(axis=1)
        term, trunc = r.terminated, r.truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP and r.final_ids is not None:
            final = np.zeros((B, self.n_agents * self.task.agent_obs_dim), dtype=np.float32)
            final[r.final_ids] = self.task.present(r.final_obs, r.final_command, r.final_memory).reshape(
                len(r.final_ids), -1
            )
            mask = np.zeros(B, dtype=bool)
            mask[r.final_ids] = True
            infos["final_obs"], infos["_final_obs"] = final, mask
        elif self.autoreset_mode == AutoresetMode.NEXT_STEP and self._needs_reset.any():
            # the envs that ended at the last step start their next episode now (this step's action ignored)
            ids = np.flatnonzero(self._needs_reset)
            obs = self.task.reset(env_ids=ids)
            reward, term, trunc = reward.copy(), term.copy(), trunc.copy()
            reward[ids], term[ids], trunc[ids] = 0.0, False, False
            # their infos are their reset's, as in Gymnasium's sync mode (whose single envs give these keys)
            reset = self.task.reset_result
            for k in (*INFO_KEYS, "t"):
                infos[k][ids] = getattr(reset, k)[ids]
            infos["termination_code"][ids] = 0
        self._needs_reset = term | trunc
        if self._needs_reset[0] and self.autoreset_mode == AutoresetMode.SAME_STEP:
            self._view.restart()
        self._view.after_step()
        return self.task.present(obs, self.task.command, self.task.memory).reshape(B, -1), reward, term, trunc, infos

    def render(self) -> np.ndarray | None:
        """A frame of the first sub-environment (``render_mode`` of the constructor)."""
        return self._view.render()

    def close_extras(self, **kwargs: Any) -> None:
        self._view.close()


def _autoreset_mode(mode: AutoresetMode | str) -> AutoresetMode:
    """An AutoresetMode from itself or a name in any of Gymnasium's spellings (``"SAME_STEP"``,
    ``"SameStep"``, ``"same_step"``: case and underscores do not matter)."""
    if isinstance(mode, AutoresetMode):
        mode_ = mode
    else:
        key = mode.replace("_", "").lower() if isinstance(mode, str) else None
        names = {m.name.replace("_", "").lower(): m for m in AutoresetMode}
        if key not in names:
            raise ValueError(f"autoreset_mode must be one of {[m.name for m in AutoresetMode]}, got {short(mode)}")
        mode_ = names[key]
    if mode_ == AutoresetMode.DISABLED:
        raise ValueError("autoreset_mode DISABLED is not supported: every sub-environment resets itself")
    return mode_


def _through_gym_make(cls: type) -> Any:
    """``cls`` as a registered entry point. Gymnasium's ``make`` re-raises a TypeError of the env's
    constructor with the repr of every keyword appended, and that repr itself fails for an integer of
    thousands of digits or a deeply nested list: such an error, and every wrong-type error of a field,
    leaves as the ValueError it also is (unknown keywords stay TypeErrors: TorchRL retries on them)."""

    def make(**kwargs: Any) -> Any:
        try:
            return cls(**kwargs)
        except TypeError as exc:
            if isinstance(exc, FieldError) or not _printable(kwargs):
                raise ValueError(str(exc)) from None
            raise

    # (no `metadata` on this function: Gymnasium's make would read render_modes from it and call
    # render_mode.endswith on whatever the user passed, before the env could name a wrong type)
    make.__doc__ = f"{cls.__name__}(**kwargs), as gymnasium.make builds it."
    return make


def _printable(kwargs: dict[str, Any]) -> bool:
    try:
        repr(kwargs)
    except (ValueError, RecursionError):
        return False
    return True


make_env = _through_gym_make(AUVFormationEnv)
make_vector_env = _through_gym_make(AUVFormationVectorEnv)
