"""The RL layer over the simulator: observations, rewards, terminations.

One batched implementation (``FormationTask``, B environments x N agents)
serves the PettingZoo env (B = 1), the Gymnasium env (B = 1), the Gymnasium
vector env and the SB3 VecEnv. The per-agent observation holds only what the
agent could know locally (MODEL-NOTES §3): its own state and consensus errors,
the common reference acceleration, the reference itself only if pinned, and
what each graph neighbour shares.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from gymnasium.utils import seeding

from ._fields import check_keys
from .conditions import ConditionState
from .consensus import consensus_errors
from .core import FormationSim
from .scenario import Scenario, ScenarioLike, make_scenario

# --------------------------------------------------------------------------
# observation layout
# --------------------------------------------------------------------------
OWN_FIELDS: tuple[tuple[str, int], ...] = (
    ("eta", 6),  # own pose (x, y, z, phi, theta, psi), Earth frame
    ("nu", 6),  # own body velocity (u, v, w, p, q, r)
    ("e1", 6),  # own consensus error, eq. 2
    ("e1_dot", 6),  # its rate
    ("ref_acc", 6),  # eta_ddot^d, common to all agents
    ("pinning", 1),  # b_i (0 if the agent has no access to the reference)
    ("ref_pose", 6),  # eta_i^d = eta^d + c_i if pinned, else zeros
    ("ref_vel", 6),  # eta_dot^d if pinned, else zeros
)
SLOT_FIELDS: tuple[tuple[str, int], ...] = (
    ("mask", 1),  # 1 if the slot holds a neighbour
    ("weight", 1),  # a_ij
    ("rel_pose", 6),  # eta_j - eta_i
    ("vel", 6),  # eta_dot_j (Earth frame)
    ("e1", 6),  # neighbour's shared consensus error e1_j
)
OWN_DIM = sum(n for _, n in OWN_FIELDS)
#: Every observation component lies in [-OBS_BOUND, OBS_BOUND]; reaching it ends the episode (state_exploded).
OBS_BOUND = 1e6
SLOT_DIM = sum(n for _, n in SLOT_FIELDS)


def observation_dim(max_degree: int) -> int:
    return OWN_DIM + SLOT_DIM * max_degree


def split_observation(obs: np.ndarray, max_degree: int | None = None) -> dict[str, Any]:
    """Split flat observations [..., D] into named parts.

    Returns a dict with the own fields of :data:`OWN_FIELDS` (each [..., n]) and
    ``"neighbours"``: a dict of the :data:`SLOT_FIELDS`, each [..., K, n]
    (``mask`` and ``weight`` as [..., K]).
    """
    obs = np.asarray(obs)
    d = obs.shape[-1]
    if max_degree is None:
        max_degree, rem = divmod(d - OWN_DIM, SLOT_DIM)
        if rem or max_degree < 0:
            raise ValueError(f"split_observation: {d} is not a valid observation length")
    if d != observation_dim(max_degree):
        raise ValueError(
            f"split_observation: expected length {observation_dim(max_degree)} for max_degree={max_degree}, got {d}"
        )
    out: dict[str, Any] = {}
    pos = 0
    for name, n in OWN_FIELDS:
        out[name] = obs[..., pos : pos + n]
        pos += n
    slots = obs[..., OWN_DIM:].reshape(obs.shape[:-1] + (max_degree, SLOT_DIM))
    nbr: dict[str, np.ndarray] = {}
    p = 0
    for name, n in SLOT_FIELDS:
        nbr[name] = slots[..., p] if n == 1 else slots[..., p : p + n]
        p += n
    out["pinning"] = out["pinning"][..., 0]
    out["neighbours"] = nbr
    return out


TERMINATION_REASONS = {0: None, 1: "pitch_singularity", 2: "non_finite_state", 3: "state_exploded"}


@dataclass(frozen=True)
class RewardWeights:
    """r_i = -(pos |e1_pos| + att |e1_att| + vel |e1dot| + effort mean(a^2) + smooth mean(da^2)).

    ``|.|`` is the Euclidean norm; ``a`` the agent's action in [-1, 1]^6 and
    ``da`` its change since the last step. ``termination_penalty`` is subtracted
    once when the episode terminates (not on truncation); ``clip > 0`` bounds
    each per-step reward below at ``-clip``.
    """

    pos: float = 1.0
    att: float = 1.0
    vel: float = 0.1
    effort: float = 0.05
    smooth: float = 0.5
    termination_penalty: float = 100.0
    clip: float = 0.0

    def array(self) -> np.ndarray:
        return np.array([self.pos, self.att, self.vel, self.effort, self.smooth, self.termination_penalty, self.clip])


@nb.njit(cache=True, nogil=True)
def _evaluate(
    eta,
    nu,
    action,
    prev_action,
    ref_pose,
    ref_vel,
    ref_acc,
    offsets,
    nbr_idx,
    nbr_w,
    pin,
    weights,
    limits,
    env_mask,
    etadot,
    xi,
    e1,
    e1dot,
    seen_eta,
    seen_nu,
    seen_e1,
    seen_e1dot,
    recv,
    use_recv,
    obs,
    reward,
    code,
):  # noqa: ANN001, ANN202 (numba kernel; shapes documented in FormationTask)
    """Termination codes, rewards (true state) and observations (what each agent knows).

    With ideal sensing and communication ``seen_*`` are the true arrays (the
    caller passes ``e1`` and ``e1dot`` themselves, filled just above) and the
    neighbour slots read the neighbours' states directly; otherwise (``use_recv``)
    they are the agents' measurements and ``recv`` [B, N, K, 18] holds the
    received (eta_j, eta_dot_j, e1_j) per slot (see :mod:`.conditions`).
    """
    consensus_errors(eta, ref_pose, ref_vel, offsets, nbr_idx, nbr_w, pin, env_mask, etadot, xi, e1, e1dot)
    nb_, na, kmax = eta.shape[0], eta.shape[1], nbr_idx.shape[1]
    own = 43
    for b in range(nb_):
        if not env_mask[b]:
            continue
        c = 0
        for i in range(na):
            for k in range(6):
                if not (np.isfinite(eta[b, i, k]) and np.isfinite(nu[b, i, k])):
                    c = 2
            if c != 2:
                if abs(eta[b, i, 4]) > limits[0] and c == 0:
                    c = 1
                for k in range(3):
                    if abs(eta[b, i, k]) > limits[1] or abs(nu[b, i, k]) > limits[2]:
                        c = 3
                for k in range(3, 6):
                    if abs(nu[b, i, k]) > limits[2]:
                        c = 3
        for i in range(na):
            o = obs[b, i]
            if c == 2:
                o[:] = 0.0
                continue
            pinned = pin[i] > 0
            for k in range(6):
                o[k] = seen_eta[b, i, k]
                o[6 + k] = seen_nu[b, i, k]
                o[12 + k] = seen_e1[b, i, k]
                o[18 + k] = seen_e1dot[b, i, k]
                o[24 + k] = ref_acc[b, k]
                o[31 + k] = ref_pose[b, k] + offsets[i, k] if pinned else 0.0
                o[37 + k] = ref_vel[b, k] if pinned else 0.0
            o[30] = pin[i]
            for s in range(kmax):
                base = own + 20 * s
                j = nbr_idx[i, s]
                if j < 0:
                    for k in range(20):
                        o[base + k] = 0.0
                    continue
                o[base] = 1.0
                o[base + 1] = nbr_w[i, s]
                if use_recv:
                    for k in range(6):
                        o[base + 2 + k] = recv[b, i, s, k] - seen_eta[b, i, k]
                        o[base + 8 + k] = recv[b, i, s, 6 + k]
                        o[base + 14 + k] = recv[b, i, s, 12 + k]
                else:
                    for k in range(6):
                        o[base + 2 + k] = eta[b, j, k] - eta[b, i, k]
                        o[base + 8 + k] = etadot[b, j, k]
                        o[base + 14 + k] = e1[b, j, k]
            # the observation space is bounded: a value beyond it means the state exploded;
            # a NaN (e.g. from a user trajectory) is never passed on
            for k in range(o.shape[0]):
                if not abs(o[k]) <= limits[3]:
                    if o[k] != o[k]:
                        o[k] = 0.0
                        if c == 0:
                            c = 2
                    else:
                        o[k] = limits[3] if o[k] > 0 else -limits[3]
                        if c == 0:
                            c = 3
        code[b] = c
        for i in range(na):
            if c == 2:
                reward[b, i] = -weights[5]
                continue
            # reward
            ep = 0.0
            ea = 0.0
            ev = 0.0
            eu = 0.0
            edu = 0.0
            for k in range(3):
                ep += e1[b, i, k] ** 2
                ea += e1[b, i, 3 + k] ** 2
            for k in range(6):
                ev += e1dot[b, i, k] ** 2
                eu += action[b, i, k] ** 2
                edu += (action[b, i, k] - prev_action[b, i, k]) ** 2
            r = -(
                weights[0] * np.sqrt(ep)
                + weights[1] * np.sqrt(ea)
                + weights[2] * np.sqrt(ev)
                + weights[3] * eu / 6.0
                + weights[4] * edu / 6.0
            )
            if weights[6] > 0 and r < -weights[6]:
                r = -weights[6]
            if not np.isfinite(r):
                r = 0.0  # the episode ends (code 2 or 3): only the termination penalty counts
            if c != 0:
                r -= weights[5]
            reward[b, i] = r


def resolve_reward_weights(rw: RewardWeights | dict[str, float] | None) -> RewardWeights:
    """A RewardWeights from itself, a dict of its fields, or None (the defaults)."""
    if rw is None or isinstance(rw, RewardWeights):
        return rw or RewardWeights()
    if not isinstance(rw, dict):
        raise TypeError(f"reward_weights must be a RewardWeights or a dict, got {type(rw).__name__}")
    check_keys(rw, RewardWeights.__dataclass_fields__, "reward_weights")
    return RewardWeights(**rw)


@dataclass
class StepResult:
    """Arrays of one batched step. With autoreset, ``final_obs`` [len(final_ids), N, D]
    holds the last observation of the environments ``final_ids`` that ended and
    were reset (``obs`` then holds their first observation of the new episode)."""

    obs: np.ndarray  # [B, N, D] float32
    reward: np.ndarray  # [B, N]
    terminated: np.ndarray  # [B] bool
    truncated: np.ndarray  # [B] bool
    code: np.ndarray  # [B] int (TERMINATION_REASONS)
    e1: np.ndarray  # [B, N, 6]
    e1_dot: np.ndarray  # [B, N, 6]
    formation_error: np.ndarray  # [B, N, 6]
    tau: np.ndarray  # [B, N, 6] applied force/moment (after saturation)
    t: np.ndarray  # [B] time after the step
    final_ids: np.ndarray | None = None
    final_obs: np.ndarray | None = None


class FormationTask:
    """Batched formation-tracking task: ``B`` environments of ``N`` agents.

    Args:
        scenario: the task.
        num_envs: B.
        reward_weights: see :class:`RewardWeights`.
        pitch_limit: |theta| [rad] above which the episode terminates
            (the Euler-angle kinematics are singular at pi/2).
        position_limit, velocity_limit: bounds whose violation counts as an
            exploded state.
        start_time_range: episodes start at t0 ~ U(0, start_time_range) (0 = t0 = 0).
        autoreset: reset environments that ended inside :meth:`step`
            (same-step, as SB3 and Gymnasium's SAME_STEP mode expect).
    """

    def __init__(
        self,
        scenario: Scenario,
        num_envs: int = 1,
        reward_weights: RewardWeights | None = None,
        pitch_limit: float = 1.4,
        position_limit: float = 1e4,
        velocity_limit: float = 1e3,
        start_time_range: float = 0.0,
        autoreset: bool = False,
    ) -> None:
        if not 0 < pitch_limit < np.pi / 2:
            raise ValueError(f"pitch_limit must be in (0, pi/2), got {pitch_limit}")
        if start_time_range < 0:
            raise ValueError(f"start_time_range must be >= 0, got {start_time_range}")
        self.scenario = scenario
        self.sim = FormationSim(scenario, num_envs)
        self.num_envs = B = self.sim.num_envs
        self.n_agents = N = scenario.n_agents
        self.reward_weights = reward_weights or RewardWeights()
        self._weights = self.reward_weights.array()
        self._limits = np.array([pitch_limit, position_limit, velocity_limit, OBS_BOUND])
        self.start_time_range = float(start_time_range)
        self.autoreset = autoreset
        self.max_degree = max(scenario.graph.max_degree, 1)
        self.obs_dim = observation_dim(self.max_degree)
        self._nbr_idx, self._nbr_w = scenario.graph.neighbour_table()
        self._pin = np.ascontiguousarray(scenario.graph.pinning, dtype=float)
        self._offsets = np.ascontiguousarray(scenario.formation.offsets)
        self.tau_max = float(scenario.tau_max)
        self.max_steps = scenario.max_steps
        self.steps = np.zeros(B, dtype=np.int64)
        self.prev_action = np.zeros((B, N, 6))
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(B)]
        self._all = np.ones(B, dtype=bool)
        self.obs = np.zeros((B, N, self.obs_dim), dtype=np.float32)
        self.conditions = ConditionState(scenario.conditions, self.sim, self._nbr_idx, self._nbr_w)
        self._imperfect_obs = scenario.conditions.affects_observations
        self._no_recv = np.zeros((1, 1, 1, 18))

    @classmethod
    def build(
        cls,
        scenario: ScenarioLike,
        num_envs: int,
        reward_weights: RewardWeights | dict[str, float] | None,
        pitch_limit: float,
        start_time_range: float,
        autoreset: bool,
        **scenario_fields: Any,
    ) -> FormationTask:
        """The one constructor behind every env class: resolve the scenario (preset name, file,
        dict or Scenario, plus field overrides) and the reward weights, then build the task."""
        return cls(
            make_scenario(scenario, **scenario_fields),
            num_envs=num_envs,
            reward_weights=resolve_reward_weights(reward_weights),
            pitch_limit=pitch_limit,
            start_time_range=start_time_range,
            autoreset=autoreset,
        )

    # ------------------------------------------------------------------
    def _initial_state(self, b: int) -> tuple[np.ndarray, np.ndarray, float]:
        sc = self.scenario
        rng = self.rngs[b]
        eta = np.array(sc.initial_eta, dtype=float)
        if sc.init_pos_noise > 0:
            eta[:, :3] += rng.uniform(-sc.init_pos_noise, sc.init_pos_noise, (self.n_agents, 3))
        if sc.init_att_noise > 0:
            eta[:, 3:] += rng.uniform(-sc.init_att_noise, sc.init_att_noise, (self.n_agents, 3))
            eta[:, 4] = np.clip(eta[:, 4], -0.5 * self._limits[0], 0.5 * self._limits[0])
        t0 = rng.uniform(0.0, self.start_time_range) if self.start_time_range > 0 else 0.0
        return eta, np.array(sc.initial_nu, dtype=float), t0

    def reset(
        self, seeds: list[int | None] | None = None, env_ids: np.ndarray | None = None, _in_place: bool = False
    ) -> np.ndarray:
        """Reset the given environments (all by default); ``seeds[k]`` reseeds env ``env_ids[k]``.

        ``_in_place`` (internal, autoreset) writes the new first observations into
        the current observation array, which the caller has not handed out yet.
        """
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64)
        if seeds is not None:
            if len(seeds) != len(ids):
                raise ValueError(f"reset: {len(seeds)} seeds for {len(ids)} environments")
            for b, s in zip(ids, seeds, strict=False):
                if s is not None:
                    self.rngs[b] = seeding.np_random(int(s))[0]
        for b in ids:
            eta, nu, t0 = self._initial_state(int(b))
            self.sim.set_state(int(b), eta, nu, t0)
            self.conditions.reset(int(b), self.rngs[b])
        self.steps[ids] = 0
        self.prev_action[ids] = 0.0
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[ids] = True
        res = self._evaluate(self.prev_action, mask, in_place=_in_place)
        return res.obs

    def _evaluate(self, action: np.ndarray, mask: np.ndarray, in_place: bool = False) -> StepResult:
        B, N = self.num_envs, self.n_agents
        ref_pose, ref_vel, ref_acc = self.sim.reference()
        xi = np.empty((B, N, 6))
        e1 = np.empty((B, N, 6))
        e1dot = np.empty((B, N, 6))
        reward = np.zeros((B, N))
        code = np.zeros(B, dtype=np.int64)
        # never write into an array already handed out: fresh for a full step, a copy for a partial reset
        if in_place:
            obs = self.obs
        else:
            obs = np.empty_like(self.obs) if mask.all() else self.obs.copy()
        if self._imperfect_obs:
            seen = self.conditions.observe(self.steps, ref_pose, ref_vel, self._offsets, self._pin, mask, self.rngs)
        else:
            seen = (self.sim.eta, self.sim.nu, e1, e1dot, self._no_recv)
        _evaluate(
            self.sim.eta,
            self.sim.nu,
            action,
            self.prev_action,
            ref_pose,
            ref_vel,
            ref_acc,
            self._offsets,
            self._nbr_idx,
            self._nbr_w,
            self._pin,
            self._weights,
            self._limits,
            mask,
            self.sim.etadot,
            xi,
            e1,
            e1dot,
            *seen,
            self._imperfect_obs,
            obs,
            reward,
            code,
        )
        self.obs = obs
        return StepResult(
            obs=obs,
            reward=reward,
            terminated=code != 0,
            truncated=np.zeros(B, dtype=bool),
            code=code,
            e1=e1,
            e1_dot=e1dot,
            formation_error=xi,
            tau=np.zeros((B, N, 6)),
            t=self.sim.t.copy(),
        )

    def step(self, action: np.ndarray) -> StepResult:
        """Apply ``action`` [B, N, 6] in [-1, 1] (clipped) as tau = tau_max * action."""
        a = np.asarray(action, dtype=float)
        if a.shape != (self.num_envs, self.n_agents, 6):
            raise ValueError(
                f"action must have shape {(self.num_envs, self.n_agents, 6)} (envs, agents, 6), got {a.shape}"
            )
        if not np.isfinite(a).all():
            bad = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(f"action contains a non-finite value at (env, agent, dof) = {tuple(bad.tolist())}")
        a = np.clip(a, -1.0, 1.0)
        tau = self.conditions.before_step(a * self.tau_max, self.rngs)
        self.sim.step(tau)
        self.steps += 1
        res = self._evaluate(a, self._all)
        res.tau = tau
        self.prev_action = a
        res.truncated = (self.steps >= self.max_steps) & ~res.terminated
        if self.autoreset:
            done = np.flatnonzero(res.terminated | res.truncated)
            if len(done):
                res.final_ids = done
                res.final_obs = res.obs[done]  # a copy (fancy indexing)
                self.reset(env_ids=done, _in_place=True)
                res.obs = self.obs
        return res

    def state(self, b: int = 0) -> np.ndarray:
        """Global state of env ``b``: per agent [eta (6), nu (6)], then t and the reference (pose, vel, acc)."""
        ref = [r[b] for r in self.sim.reference()]
        return np.concatenate(
            [np.concatenate([self.sim.eta[b], self.sim.nu[b]], axis=1).reshape(-1), [self.sim.t[b]], *ref]
        ).astype(np.float32)

    @property
    def state_dim(self) -> int:
        return self.n_agents * 12 + 1 + 18
