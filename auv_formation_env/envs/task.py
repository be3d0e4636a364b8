"""The RL layer over the simulator: observations, rewards, terminations (kernel in :mod:`.kernel`).

One batched implementation (``FormationTask``, B environments x N agents)
serves the PettingZoo env (B = 1), the Gymnasium env (B = 1), the Gymnasium
vector env and the SB3 VecEnv. The per-agent observation holds only what the
agent could know locally (docs/model.md §3): its own state and consensus errors,
the common reference acceleration, the reference itself only if pinned, and
what each graph neighbour shares.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding

from .._fields import check_int, check_real, limit, real_array, short, unexpected_keyword
from ..physics.dynamics import jacobian_inverse, state_derivative
from ..scenarios.scenario import Scenario, ScenarioLike, make_scenario
from ..scenarios.trajectory import check_reference
from .conditions import ConditionState
from .core import FormationSim, run_kernel
from .kernel import (
    LIMIT_NAMES,
    OBS_BOUND,
    evaluate,
    evaluate_threaded,
    observation_dim,
    step_ideal,
    step_ideal_threaded,
    step_ideal_thrusters,
    thrusters_level,
)
from .observation import (
    MEMORY_DIM,
    V3_VELOCITY_LIMIT,
    WRAPPED_VERSION,
    check_observation_type,
    neighbourhood_errors,
    raw_observation_high,
)
from .options import (
    ACTION_TYPES,
    DEFAULT_ROLL_LIMIT,
    ENV_VERSION,
    TASK_OPTIONS,
    RewardWeights,
    StartDistribution,
    StepResult,
    check_env_version,
    check_error_memory,
    check_smoothness,
    finite_report,
    resolve_reward_weights,
    resolve_start,
    task_bytes,
)
from .presentation import Presentation


class FormationTask(Presentation):
    """Batched formation-tracking task: ``B`` environments of ``N`` agents.

    Args:
        scenario: the task.
        num_envs: B.
        reward_weights: see :class:`RewardWeights` (default: the env version's).
        pitch_limit: |theta| [rad] above which the episode terminates
            (the Euler-angle kinematics are singular at pi/2).
        roll_limit: wrapped |phi| [rad] above which the episode terminates (``"roll_limit"``), in
            (0, pi]; pi never ends one. Default (None): :data:`DEFAULT_ROLL_LIMIT` for vehicles with
            restoring forces (a real vehicle past it is on its side: rolled over), pi for the paper's
            neutral vehicle, whose episodes (and golden values) are those of earlier releases.
        velocity_limit: a body velocity beyond it [m/s, rad/s] counts as an exploded
            state (so does a vehicle beyond ``scenario.position_limit`` from the reference). Default:
            1000 before version 3, :data:`~.observation.V3_VELOCITY_LIMIT` (20) from it, where it also
            bounds the declared observation.
        start_time_range: episodes start at t0 ~ U(0, start_time_range) (0 = t0 = 0).
        start: initial-state distribution, see :class:`StartDistribution`.
        action_type: ``"force"``, ``"acceleration"`` or (vehicles with thrusters) ``"thrusters"``
            (:data:`ACTION_TYPES`); the action has 6 values per agent, or one per thruster.
        accel_max: full-scale commanded acceleration per DOF (acceleration level); default
            ``tau_max / diag(M)`` of the heaviest nominal vehicle per DOF: the acceleration the
            actuators give every vehicle at rest, so both levels span the same range.
        autoreset: reset environments that ended inside :meth:`step`
            (same-step, as SB3 and Gymnasium's SAME_STEP mode expect).
        env_version: the defaults of that registered version: the reward (0, 1, 2 and 3 as 2) and,
            from 3, the raw observation's wrapped angles and guaranteed bounds
            (:func:`~.observation.raw_observation_high`).
        threads: numba threads the fleets are split over (default 1, on every front end: on a shared
            machine one thread was faster in every timed run). Results are bit-identical for any count.
        observation_type: what the front ends hand the agents, ``"raw"`` or ``"body"``
            (:mod:`auv_formation_env.envs.observation`). The task itself always computes and returns the
            raw observation (controllers and priors act on it); :meth:`present` turns it into the type.
        error_memory: the time constant T [s] of each agent's error memory, the leaky integral
            m <- exp(-dt / T) m + dt z of its own neighbourhood error z after each decision (zero at reset),
            observed after the observation and the command (:func:`~.observation.memory_features`);
            0 (default): none.
    """

    def __init__(
        self,
        scenario: Scenario,
        num_envs: int = 1,
        reward_weights: RewardWeights | None = None,
        pitch_limit: float = 1.4,
        velocity_limit: float | None = None,
        roll_limit: float | None = None,
        start_time_range: float = 0.0,
        autoreset: bool = False,
        start: StartDistribution | None = None,
        action_type: str = "force",
        accel_max: tuple[float, ...] | np.ndarray | None = None,
        env_version: int = ENV_VERSION,
        threads: int = 1,
        observation_type: str = "raw",
        action_mode: str = "absolute",
        action_rate: float = 10.0,
        action_tau: float = 0.2,
        observe_action: bool | None = None,
        error_memory: float = 0.0,
    ) -> None:
        self.observation_type = check_observation_type(observation_type)
        self.error_memory = check_error_memory(error_memory)
        self.action_mode, self.action_rate, self.action_tau, self.observe_action = check_smoothness(
            action_mode, action_rate, action_tau, observe_action
        )
        env_version = check_env_version(env_version)
        pitch_limit = check_real(pitch_limit, "pitch_limit")
        if not 0 < pitch_limit < np.pi / 2:
            raise ValueError(f"pitch_limit must be in (0, pi/2), got {pitch_limit}")
        if velocity_limit is None:
            velocity_limit = V3_VELOCITY_LIMIT if env_version >= WRAPPED_VERSION else 1e3
        velocity_limit = check_real(velocity_limit, "velocity_limit", minimum=0.0, maximum=OBS_BOUND)
        if roll_limit is None:
            restoring = any(np.any(v.restoring_coefficients() != 0) for v in getattr(scenario, "vehicles", ()))
            roll_limit = DEFAULT_ROLL_LIMIT if restoring else np.pi
        roll_limit = check_real(roll_limit, "roll_limit")
        if not 0 < roll_limit <= np.pi:
            raise ValueError(f"roll_limit must be in (0, pi] (pi: never), got {roll_limit}")
        start_time_range = check_real(start_time_range, "start_time_range", minimum=0.0)
        if not isinstance(action_type, str) or action_type not in ACTION_TYPES:
            raise ValueError(f"action_type must be one of {ACTION_TYPES}, got {short(action_type)}")
        if not isinstance(scenario, Scenario):
            raise TypeError(f"FormationTask: scenario must be a Scenario, got {type(scenario).__name__}")
        if accel_max is None:
            with np.errstate(all="ignore"):  # (a non-finite result is named below)
                amax = scenario.tau_max / np.max([v.mass_diag for v in scenario.nominal], axis=0)
            where = "accel_max (the default: tau_max / the heaviest nominal mass per DOF)"
        else:
            amax, where = real_array(accel_max, "accel_max").reshape(-1), "accel_max"
        valid = amax.shape == (6,) and bool(
            np.isfinite(amax).all() and (amax > 0).all() and (amax <= limit("magnitude")).all()
        )
        if not valid and accel_max is None and action_type != "acceleration":
            # (the default scale is not used at the force or thrusters level: a vehicle whose default would
            # be out of range, e.g. of tiny inertia, is not refused for it; the scale reads 1 there)
            amax, valid = np.ones(6), True
        if not valid:
            raise ValueError(
                f"{where} must be 6 positive finite numbers up to {limit('magnitude'):g}, got {short(amax)}"
            )
        self.scenario = scenario
        self.env_version = int(env_version)
        check_int(num_envs, "num_envs", 1, limit("num_envs"))
        need = task_bytes(scenario, int(num_envs))
        if need > limit("batch_bytes"):
            raise ValueError(
                f"num_envs = {num_envs} fleets of {scenario.n_agents} agents (delay buffer "
                f"{scenario.conditions.delay_steps + 1} steps) would need ~{need / 2**30:.1f} GiB; the limit is "
                f"{limit('batch_bytes') / 2**30:g} GiB (fewer fleets, agents or delay steps)"
            )
        n_thr = scenario.vehicles[0].n_thrusters
        if action_type == "thrusters" and not n_thr:
            raise ValueError(
                "action_type='thrusters' needs vehicles with thrusters (e.g. vehicles='bluerov2_heavy'); this "
                "scenario's vehicles apply their generalized force directly"
            )
        if action_type == "thrusters" and scenario.conditions.rate_limit > 0:
            raise ValueError(
                "conditions.rate_limit bounds the generalized force's rate; with action_type='thrusters' each "
                "thruster's own lag bounds it (set rate_limit = 0)"
            )
        self.sim = FormationSim(scenario, num_envs, threads)
        self.threads = self.sim.threads
        self.num_envs = B = self.sim.num_envs
        self.n_agents = N = scenario.n_agents
        self.reward_weights = reward_weights or resolve_reward_weights(None, env_version)
        self._weights = self.reward_weights.array()
        limits = {
            "pitch_limit": pitch_limit,
            "position_limit": scenario.position_limit,
            "velocity_limit": velocity_limit,
            "wrap_angles": float(env_version >= WRAPPED_VERSION),
            "roll_limit": roll_limit,
        }
        self.velocity_limit = float(velocity_limit)
        self.pitch_limit = float(pitch_limit)
        self.roll_limit = float(roll_limit)
        self.start_time_range = float(start_time_range)
        self.start = start or StartDistribution()
        horizon = max(self.start_time_range, self.start.time_range)  # (reset(options) may force any kind)
        if horizon > 0:  # episodes may start later on the reference: it must stay finite there too
            where = f"start_time_range / start.time_range = {horizon:g} s"
            check_reference(scenario.trajectory, horizon + scenario.duration, where)
        self.action_type = action_type
        #: values per agent's action: 6, or one per thruster at the thrusters level
        self.action_dim = n_thr if action_type == "thrusters" else 6
        self.n_thrusters = n_thr
        self.accel_max = amax
        self.autoreset = autoreset
        self.max_degree = max(scenario.graph.max_degree, 1)
        self.obs_dim = observation_dim(self.max_degree)
        #: each raw observation component's bound (the kernel clips there, and reaching it ends the episode)
        self.obs_high = raw_observation_high(
            scenario, self.max_degree, pitch_limit, velocity_limit, horizon, env_version
        )
        self._limits = np.concatenate([[limits[name] for name in LIMIT_NAMES], self.obs_high])
        self._nbr_idx, self._nbr_w = scenario.graph.neighbour_table()
        self._pinning = np.ascontiguousarray(scenario.graph.pinning, dtype=float)
        self._offsets = np.ascontiguousarray(scenario.formation.offsets)
        self._graph = (self._offsets, self._nbr_idx, self._nbr_w, self._pinning)  # the kernel's graph tuple
        self.tau_max = float(scenario.tau_max)
        self.max_steps = scenario.max_steps
        self.steps = np.zeros(B, dtype=np.int64)
        self.prev_action = np.zeros((B, N, 6))
        #: the command each agent's action set at the last step, in [-1, 1] [B, N, action_dim] (zero at reset):
        #: with ``action_mode="rate"`` the state the actions integrate; observed with ``observe_action``
        self.command = np.zeros((B, N, self.action_dim))
        # the command's largest change per decision (rate mode): action_rate [1/s] x the decision period
        self._rate_step = self.action_rate * scenario.dt if self.action_mode == "rate" else 0.0
        if self.action_mode == "rate" and not self._rate_step >= 1e-12:  # (5e-324 x dt rounds to 0: absolute mode)
            raise ValueError(
                f"action_rate = {short(self.action_rate)} full scales/s moves the command by "
                f"{short(self._rate_step)} per decision of {short(scenario.dt)} s: too little to act (>= 1e-12)"
            )
        #: each agent's error memory (``error_memory``): the leaky integral of its neighbourhood error z,
        #: Earth frame [B, N, 6] (m s, rad s), zero at reset; decays by exp(-dt / error_memory) per decision
        self.memory = np.zeros((B, N, MEMORY_DIM))
        self._memory_decay = float(np.exp(-scenario.dt / self.error_memory)) if self.error_memory else 0.0
        # the filter's gain per decision (filter mode): 1 - exp(-dt / tau), the exact first-order lag
        self._filter_gain = -np.expm1(-scenario.dt / self.action_tau) if self.action_mode == "filter" else 0.0
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(B)]
        self._all = np.ones(B, dtype=bool)
        self.obs = np.zeros((B, N, self.obs_dim), dtype=np.float32)
        self.conditions = ConditionState(scenario.conditions, self.sim, self._nbr_idx, self._nbr_w)
        self._imperfect_obs = scenario.conditions.affects_observations
        self._no_recv = np.zeros((1, 1, 1, 18))
        # what each vehicle measured of its own pose and velocity at the last observation
        # (the acceleration level's inner loop runs on it, as the reference controllers do)
        self._meas_eta = np.zeros((B, N, 6))
        self._meas_nu = np.zeros((B, N, 6))
        self.reset_result: StepResult | None = None  # the last reset's evaluation (its infos; rows of its envs)
        # one compiled call per step where nothing runs between the kernels (see _step_fused)
        self._fused = (
            self.conditions.passes_through and scenario.trajectory._code >= 0
            and not self.sim.restoring and not n_thr  # (the fused kernel carries the paper's RK4 kernel only)
        )  # fmt: skip
        # vehicles with thrusters: their own fused step under the same conditions (step_ideal_thrusters)
        self._fused_thrusters = bool(
            n_thr and self.conditions.passes_through and self.threads == 1 and scenario.trajectory._code >= 0
        )
        nominal = scenario.nominal
        self._nominal_mass = np.stack([v.mass_diag for v in nominal])  # [N, 6]
        self._nominal_packed = np.stack([v.packed() for v in nominal])  # [N, P]
        # the fused steps' nominal model: only the acceleration level uses it (None selects the others' code)
        self._fused_nominal = (self._nominal_mass, self._nominal_packed) if self.action_type == "acceleration" else None

    @classmethod
    def build(
        cls,
        scenario: ScenarioLike,
        num_envs: int,
        autoreset: bool,
        *,
        owner: str = "FormationTask.build",
        owner_options: tuple[str, ...] = (),
        **options: Any,
    ) -> FormationTask:
        """The one constructor behind every front end: split ``options`` into the task options
        (:data:`TASK_OPTIONS`) and scenario-field overrides, resolve the scenario (preset name,
        file, dict or Scenario), the reward weights and the start distribution, then build.

        An unknown option raises the ``TypeError`` Python raises for an unknown keyword of ``owner``
        (the front end's name), listing every valid option (``owner_options``: the front end's own)."""
        known = (*TASK_OPTIONS, *Scenario.__dataclass_fields__, "max_cycles")
        unknown = [k for k in options if k not in known]
        if unknown:
            raise unexpected_keyword(owner, unknown, (*known, "scenario", *owner_options))
        # PettingZoo's (and MPE's) episode length in steps: the scenario's duration in decisions
        max_cycles = options.pop("max_cycles", None)
        if max_cycles is not None:
            if "duration" in options:
                raise ValueError("give max_cycles (steps) or duration (seconds), not both")
            check_int(max_cycles, "max_cycles (the episode length in steps)", 1, 10**7)
        task_opts = {k: options.pop(k) for k in TASK_OPTIONS if k in options}
        # (an unknown env_version is refused by the constructor)
        version = task_opts.get("env_version", ENV_VERSION)
        task_opts["reward_weights"] = resolve_reward_weights(task_opts.get("reward_weights"), version)
        task_opts["start"] = resolve_start(task_opts.get("start"))
        sc = make_scenario(scenario, **options)
        if max_cycles is not None:
            sc = sc.replace(duration=max_cycles * sc.dt)
        return cls(sc, num_envs=num_envs, autoreset=autoreset, **task_opts)

    # ------------------------------------------------------------------
    def _force(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Commanded force/moment [B, N, 6] of the clipped action ``a`` and where it saturated."""
        if self.action_type == "force":
            return a * self.tau_max, np.abs(a) >= 1.0
        # tau = M (a_cmd - v_dot_free), v_dot_free = -M^-1 (C(v) v + D(v) v): nominal model, measured state
        free = state_derivative(self._meas_eta, self._meas_nu, np.zeros_like(a), self._nominal_packed)[..., 6:]
        tau = self._nominal_mass * (a * self.accel_max - free)
        return np.clip(tau, -self.tau_max, self.tau_max), np.abs(tau) > self.tau_max

    # ------------------------------------------------------------------
    def _initial_state(self, b: int, kind: str | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """Initial (eta, nu, t0) of env ``b``, drawn from its generator (see :class:`StartDistribution`)."""
        sc, st = self.scenario, self.start
        rng = self.rngs[b]
        if kind is None:
            p = st.probabilities
            # one kind without a draw: the scenario-only default consumes no random numbers (as before)
            kind = st.KINDS[int(np.argmax(p))] if p.max() == 1.0 else st.KINDS[rng.choice(3, p=p)]
        t_range = self.start_time_range if kind == "scenario" else st.time_range
        t0 = rng.uniform(0.0, t_range) if t_range > 0 else 0.0
        if kind == "scenario":
            eta = np.array(sc.initial_eta, dtype=float)
            if sc.init_pos_noise > 0:
                eta[:, :3] += rng.uniform(-sc.init_pos_noise, sc.init_pos_noise, (self.n_agents, 3))
            if sc.init_att_noise > 0:
                eta[:, 3:] += rng.uniform(-sc.init_att_noise, sc.init_att_noise, (self.n_agents, 3))
                eta[:, 4] = np.clip(eta[:, 4], -0.5 * self.pitch_limit, 0.5 * self.pitch_limit)
            return eta, np.array(sc.initial_nu, dtype=float), t0
        pose, vel, _ = (r[0] for r in sc.trajectory(np.array([t0])))
        eta = pose[None] + self._offsets
        if kind == "near":
            eta[:, :3] += rng.uniform(-st.near_pos, st.near_pos, (self.n_agents, 3))
            eta[:, 3:] += rng.uniform(-st.near_att, st.near_att, (self.n_agents, 3))
            nu = np.einsum("nij,j->ni", jacobian_inverse(eta), vel)  # moving with the reference
            nu += rng.uniform(-st.near_vel, st.near_vel, (self.n_agents, 6))
        else:
            eta[:, :3] += rng.uniform(-st.offset_pos, st.offset_pos, (self.n_agents, 3))
            eta[:, 3:] += rng.uniform(-st.offset_att, st.offset_att, (self.n_agents, 3))
            nu = np.zeros((self.n_agents, 6))
        return eta, nu, t0

    def reset(
        self,
        seeds: list[int | None] | None = None,
        env_ids: np.ndarray | None = None,
        start: str | None = None,
        _in_place: bool = False,
    ) -> np.ndarray:
        """Reset the given environments (all by default); ``seeds[k]`` reseeds env ``env_ids[k]``;
        ``start`` forces one kind of :class:`StartDistribution` for this reset.

        ``_in_place`` (internal, autoreset) writes the new first observations into
        the current observation array, which the caller has not handed out yet.
        """
        if start is not None and start not in StartDistribution.KINDS:
            raise ValueError(f"reset option start must be one of {StartDistribution.KINDS}, got {short(start)}")
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64)
        if seeds is not None:
            if len(seeds) != len(ids):
                raise ValueError(f"reset: {len(seeds)} seeds for {len(ids)} environments")
            for b, s in zip(ids, seeds, strict=False):
                if s is not None:
                    self.rngs[b] = seeding.np_random(int(s))[0]
        self.sim.detach_thrust()  # (once: the last step's infos may hold the thrust arrays)
        for b in ids:
            eta, nu, t0 = self._initial_state(int(b), start)
            self.sim.set_state(int(b), eta, nu, t0)
            self.conditions.reset(int(b), self.rngs[b])
        self.steps[ids] = 0
        self.prev_action[ids] = 0.0
        self.command[ids] = 0.0
        self.memory[ids] = 0.0
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[ids] = True
        res = self._evaluate(self.prev_action, mask, in_place=_in_place)
        # what the front ends report in reset infos, a step's keys (tau 0, nothing saturated); rows of the
        # reset envs only (the others were not evaluated)
        res.saturated = np.zeros((self.num_envs, self.n_agents, self.action_dim), dtype=bool)
        if self.n_thrusters:
            res.thrust, res.tau_achieved = self.sim.thrust.copy(), self.sim.tau_achieved.copy()
        self.reset_result = res
        return res.obs

    def observe(self) -> np.ndarray:
        """Observations of the current state of every env [B, N, D], without stepping (for analysis:
        change ``sim``'s state, then look at what each agent would observe). Under imperfect sensing
        or communication this is one more observation of the conditions (noise drawn, messages passed)."""
        return self._evaluate(self.prev_action, self._all).obs

    def ideal_observations(self) -> np.ndarray:
        """What every agent would observe of the current state with ideal sensing and communication
        [B, N, D]: no noise, delay or loss. Privileged (for a teacher or a critic in training; no agent
        observes it under imperfect conditions). Changes nothing: no noise is drawn, no message passed."""
        B, N = self.num_envs, self.n_agents
        sim = self.sim
        formation_error, e1, e1_dot = (np.empty((B, N, 6)) for _ in range(3))
        obs = np.empty_like(self.obs)
        reward, code = np.zeros((B, N)), np.zeros(B, dtype=np.int64)  # (not returned)
        args = (
            (sim.eta, sim.nu, sim.eta_dot),
            (self.prev_action, self.prev_action),  # the observation's last action is the one applied
            sim.reference(),
            self._graph,
            self._weights,
            self._limits,
            self._all,
            (formation_error, e1, e1_dot),
            (sim.eta, sim.nu, e1, e1_dot, self._no_recv),
            False,
            (obs, reward, code),
        )
        run_kernel(evaluate, evaluate_threaded, args, B, self.threads)
        return obs

    def _evaluate(self, action: np.ndarray, mask: np.ndarray, in_place: bool = False) -> StepResult:
        B, N = self.num_envs, self.n_agents
        ref_pose, ref_vel, ref_acc = self.sim.reference()
        formation_error = np.empty((B, N, 6))
        e1 = np.empty((B, N, 6))
        e1_dot = np.empty((B, N, 6))
        reward = np.zeros((B, N))
        termination_code = np.zeros(B, dtype=np.int64)
        # never write into an array already handed out: fresh for a full step, a copy for a partial reset
        if in_place:
            obs = self.obs
        else:
            obs = np.empty_like(self.obs) if mask is self._all or mask.all() else self.obs.copy()
        if self._imperfect_obs:
            seen = self.conditions.observe(self.steps, ref_pose, ref_vel, self._offsets, self._pinning, mask, self.rngs)
        else:
            seen = (self.sim.eta, self.sim.nu, e1, e1_dot, self._no_recv)
        if self.action_type == "acceleration":
            self._meas_eta[mask] = seen[0][mask]
            self._meas_nu[mask] = seen[1][mask]
        args = (
            (self.sim.eta, self.sim.nu, self.sim.eta_dot),
            (action, self.prev_action),
            (ref_pose, ref_vel, ref_acc),
            self._graph,
            self._weights,
            self._limits,
            mask,
            (formation_error, e1, e1_dot),
            seen,
            self._imperfect_obs,
            (obs, reward, termination_code),
        )
        run_kernel(evaluate, evaluate_threaded, args, B, self.threads)
        self.obs = obs
        return self._result(obs, reward, termination_code, (formation_error, e1, e1_dot), np.zeros((B, N, 6)))

    def _result(
        self,
        obs: np.ndarray,
        reward: np.ndarray,
        termination_code: np.ndarray,
        errors: Any,
        tau: np.ndarray,
        saturated: np.ndarray | None = None,
    ) -> StepResult:
        """The StepResult of an evaluation: a fleet whose state left the numbers keeps finite infos."""
        formation_error, e1, e1_dot = errors
        ended = termination_code != 0
        self._ended_count = np.count_nonzero(termination_code)  # (the step's truncation reads it)
        if self._ended_count:
            for arr in (formation_error, e1, e1_dot):
                arr[ended] = finite_report(arr[ended])
        return StepResult(
            obs=obs,
            reward=reward,
            terminated=ended,
            truncated=np.zeros(self.num_envs, dtype=bool),
            termination_code=termination_code,
            e1=e1,
            e1_dot=e1_dot,
            formation_error=formation_error,
            tau=tau,
            t=self.sim.t.copy(),
            saturated=saturated,
        )

    def step(self, action: np.ndarray) -> StepResult:
        """Apply ``action`` [B, N, A] in [-1, 1] (clipped) at the task's action level (A = :attr:`action_dim`)."""
        a = np.asarray(action, dtype=float)
        shape = (self.num_envs, self.n_agents, self.action_dim)
        if a.shape != shape:
            what = "thrusters" if self.action_type == "thrusters" else "6"
            raise ValueError(f"action must have shape {shape} (envs, agents, {what}), got {a.shape}")
        if not np.isfinite(a).all():
            bad = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(f"action contains a non-finite value at (env, agent, dof) = {tuple(bad.tolist())}")
        return self._step(a)

    def _step_fused(self, a: np.ndarray) -> StepResult:
        """The step as one compiled call (:func:`~auv_formation_env.envs.kernel.step_ideal`, or with several
        threads :func:`~auv_formation_env.envs.kernel.step_ideal_threaded`): under ideal conditions, with a
        built-in trajectory. The same kernels in the same order as the
        general path, so the same bits (tested); the Python between them is what it saves."""
        B, N = self.num_envs, self.n_agents
        sim, traj = self.sim, self.scenario.trajectory
        clipped, tau = np.empty((B, N, 6)), np.empty((B, N, 6))
        saturated = np.empty((B, N, 6), dtype=bool)
        errors = np.empty((3, B, N, 6))
        refs = np.empty((3, B, 6))
        obs = np.empty_like(self.obs)
        reward, code = np.zeros((B, N)), np.zeros(B, dtype=np.int64)
        args = (
            0 if self.action_type == "force" else 1,
            a,
            (clipped, tau, saturated, self.prev_action, self._meas_eta, self._meas_nu, self.tau_max, self.accel_max),
            self._fused_nominal,
            (sim.eta, sim.nu, sim.eta_dot, sim.t),
            (sim.params, sim.dist, sim.d_extra, sim.kernel_current, sim.dt, sim.substeps),
            (traj._code, traj._params(), refs),
            self._graph, self._weights, self._limits, self._all,
            (errors[0], errors[1], errors[2]),
            (obs, reward, code),
        )  # fmt: skip
        run_kernel(step_ideal, step_ideal_threaded, args, B, self.threads)
        self.steps += 1
        self.prev_action = clipped
        self.obs = obs
        return self._result(obs, reward, code, errors, tau, saturated)

    def _step(self, a: np.ndarray) -> StepResult:
        """:meth:`step` of an action already checked (a finite float array [B, N, 6]): the front ends check
        their own action format at the boundary and call this."""
        if self._rate_step:  # the action moves the command by at most action_rate x dt per decision
            a = np.minimum(np.maximum(self.command + self._rate_step * np.minimum(np.maximum(a, -1.0), 1.0), -1.0), 1.0)
            self.command = a
        elif self._filter_gain:  # the command follows the action through the first-order lag
            a = self.command + self._filter_gain * (np.minimum(np.maximum(a, -1.0), 1.0) - self.command)
            self.command = a
        elif self.observe_action:
            self.command = np.minimum(np.maximum(a, -1.0), 1.0)
        if self._fused:
            res = self._step_fused(a)
        elif self.n_thrusters:
            res = self._step_thrusters(a)
        else:
            clipped = np.minimum(np.maximum(a, -1.0), 1.0)
            tau, saturated = self._force(clipped)
            if self.action_type != "force":  # (at the force level |clipped| >= 1 already marks |a| > 1)
                saturated |= np.abs(a) > 1.0
            tau = self.conditions.before_step(tau, self.rngs)
            self.sim.step(*self.conditions.delay(tau))
            self.steps += 1
            res = self._evaluate(clipped, self._all)
            res.tau, res.saturated = tau, saturated
            self.prev_action = clipped
        # (a finite action gives a finite force; the acceleration level's may not be, from a non-finite state)
        if self.action_type != "force" and not np.isfinite(res.tau).all():
            res.tau = finite_report(res.tau)
        if res.thrust is not None and self._ended_count and not np.isfinite(res.tau_achieved).all():
            res.thrust, res.tau_achieved = finite_report(res.thrust), finite_report(res.tau_achieved)
        res.truncated = self.steps >= self.max_steps
        if self._ended_count:  # (terminated beats truncated)
            res.truncated &= ~res.terminated
        if self.error_memory:  # the memory takes in the observation this step returns
            self.memory = self._memory_decay * self.memory + self.scenario.dt * neighbourhood_errors(res.obs)
        if self.autoreset:
            done = np.flatnonzero(res.terminated | res.truncated)
            if len(done):
                res.final_ids = done
                res.final_obs = res.obs[done]  # a copy (fancy indexing)
                res.final_command = self.command[done]
                res.final_memory = self.memory[done]
                res.final_state = self.states(done)  # (a centralised critic bootstraps from it)
                self.reset(env_ids=done, _in_place=True)
                res.obs = self.obs
        return res

    def _step_thrusters(self, a: np.ndarray) -> StepResult:
        """The step of vehicles with thrusters. At the thrusters level the action is the thrust command
        (a of the forward or reverse limit); at the force and acceleration levels the force is allocated
        (:meth:`FormationSim.allocate`) and a degree of freedom counts as saturated where the thrusters
        cannot give what was asked. The reward's effort terms see the commanded generalized force over
        tau_max at every level (at the thrusters level, alloc @ command / tau_max, clipped to [-1, 1])."""
        sim = self.sim
        if self._fused_thrusters:
            return self._step_fused_thrusters(a)
        B, N = self.num_envs, self.n_agents
        if self.action_type == "thrusters":
            clipped, saturated = np.empty_like(a), np.empty(a.shape, dtype=bool)
            command, tau, effort = np.empty_like(a), np.empty((B, N, 6)), np.empty((B, N, 6))
            thrusters_level(
                a, sim.alloc, sim.thrust_lo, sim.thrust_hi, self.tau_max, clipped, saturated, command, tau, effort
            )
            self.conditions.before_step(tau, self.rngs)  # (the slowly varying loads and current; no rate limit)
            sim.step_thrust(*self.conditions.delay(command))
        else:
            clipped = np.minimum(np.maximum(a, -1.0), 1.0)
            tau, saturated = self._force(clipped)
            if self.action_type != "force":
                saturated |= np.abs(a) > 1.0
            tau = self.conditions.before_step(tau, self.rngs)
            command = sim.allocate(tau)
            saturated |= sim.unmet
            effort = clipped
            sim.step_thrust(*self.conditions.delay(command))
        self.steps += 1
        res = self._evaluate(effort, self._all)
        res.tau, res.saturated = tau, saturated
        res.thrust, res.tau_achieved = sim.thrust, sim.tau_achieved  # (fresh each step: no copy)
        self.prev_action = effort
        return res

    def _step_fused_thrusters(self, a: np.ndarray) -> StepResult:
        """:meth:`_step_thrusters` as one compiled call (:func:`~auv_formation_env.envs.kernel.step_ideal_thrusters`),
        under the conditions of :meth:`_step_fused`; the same bits as the general path (tested)."""
        B, N = self.num_envs, self.n_agents
        sim, traj = self.sim, self.scenario.trajectory
        clipped, saturated = np.empty_like(a), np.empty(a.shape, dtype=bool)
        tau, effort = np.empty((B, N, 6)), np.empty((B, N, 6))
        errors = np.empty((3, B, N, 6))
        refs = np.empty((3, B, 6))
        obs = np.empty_like(self.obs)
        reward, code = np.zeros((B, N)), np.zeros(B, dtype=np.int64)
        level = {"force": 0, "acceleration": 1, "thrusters": 2}[self.action_type]
        thr = sim.thruster_arrays()
        step_ideal_thrusters(
            level,
            a,
            (clipped, tau, saturated, self.prev_action, self._meas_eta, self._meas_nu, self.tau_max, self.accel_max),
            self._fused_nominal,
            (sim.eta, sim.nu, sim.eta_dot, sim.t),
            (sim.params, sim.dist, sim.d_extra, sim.kernel_current, sim.dt, sim.substeps),
            (sim.alloc, sim.alloc_weighted, sim.alloc_pinv, sim.alloc_hess, sim.thrust_lo, sim.thrust_hi,
             sim.thrust_decay, thr[2], sim.thrust_cmd, thr[4], sim.unmet, effort, thr[5]),
            (traj._code, traj._params(), refs),
            self._graph, self._weights, self._limits, self._all,
            (errors[0], errors[1], errors[2]),
            (obs, reward, code),
        )  # fmt: skip
        sim.thrust, sim.tau_achieved = thr[5], thr[4]
        self.steps += 1
        self.prev_action = effort
        self.obs = obs
        res = self._result(obs, reward, code, errors, tau, saturated)
        res.thrust, res.tau_achieved = sim.thrust, sim.tau_achieved  # (fresh each step: no copy)
        return res

    def interface_options(self) -> dict[str, Any]:
        """The env options that define what a policy's actions and observations mean here: decision period
        and physics substeps, action level and scale, the smoothness options. A checkpoint records them
        (``meta.json`` ``env_options``) and ``load_policy`` compares them with its env's."""
        return {
            "dt": float(self.scenario.dt),
            "substeps": int(self.scenario.substeps),
            "action_type": self.action_type,
            "accel_max": [float(x) for x in self.accel_max],
            "action_mode": self.action_mode,
            "action_rate": float(self.action_rate),
            "action_tau": float(self.action_tau),
            "observe_action": bool(self.observe_action),
            "error_memory": float(self.error_memory),
        }

    def states(self, ids: np.ndarray | None = None) -> np.ndarray:
        """Global state of every env (or of the envs ``ids``) [B, state_dim]: per agent [eta (6), nu (6)],
        then t and the reference (pose, vel, acc), then, for vehicles with thrusters, every thruster's
        thrust (N x M: with the lag, part of what the next state depends on). Privileged: no agent
        observes it (a centralised critic may). ``ids``: the autoreset's final states are of the ended
        fleets only (all of them made it a full pass over B fleets at every step where one ended)."""
        sim = self.sim
        sel = slice(None) if ids is None else np.asarray(ids)
        eta, nu, t = sim.eta[sel], sim.nu[sel], sim.t[sel]
        B = len(t)
        parts = [np.concatenate([eta, nu], axis=2).reshape(B, -1), t[:, None], *self.scenario.trajectory(t)]
        if self.n_thrusters:
            parts.append(sim.thrust[sel].reshape(B, -1))
        return finite_report(np.concatenate(parts, axis=1)).astype(np.float32)

    def state(self, b: int = 0) -> np.ndarray:
        """Global state of env ``b`` (one row of :meth:`states`)."""
        return self.states(np.array([b]))[0]

    @property
    def state_dim(self) -> int:
        return self.n_agents * 12 + 1 + 18 + self.n_agents * self.n_thrusters
