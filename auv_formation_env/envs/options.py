"""What configures a task besides its scenario, and what one of its steps returns: the env versions, the
reward weights, the start distribution, the action levels and smoothness options, the checks that hold
each at the boundary, and :class:`StepResult`. Every front end takes these options (:data:`TASK_OPTIONS`);
:class:`~auv_formation_env.envs.task.FormationTask` runs them. docs/reward.md gives the reward's reasoning, docs/usage.md the versions."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._fields import check_keys, check_number, check_real, limit, short
from ..scenarios.scenario import Scenario
from .kernel import OBS_BOUND, WEIGHT_NAMES

#: The default version of every front end (``parallel_env``, ``AUVFormation-v3``, ``auv_formation_v3``, the
#: ladder's rungs), the latest: version 2's reward, the raw observation wrapped and bounded (docs/usage.md).
#: The shipped results keep the versions they were flown on (version 2; ``studies.study_runs.RESULTS_VERSION``).
ENV_VERSION = 3
ENV_VERSIONS = (0, 1, 2, 3)


@dataclass(frozen=True)
class RewardWeights:
    """Per-agent reward weights (see docs/reward.md for the reasoning behind the defaults).

    ``r_i = track_pos K_pos(|xi_pos|) + track_att K_att(|xi_att|) + track_vel K_vel(|xi_dot_pos + xi_pos / tau|)
    + track_consensus K_pos(|e1_pos|) + alive
    - (form_pos |xi_pos| + form_att |xi_att| + pos |e1_pos| + att |e1_att| + vel |e1_dot|
    + effort mean(a^2) + smooth mean(da^2))``

    ``K(x)`` is the mean of exp(-x / sigma) over the length scales of
    :data:`.kernel.TRACK_POS_SCALES` (and the attitude and velocity tables): 1 on
    the slot, a slope at every distance from a centimetre to a hundred metres.
    ``xi_dot_pos`` is the Earth-frame velocity error to the reference and ``tau`` = 1 s
    (:data:`.kernel.TRACK_VEL_TAU`): the velocity kernel rewards closing on the slot with that time
    constant, not merely matching the reference's velocity. The consensus kernel is
    on what the agent observes (its own consensus error), the others on privileged errors.

    ``|.|`` is the Euclidean norm; ``xi_i = eta_i - eta^d - c_i`` the agent's
    formation error (the quantity the metrics report; privileged information:
    a non-pinned agent does not observe it, only its reward depends on it);
    ``e1_i`` its consensus error (paper eq. 2); ``a`` its action in
    [-1, 1]^6 and ``da`` its change since the last step. ``clip > 0``
    bounds each per-step reward below at ``-clip``; ``termination_penalty``
    is subtracted once when the episode terminates (not on truncation).

    Surviving always beats dying when ``termination_penalty >= clip / (1 - gamma)``:
    continuing can cost at most that much in discounted reward. The defaults
    (clip 10, penalty 2000) satisfy it for any discount ``gamma <= 0.995``.
    :meth:`v0` gives the weights of the ``-v0`` envs (no formation term, no clip,
    penalty 100), kept so that published results stay reproducible.
    """

    form_pos: float = 1.0
    form_att: float = 1.0
    pos: float = 0.5
    att: float = 0.5
    vel: float = 0.1
    effort: float = 0.05
    smooth: float = 0.5
    termination_penalty: float = 2000.0
    clip: float = 10.0
    track_pos: float = 0.0
    track_att: float = 0.0
    track_vel: float = 0.0
    alive: float = 0.0
    track_consensus: float = 0.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            check_number(getattr(self, name), f"reward_weights.{name}")
            if getattr(self, name) > limit("reward_weight"):  # (a mean over agents would overflow to inf)
                raise ValueError(
                    f"reward_weights.{name} = {short(getattr(self, name))} is above the limit {limit('reward_weight'):g}"
                )

    @classmethod
    def v1(cls) -> RewardWeights:
        """The reward of version 1 (clipped error norms, penalty 2000)."""
        return cls()

    @classmethod
    def v2(cls) -> RewardWeights:
        """The reward of version 2: positive multi-scale tracking kernels of the formation error, an
        alive constant that covers the largest action cost (so every step is worth >= 0 and surviving
        always beats dying, for any discount), small effort and smoothness costs, no clip."""
        return cls(
            form_pos=0.0, form_att=0.0, pos=0.0, att=0.0, vel=0.0, effort=0.02, smooth=0.05,
            termination_penalty=1.0, clip=0.0, track_pos=1.0, track_att=0.25, track_vel=0.25, alive=0.22,
        )  # fmt: skip

    @classmethod
    def for_version(cls, env_version: int) -> RewardWeights:
        """The defaults of a registered env version."""
        return {0: cls.v0, 1: cls.v1, 2: cls.v2, 3: cls.v2}[env_version]()  # (3 changes the observation)

    def bounds(self) -> tuple[float, float]:
        """(lowest, highest) per-step reward before the termination penalty, when the linear error terms
        are off (version 2); (-inf or -clip, the kernels' sum) otherwise."""
        action_cost = self.effort + 4.0 * self.smooth  # mean(a^2) <= 1, mean(da^2) <= 4
        top = self.track_pos + self.track_att + self.track_vel + self.track_consensus + self.alive
        linear = self.form_pos + self.form_att + self.pos + self.att + self.vel
        if linear > 0:
            return (-self.clip if self.clip > 0 else -np.inf), top
        low = self.alive - action_cost
        return (max(low, -self.clip) if self.clip > 0 else low), top

    def never_negative(self) -> bool:
        """True if every step is worth >= 0 (so dying, which ends the sum, never beats surviving)."""
        return self.bounds()[0] >= 0.0

    @classmethod
    def v0(cls) -> RewardWeights:
        """The reward of version 0 (consensus errors only, unclipped, penalty 100)."""
        return cls(form_pos=0.0, form_att=0.0, pos=1.0, att=1.0, termination_penalty=100.0, clip=0.0)

    def survival_discount(self) -> float:
        """Largest discount for which surviving always beats terminating (1 - clip / penalty; 0 if unclipped)."""
        if self.clip <= 0 or self.termination_penalty <= 0:
            return 0.0
        return max(0.0, 1.0 - self.clip / self.termination_penalty)

    def array(self) -> np.ndarray:
        """Packed for the kernel, in the order of :data:`.kernel.WEIGHT_NAMES`."""
        return np.array([getattr(self, name) for name in WEIGHT_NAMES])


def check_smoothness(
    action_mode: Any, action_rate: Any, action_tau: Any, observe_action: Any
) -> tuple[str, float, float, bool]:
    """The smoothness options at the boundary: (action_mode, action_rate, action_tau, observe_action).

    With ``action_mode="rate"`` each action changes the command by at most ``action_rate`` of full scale
    per second; with ``"filter"`` the command moves towards the action as a first-order lag of time
    constant ``action_tau`` [s], exactly discretised over the decision period. Either way the command
    starts at zero, stays in [-1, 1] and is the agent's own state, so it is observed (``observe_action``
    defaults to True there and may not be False)."""
    if not isinstance(action_mode, str) or action_mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {list(ACTION_MODES)}, got {short(action_mode)}")
    rate = check_real(action_rate, "action_rate (full scales per second)", 0.0, 1e4)
    if rate <= 0:
        raise ValueError(f"action_rate must be > 0 full scales per second, got {short(action_rate)}")
    tau = check_real(action_tau, "action_tau (the filter's time constant, s)", 0.0, 1e3)
    if tau <= 0:
        raise ValueError(f"action_tau must be > 0 s, got {short(action_tau)}")
    if observe_action is None:
        observe_action = action_mode != "absolute"
    if not isinstance(observe_action, (bool, np.bool_)):
        raise ValueError(f"observe_action must be True, False or None, got {short(observe_action)}")
    if action_mode != "absolute" and not observe_action:
        raise ValueError(
            f"observe_action=False with action_mode={action_mode!r}: the action moves a command that the agent "
            "must observe to know what its action does (leave observe_action at its default)"
        )
    return action_mode, rate, tau, bool(observe_action)


def check_env_version(value: Any) -> int:
    """An env version: one of :data:`ENV_VERSIONS` as an int (True, 1.0 or an array are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or int(value) not in ENV_VERSIONS:
        raise ValueError(f"env_version must be one of {ENV_VERSIONS}, got {short(value)}")
    return int(value)


def resolve_reward_weights(
    rw: RewardWeights | dict[str, float] | None, env_version: int = ENV_VERSION
) -> RewardWeights:
    """A RewardWeights from itself, or None (the env version's defaults), or a dict of fields
    (overrides of the env version's defaults)."""
    base = RewardWeights.for_version(check_env_version(env_version))
    if rw is None:
        return base
    if isinstance(rw, RewardWeights):
        return rw
    if not isinstance(rw, dict):
        raise TypeError(f"reward_weights must be a RewardWeights or a dict, got {type(rw).__name__}")
    check_keys(rw, RewardWeights.__dataclass_fields__, "reward_weights")
    return dataclasses.replace(base, **rw)


#: Action levels: ``"force"`` (tau = tau_max a, the paper's actuator), ``"acceleration"``
#: (a commanded body-frame acceleration a * accel_max turned into force by the vehicle's nominal
#: inverse dynamics, the inner loop of the reference controllers) and, for vehicles with thrusters,
#: ``"thrusters"`` (one command in [-1, 1] per thruster: a of its forward or reverse limit). With
#: thrusters, the first two levels' force is allocated to them. See docs/model.md.
ACTION_TYPES = ("force", "acceleration", "thrusters")


@dataclass(frozen=True)
class StartDistribution:
    """How each episode's initial state is drawn (every draw from the env's seeded generator).

    Each reset picks one of three kinds with probabilities proportional to the weights:

    * ``scenario``: the scenario's initial poses and velocities (plus its
      ``init_pos_noise`` / ``init_att_noise``): the paper's start;
    * ``near``: every vehicle on its slot eta^d(t0) + c_i, moving with the
      reference, perturbed by U(-near_pos, near_pos) m, U(-near_att, near_att) rad
      and U(-near_vel, near_vel) m/s (rad/s);
    * ``offset``: on its slot plus U(-offset_pos, offset_pos) m and
      U(-offset_att, offset_att) rad, at rest: large transients.

    The start time of the ``scenario`` kind is t0 ~ U(0, start_time_range) (the
    task option; the scenario's poses belong to t = 0, so a late start puts the
    vehicles far behind their slots); the ``near`` and ``offset`` kinds start at
    t0 ~ U(0, time_range) on the reference. The default
    (``scenario`` only) reproduces the scenario; a training mix such as
    ``StartDistribution(scenario=0.2, near=0.6, offset=0.2)`` covers the
    evaluation start and the states near the reference where tracking accuracy is
    decided. ``reset(options={"start": "near"})`` forces one kind for one reset.
    """

    scenario: float = 1.0
    near: float = 0.0
    offset: float = 0.0
    near_pos: float = 0.3
    near_att: float = 0.03
    near_vel: float = 0.1
    offset_pos: float = 10.0
    offset_att: float = 0.3
    time_range: float = 0.0

    KINDS = ("scenario", "near", "offset")

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            check_number(getattr(self, name), f"start.{name}")
        if self.scenario + self.near + self.offset <= 0:
            raise ValueError("start: at least one of the weights scenario, near, offset must be > 0")
        if self.offset_att >= 1.0 or self.near_att >= 1.0:
            raise ValueError("start: near_att and offset_att must be < 1 rad (the pitch limit is 1.4)")

    @property
    def probabilities(self) -> np.ndarray:
        w = np.array([self.scenario, self.near, self.offset], dtype=float)
        return w / w.sum()


def resolve_start(start: StartDistribution | dict[str, float] | None) -> StartDistribution:
    """A StartDistribution from itself, a dict of its fields, or None (the scenario's start)."""
    if start is None or isinstance(start, StartDistribution):
        return start or StartDistribution()
    if not isinstance(start, dict):
        raise TypeError(f"start must be a StartDistribution or a dict, got {type(start).__name__}")
    check_keys(start, StartDistribution.__dataclass_fields__, "start")
    return StartDistribution(**start)


def reset_start(options: dict[str, Any] | None) -> str | None:
    """The ``start`` kind of a front end's ``reset(options=...)`` (None: draw from the distribution).

    Other keys are ignored, as Gymnasium and PettingZoo clients pass their own (the API checkers do).
    """
    if options is None:
        return None
    if not isinstance(options, dict):
        raise TypeError(f"reset options must be a dict, got {type(options).__name__}")
    return options.get("start")


def task_bytes(scenario: Scenario, num_envs: int) -> int:
    """An upper estimate of a batched task's memory: per agent of every fleet, the state, errors and
    infos (~60 float64), the observation (float32), and the delay buffer of received data."""
    n = scenario.n_agents
    k = int(scenario.graph.max_degree)
    per_agent = 8 * 60 + 4 * (43 + 20 * k) + 8 * (scenario.conditions.delay_steps + 1) * 30 * max(k, 1)
    per_agent += 8 * 8 * (int(np.ceil(scenario.conditions.actuator_delay / scenario.dt)) + 2)  # the actuator delay line
    return int(num_envs) * n * per_agent + 8 * 4 * n * n


def finite_report(x: np.ndarray) -> np.ndarray:
    """What a user sees of a state that is no longer finite (it ended the episode): as in the observation,
    a NaN reads 0 and anything beyond +-OBS_BOUND reads the bound, so no NaN or inf reaches infos or state()."""
    return np.clip(np.nan_to_num(x, nan=0.0, posinf=OBS_BOUND, neginf=-OBS_BOUND), -OBS_BOUND, OBS_BOUND)


#: The longest ``error_memory`` time constant [s]: beyond it the integral forgets nothing an episode holds.
MAX_ERROR_MEMORY = 1e4


def check_error_memory(value: Any) -> float:
    """``error_memory``: the time constant [s] of each agent's leaky integral of its neighbourhood error,
    observed after the observation (and the command); 0 (the default) observes none."""
    t = check_real(value, "error_memory (the error integral's time constant, s; 0: none)", 0.0, MAX_ERROR_MEMORY)
    return float(t)


#: The options every front end takes besides the scenario and its fields (one list, one place).
TASK_OPTIONS = (
    "reward_weights",
    "pitch_limit",
    "roll_limit",
    "start_time_range",
    "start",
    "action_type",
    "accel_max",
    "env_version",
    "threads",
    "observation_type",
    "action_mode",
    "action_rate",
    "action_tau",
    "observe_action",
    "error_memory",
)

#: The default roll limit [rad] of vehicles with restoring forces: 90 degrees, on its side. A bottom-heavy
#: vehicle rights itself from anything less; past it the righting moment shrinks and then turns over.
DEFAULT_ROLL_LIMIT = float(np.pi / 2)

#: ``action_mode``: "absolute" (the action is the command), "rate" (the action changes the command by at
#: most ``action_rate`` full scales per second) or "filter" (the command follows the action through a
#: first-order low-pass filter of time constant ``action_tau``).
ACTION_MODES = ("absolute", "rate", "filter")


#: The env options that define a policy's interface (:meth:`FormationTask.interface_options`, in this order).
INTERFACE_OPTIONS = (
    "dt", "substeps", "action_type", "accel_max", "action_mode", "action_rate", "action_tau", "observe_action",
    "error_memory",
)  # fmt: skip


@dataclass(slots=True)
class StepResult:
    """Arrays of one batched step. With autoreset, ``final_obs`` [len(final_ids), N, D]
    holds the last observation of the environments ``final_ids`` that ended and
    were reset (``obs`` then holds their first observation of the new episode)."""

    obs: np.ndarray  # [B, N, D] float32
    reward: np.ndarray  # [B, N]
    terminated: np.ndarray  # [B] bool
    truncated: np.ndarray  # [B] bool
    termination_code: np.ndarray  # [B] int (TERMINATION_REASONS)
    e1: np.ndarray  # [B, N, 6]
    e1_dot: np.ndarray  # [B, N, 6]
    formation_error: np.ndarray  # [B, N, 6]
    tau: np.ndarray  # [B, N, 6] applied force/moment (after saturation)
    t: np.ndarray  # [B] time after the step
    saturated: np.ndarray | None = None  # [B, N, A] bool: the command exceeded the actuator's range
    thrust: np.ndarray | None = None  # [B, N, M] each thruster's thrust after the step (vehicles with thrusters)
    tau_achieved: np.ndarray | None = None  # [B, N, 6] the generalized force that thrust gives
    final_ids: np.ndarray | None = None
    final_obs: np.ndarray | None = None
    final_command: np.ndarray | None = None
    final_memory: np.ndarray | None = None  # [len(final_ids), N, 6] their error memories (``error_memory``)
    #: the global state (:meth:`FormationTask.states`) of ``final_ids`` when they ended, before the reset
    final_state: np.ndarray | None = None
