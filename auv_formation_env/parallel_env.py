"""PettingZoo ParallelEnv: N AUVs, each acting on its own neighbour-local observation."""

from __future__ import annotations

import functools
from collections import deque
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .kernel import OBS_BOUND, TERMINATION_REASONS, split_observation
from .scenario import ScenarioLike
from .task import FormationTask, reset_start


class AUVFormationParallelEnv(ParallelEnv):
    """Multi-AUV consensus formation tracking (Yan, Xu, Yang 2022) as a PettingZoo ParallelEnv.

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
      controllers contain, so that both sides of a comparison share it.

    Values outside [-1, 1] are clipped (``infos[agent]["saturated"]`` says where
    the command was out of range at either level); a wrong shape, a missing or
    unknown agent or a non-finite value raises ``ValueError``.

    ## Observation Space
    Per agent ``Box(-1e6, 1e6, (43 + 20 K,), float32)`` with K the largest
    degree of the graph (2 for the paper's path graph: 83 values). Only what
    the agent can know locally (use :func:`split_observation` to name the parts):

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
    | 51+20k : 57+20k | ``vel`` | neighbour's Earth-frame velocity eta_dot_j |
    | 57+20k : 63+20k | ``e1`` | neighbour's shared consensus error e1_j |

    Neighbours fill slots in increasing index order; unused slots are zeros.
    Under imperfect sensing or communication (``scenario.conditions``: noise,
    delay, packet loss) the own fields are the vehicle's measurement, the
    consensus errors are computed from it and from what it received, and the
    slots hold the last received, possibly delayed, neighbour data.

    ## Rewards
    Per agent (Python float):
    ``-(w_form_pos |xi_pos| + w_form_att |xi_att| + w_pos |e1_pos| + w_att |e1_att| + w_vel |e1_dot|
    + w_effort mean(a^2) + w_smooth mean(da^2))``, clipped below at ``-clip``, minus
    ``termination_penalty`` once on termination, with the weights of
    :class:`RewardWeights` (``reward_weights=``: a RewardWeights or a dict of
    overrides). ``xi`` is the formation error the metrics report. Version 1's
    defaults (clip 10, penalty 2000) make surviving better than terminating
    for any discount up to 0.995; docs/reward.md gives the reasoning.

    ## Episode End
    Terminated (all agents) when a vehicle's |theta| exceeds ``pitch_limit``
    (default 1.4 rad; the Euler kinematics are singular at pi/2), or the state
    becomes non-finite or explodes; ``infos[agent]["termination_reason"]`` says
    which. Truncated at ``scenario.duration`` (default 20 s = 2000 steps).

    ## Starting State
    The scenario's initial poses (the paper's by default) at t = 0, unless
    ``start_time_range`` (random start time on the reference) or ``start`` (a
    :class:`~auv_formation_env.task.StartDistribution`: a seeded mix of the
    scenario's start, near-reference starts and large offsets) say otherwise.
    ``reset(options={"start": "near"})`` forces one kind for one reset.

    ## Info
    Per agent: ``e1``, ``e1_dot``, ``formation_error`` (eta_i - eta_i^d) and
    ``tau`` (applied force/moment after saturation and any rate limit), each 6
    float64 values, ``saturated`` (6 bools) and ``t``. These, the rewards and the
    terminations always use the true state.

    ## Arguments
    ``parallel_env(scenario="paper", render_mode=None, reward_weights=None,
    pitch_limit=1.4, start_time_range=0.0, start=None, action_type="force",
    accel_max=None, env_version=1, **scenario_fields)``:
    ``scenario`` is a preset name (``auv_formation_env.PRESETS``), a
    ``.toml``/``.yaml`` scenario file, a dict or a :class:`Scenario`; extra
    keywords replace scenario fields (``dt``, ``duration``, ``substeps``,
    ``init_pos_noise``, ``conditions`` ...).

    ## Version History
    * v1 (package 0.3.0): the default reward tracks the formation error, is
      clipped at 10 per step, and the termination penalty is 2000, so that
      surviving always beats dying (see docs/reward.md); ``action_type`` and
      ``start`` options. Dynamics and observations unchanged.
    * v0: initial release; still available (``auv_formation_env.auv_formation_v0``,
      ``AUVFormation-v0``, or ``env_version=0``) with its reward.
    """

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "name": "auv_formation_v0",
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(self, scenario: ScenarioLike = "paper", render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.task = FormationTask.build(scenario, 1, autoreset=False, **options)
        self.metadata = {**self.metadata, "name": f"auv_formation_v{self.task.env_version}"}
        self.scenario = self.task.scenario
        self.render_mode = render_mode
        n = self.scenario.n_agents
        self.possible_agents = [f"auv_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._obs_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self.task.obs_dim,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (self.task.state_dim,), np.float32)  # diagnostics, not bounded
        self._renderer: Any = None
        self._trail: deque[np.ndarray] = deque(maxlen=400)

    # ------------------------------------------------------------------
    @functools.cache  # noqa: B019 (same space object on every call, as PettingZoo asks)
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._act_space

    def _check_agent(self, agent: str) -> None:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    @property
    def unwrapped(self) -> AUVFormationParallelEnv:
        return self

    @property
    def max_degree(self) -> int:
        return self.task.max_degree

    def split_observation(self, obs: np.ndarray) -> dict[str, Any]:
        """Named parts of an observation of this env (see the class docstring)."""
        return split_observation(obs, self.task.max_degree)

    # ------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        obs = self.task.reset(seeds=[seed], start=reset_start(options))
        self.agents = list(self.possible_agents)
        self._trail.clear()
        self._trail.append(self.task.sim.eta[0, :, :3].copy())
        o = obs[0]
        infos = {a: {} for a in self.agents}
        return {a: o[i] for i, a in enumerate(self.agents)}, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() called on an ended episode (no live agents); call reset() first")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> action, got {type(actions).__name__}")
        if len(actions) != len(self.agents) or actions.keys() != set(self.agents):
            missing = sorted(set(self.agents) - set(actions))
            extra = sorted(set(actions) - set(self.agents))
            raise ValueError(f"actions must name every live agent exactly once; missing {missing}, unknown {extra}")
        try:
            a = np.array([actions[ag] for ag in self.agents], dtype=float)
        except (ValueError, TypeError):
            a = None  # ragged or non-numeric: name the offending agent below
        if a is None or a.shape != (len(self.agents), 6):
            for ag in self.agents:
                try:
                    shape = np.asarray(actions[ag], dtype=float).shape
                except (ValueError, TypeError):
                    raise ValueError(f"action of {ag} must be 6 numbers, got {actions[ag]!r}") from None
                if shape != (6,):
                    raise ValueError(f"action of {ag} must have shape (6,), got {shape}")
        if not np.isfinite(a).all():
            bad = self.agents[int(np.argwhere(~np.isfinite(a))[0, 0])]
            raise ValueError(f"action of {bad} contains a non-finite value: {actions[bad]}")
        r = self.task.step(a[None])
        term, trunc = bool(r.terminated[0]), bool(r.truncated[0])
        o, rew = r.obs[0], r.reward[0]
        t = float(r.t[0])
        agents = self.agents
        obs = {ag: o[i] for i, ag in enumerate(agents)}
        rewards = {ag: float(rew[i]) for i, ag in enumerate(agents)}
        infos = {
            ag: {
                "e1": r.e1[0, i],
                "e1_dot": r.e1_dot[0, i],
                "formation_error": r.formation_error[0, i],
                "tau": r.tau[0, i],
                "saturated": r.saturated[0, i],
                "t": t,
            }
            for i, ag in enumerate(agents)
        }
        if term:
            reason = TERMINATION_REASONS[int(r.code[0])]
            for ag in agents:
                infos[ag]["termination_reason"] = reason
        terminations = {ag: term for ag in agents}
        truncations = {ag: trunc for ag in agents}
        if self.render_mode is not None:
            self._trail.append(self.task.sim.eta[0, :, :3].copy())
        if term or trunc:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """Global state: per agent [eta (6), nu (6)] (first N*12 values), then t and the reference pose, velocity, acceleration."""
        return self.task.state(0)

    # ------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        from .render import FormationRenderer  # matplotlib only when rendering

        if self._renderer is None:
            self._renderer = FormationRenderer(self.scenario, human=self.render_mode == "human")
        ref = self.task.sim.reference()[0][0]
        frame = self._renderer.draw(self.task.sim.eta[0], np.array(self._trail), ref, float(self.task.sim.t[0]))
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def parallel_env(scenario: ScenarioLike = "paper", **options: Any) -> AUVFormationParallelEnv:
    """Create the PettingZoo ParallelEnv (see :class:`AUVFormationParallelEnv` for options)."""
    return AUVFormationParallelEnv(scenario, **options)
