"""PettingZoo ParallelEnv: N AUVs, each acting on its own neighbour-local observation."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .._fields import short
from ..scenarios.scenario import ScenarioLike
from .frontend import (
    FleetView,
    agent_action_space,
    agent_actions,
    agent_infos,
    agent_observation_space,
    check_render_mode,
    check_seed,
    check_split,
    render_metadata,
    state_space,
)
from .kernel import split_observation
from .options import reset_start
from .task import FormationTask


class AUVFormationParallelEnv(ParallelEnv):
    """Multi-AUV consensus formation tracking (Yan, Xu, Yang 2022) as a PettingZoo ParallelEnv.

    ## Description
    N fully actuated AUVs with Fossen's 6-DOF nonlinear dynamics track a
    reference trajectory of the formation centre while holding a formation,
    under disturbances. Agents ``auv_0 ... auv_{N-1}`` communicate over an
    undirected graph; only pinned agents (``b_i > 0``) see the reference.

    ## Action Space
    Per agent ``Box(-1, 1, (6,), float32)``, at the level ``action_type`` chooses:

    * ``"force"`` (default, the paper's actuator): the body-frame force (X, Y, Z)
      and moment (K, M, N), normalised by the actuator limit: ``tau = tau_max * a``
      (``tau_max = 300``, the paper's saturation);
    * ``"acceleration"``: a commanded body-frame acceleration ``a * accel_max``
      (default ``tau_max / diag(M)``: 11.1, 10.7, 11.5 m/s^2, 7.5, 5.0, 4.3 rad/s^2
      for the paper's vehicles), turned into force by the vehicle's nominal
      inverse dynamics ``tau = M a_cmd + C(v) v + D(v) v`` on its own measured
      velocity and saturated at ``tau_max``: the inner loop the reference
      controllers contain, so that both sides of a comparison share it;
    * ``"thrusters"`` (vehicles with thrusters, e.g. ``vehicles="bluerov2_heavy"``): per agent
      ``Box(-1, 1, (M,), float32)``, one command per thruster, ``a`` of its forward (a >= 0) or
      reverse limit; the thrust follows it with the thruster's lag.

    With thrusters, the force of the first two levels is allocated to them (docs/model.md §1c).
    ``action_mode="rate"`` makes the action the change of the command (at most ``action_rate``
    full scales per second), ``action_mode="filter"`` passes it through a first-order lag of time
    constant ``action_tau``; in both the command is observed (docs/benchmark.md).
    Values outside [-1, 1] are clipped (``infos[agent]["saturated"]`` says where
    the command was out of range at either level); a wrong shape, a missing or
    unknown agent or a non-finite value raises ``ValueError``.

    ## Observation Space
    ``observation_type="raw"`` (default): per agent a ``Box`` of ``43 + 20 K`` float32 values with K
    the largest degree of the graph (2 for the paper's path graph: 83 values). Only what the agent
    can know locally (use :func:`split_observation` to name the parts). Bounds: the slot ``mask`` in
    [0, 1], ``weight`` in [0, max a_ij], ``pinning`` in [0, max b_i]; every other value in +-1e6 before
    version 3, and from it within the bounds the episode's limits guarantee, with roll, yaw and every
    attitude error and difference wrapped into (-pi, pi] (``env_version=3``; docs/usage.md, "Version 3").
    The kernel clips there, and a state that reaches a bound ends the episode as ``state_exploded``:

    | index | name | meaning |
    |---|---|---|
    | 0:6 | ``eta`` | own pose (x, y, z [m], phi, theta, psi [rad]), Earth frame |
    | 6:12 | ``nu`` | own body velocity (u, v, w [m/s], p, q, r [rad/s]) |
    | 12:18 | ``e1`` | own consensus error e1_i (paper eq. 2) |
    | 18:24 | ``e1_dot`` | its rate |
    | 24:30 | ``ref_acc`` | reference acceleration eta_ddot^d (common to all) |
    | 30 | ``pinning`` | b_i |
    | 31:37 | ``ref_pose`` | own reference eta^d + c_i if pinned, else 0 |
    | 37:43 | ``ref_vel`` | eta_dot^d if pinned, else 0 |
    | 43+20k | ``mask`` | 1 if neighbour slot k is used |
    | 44+20k | ``weight`` | a_ij |
    | 45+20k : 51+20k | ``rel_pose`` | eta_j - eta_i |
    | 51+20k : 57+20k | ``eta_dot`` | neighbour's Earth-frame pose rate eta_dot_j |
    | 57+20k : 63+20k | ``e1`` | neighbour's shared consensus error e1_j |

    Neighbours fill slots in increasing index order; unused slots are zeros.

    ``observation_type="body"``: per agent ``Box(-10, 10, (33,), float32)``, features of that same
    raw observation (nothing else is read): the consensus, rate and neighbourhood errors in the
    vehicle's body frame on a symmetric-log scale, the body velocity, sin/cos of the attitude and the
    reference acceleration (table in :mod:`auv_formation_env.envs.observation`). The learned baselines
    train on these; the reference controllers need ``"raw"``. With ``observe_action`` (the default
    in the rate and filter action modes) the agent's own command, in [-1, 1], follows either; with
    ``error_memory = T`` [s] six features of the agent's leaky integral of its own neighbourhood error
    follow that, in [-10, 10] (docs/usage.md, "Error memory").
    Under imperfect sensing or communication (``scenario.conditions``: noise,
    delay, packet loss) the own fields are the vehicle's measurement, the
    consensus errors are computed from it and from what it received, and the
    slots hold the last received, possibly delayed, neighbour data.

    ## Rewards
    Per agent (Python float), versions 2 and 3 (the default):
    ``track_pos K_pos(|xi_pos|) + track_att K_att(|xi_att|) + track_vel K_vel(|xi_dot|) + alive
    - effort mean(a^2) - smooth mean(da^2)``, minus ``termination_penalty`` once on
    termination. ``xi`` is the formation error the metrics report and ``K(x)`` the mean
    of ``exp(-x / sigma)`` over length scales from 3 cm to 100 m (positions), so the
    reward has a slope at every distance; ``alive`` covers the largest action cost, so
    every step is worth >= 0 and surviving beats dying for any discount. Versions 0
    and 1 (``env_version=``) subtract weighted error norms instead (v1: clipped at
    10, penalty 2000). Weights: :class:`RewardWeights` (``reward_weights=``: a
    RewardWeights or a dict of overrides); docs/reward.md gives the reasoning.

    ## Episode End
    Terminated (all agents) when a vehicle's |theta| exceeds ``pitch_limit``
    (default 1.4 rad; the Euler kinematics are singular at pi/2), when a vehicle with
    restoring forces rolls past ``roll_limit`` (default pi/2: on its side; off for the
    paper's neutral vehicle), or the state becomes non-finite or explodes; ``infos[agent]["termination_code"]`` says
    which (``auv_formation_env.termination_reason(code)`` names it). Truncated at ``scenario.duration`` (default 20 s = 2000 steps).

    ## Starting State
    The scenario's initial poses (the paper's by default) at t = 0, unless
    ``start_time_range`` (random start time on the reference) or ``start`` (a
    :class:`~auv_formation_env.envs.task.StartDistribution`: a seeded mix of the
    scenario's start, near-reference starts and large offsets) say otherwise.
    ``reset(options={"start": "near"})`` forces one kind for one reset.

    ## Info
    Per agent, the same keys with the same types at every step: ``e1``, ``e1_dot``,
    ``formation_error`` (eta_i - eta_i^d) and ``tau`` (applied force/moment after saturation
    and any rate limit), each 6 float64 values, ``saturated`` (6 bools), ``t`` (float) and
    ``termination_code`` (int: 0 unless the step terminated; 1 pitch_singularity,
    2 non_finite_state, 3 state_exploded). With thrusters, ``tau`` is the commanded force,
    ``saturated`` marks the DOF the thrusters could not give (at the thrusters level: each command
    beyond [-1, 1], M bools), and ``thrust`` (M values) and ``tau_achieved`` (6) are the thrust and
    the force it gives after the step. Reset infos carry the same keys (``tau`` 0, nothing
    saturated). These, the rewards and the
    terminations always use the true state.

    ## Arguments
    ``parallel_env(scenario="paper", render_mode=None, reward_weights=None,
    pitch_limit=1.4, roll_limit=None, start_time_range=0.0, start=None, action_type="force",
    accel_max=None, env_version=3, observation_type="raw", action_mode="absolute", action_rate=10.0,
    action_tau=0.2, observe_action=None, threads=1, **scenario_fields)``:
    ``scenario`` is a preset name (``auv_formation_env.PRESETS``), a
    ``.toml``/``.yaml`` scenario file, a dict or a :class:`Scenario`; extra
    keywords replace scenario fields (``dt``, ``duration``, ``substeps``,
    ``init_pos_noise``, ``conditions`` ...).

    ## Version History
    * v3, package 0.20.0 (no change to the default behaviour): ``error_memory``, an observed leaky
      integral of each agent's own neighbourhood error.
    * v3, the default from package 0.17.0 (``parallel_env``, ``AUVFormation-v3``, ``auv_formation_v3``, the
      ladder's rungs; registered since 0.11.0): the raw observation wraps roll, yaw and every attitude error and difference
      into (-pi, pi] and declares the bounds the episode's limits guarantee (positions from
      ``position_limit`` and the reference's extent, velocities from ``velocity_limit``, 20 by default,
      pitch within pi/2), where the kernel clips. Reward, dynamics and everything else as v2.
    * v2, package 0.9.0 (no change to the default behaviour): the smoothness options
      ``action_mode`` ("rate", "filter"), ``action_rate``, ``action_tau``, ``observe_action``.
    * v2, package 0.8.0 (no change to the default behaviour): vehicles with thrusters
      (``action_type="thrusters"``, infos ``thrust`` and ``tau_achieved``), the BlueROV2 presets.
    * v2, package 0.7.0 (no change to the default behaviour): ``observation_type="body"``; the raw
      observation's bounds are exact where known; ``termination_code`` (an int, 0 while running) in
      every step's and reset's infos replaces the ``termination_reason`` string of terminated steps.
    * v2 (package 0.6.0): the default reward is positive and bounded: multi-scale
      tracking kernels of the formation error and its rate, an alive constant, small
      action costs (docs/reward.md); learnable from scratch (the task ladder,
      ``auv_formation_env.LADDER``). Dynamics and observations unchanged.
    * v1 (package 0.3.0): the default reward tracks the formation error, is
      clipped at 10 per step, and the termination penalty is 2000, so that
      surviving always beats dying (see docs/reward.md); ``action_type`` and
      ``start`` options. Dynamics and observations unchanged.
    * v0: initial release; still available (``auv_formation_env.auv_formation_v0``,
      ``AUVFormation-v0``, or ``env_version=0``) with its reward.
    """

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "name": "auv_formation_v2",
        "render_fps": 100,
        "is_parallelizable": True,
    }

    def __init__(self, scenario: ScenarioLike = "paper", render_mode: str | None = None, **options: Any) -> None:
        check_render_mode(render_mode)
        self.task = FormationTask.build(
            scenario, 1, autoreset=False, owner="AUVFormationParallelEnv", owner_options=("render_mode",), **options
        )
        self.metadata = {
            **self.metadata,
            **render_metadata(self.task),
            "name": f"auv_formation_v{self.task.env_version}",
        }
        self.scenario = self.task.scenario
        self.render_mode = render_mode
        self.possible_agents = [f"auv_{i}" for i in range(self.scenario.n_agents)]
        self.agents: list[str] = []
        self._started = False  # (step() before the first reset() says so)
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._obs_space = agent_observation_space(self.task)
        self._act_space = agent_action_space(self.task)
        self.state_space = state_space(self.task)
        self._view = FleetView(self.task, render_mode)

    # ------------------------------------------------------------------
    # one space object per env (PettingZoo asks for the same object on every call); plain
    # attributes, so a dropped env is garbage-collected (a functools.cache would keep it alive)
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._act_space

    def _check_agent(self, agent: str) -> None:
        if not isinstance(agent, str) or agent not in self._index:
            raise ValueError(f"unknown agent {short(agent)}; agents are {self.possible_agents}")

    @property
    def unwrapped(self) -> AUVFormationParallelEnv:
        return self

    @property
    def max_degree(self) -> int:
        return self.task.max_degree

    def split_observation(self, obs: np.ndarray) -> dict[str, Any]:
        """Named parts of a raw observation of this env (see the class docstring)."""
        arr = check_split(self.task, obs, self.task.obs_dim)
        return split_observation(arr, self.task.max_degree)

    # ------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        obs = self.task.reset(seeds=[check_seed(seed)], start=reset_start(options))
        self.agents = list(self.possible_agents)
        self._started = True
        self._view.restart()
        o = self.task.present(obs[0], self.task.command[0], self.task.memory[0])
        return {a: o[i] for i, a in enumerate(self.agents)}, agent_infos(self.task.reset_result, 0, self.agents)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            if not self._started:
                raise RuntimeError("step() called before reset(): no episode has started; call reset() first")
            raise RuntimeError("step() called on an ended episode (no live agents); call reset() first")
        r = self.task._step(agent_actions(actions, agents := self.agents, self.task.action_dim)[None])
        term, trunc = bool(r.terminated[0]), bool(r.truncated[0])
        o = self.task.present(r.obs[0], self.task.command[0], self.task.memory[0])
        obs = {ag: o[i] for i, ag in enumerate(agents)}
        rewards = dict(zip(agents, r.reward[0].tolist(), strict=True))
        infos = agent_infos(r, 0, agents)
        if term or trunc:
            self.agents = []
        self._view.after_step()
        return obs, rewards, dict.fromkeys(agents, term), dict.fromkeys(agents, trunc), infos

    def state(self) -> np.ndarray:
        """Global state: per agent [eta (6), nu (6)] (first N*12 values), then t and the reference pose, velocity,
        acceleration, then (vehicles with thrusters) the thrust of every thruster."""
        return self.task.state(0)

    # ------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        return self._view.render()

    def close(self) -> None:
        self._view.close()


def parallel_env(scenario: ScenarioLike = "paper", **options: Any) -> AUVFormationParallelEnv:
    """Create the PettingZoo ParallelEnv (see :class:`AUVFormationParallelEnv` for options)."""
    return AUVFormationParallelEnv(scenario, **options)
