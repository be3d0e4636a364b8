"""The task's compiled kernel: terminations, observations and rewards of a batched step.

Everything the kernel reads by position is named here once:

* the observation layout, derived from the field tables :data:`OWN_FIELDS` and
  :data:`SLOT_FIELDS` (the kernel's offsets, :func:`split_observation` and the
  documentation tables all come from them; a test compares the docs);
* the termination codes (:data:`TERMINATION_REASONS`);
* the limits and the reward weights, packed in the order of :data:`LIMIT_NAMES`
  and :data:`WEIGHT_NAMES`.

The kernel is split into inlined parts (termination scan, one agent's
observation, one agent's reward) as :mod:`.dynamics` splits the physics; numba
inlines them, so the split costs nothing at run time.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from .._fields import short
from ..physics.allocation import allocate
from ..physics.dynamics import _deriv, _rows, rk4_step, rk4_step_thrusters
from ..scenarios.consensus import consensus_errors
from ..scenarios.trajectory import _reference_kernel

_inline = numba.njit(cache=True, nogil=True, inline="always")

# --------------------------------------------------------------------------
# observation layout: (name, size, meaning) per field, in order
# --------------------------------------------------------------------------
OWN_FIELDS: tuple[tuple[str, int, str], ...] = (
    ("eta", 6, "own pose (x, y, z [m], phi, theta, psi [rad]), Earth frame"),
    ("nu", 6, "own body velocity (u, v, w [m/s], p, q, r [rad/s])"),
    ("e1", 6, "own consensus error e1_i (paper eq. 2)"),
    ("e1_dot", 6, "its rate"),
    ("ref_acc", 6, "reference acceleration eta_ddot^d (common to all)"),
    ("pinning", 1, "b_i"),
    ("ref_pose", 6, "own reference eta^d + c_i if pinned, else 0"),
    ("ref_vel", 6, "eta_dot^d if pinned, else 0"),
)
SLOT_FIELDS: tuple[tuple[str, int, str], ...] = (
    ("mask", 1, "1 if neighbour slot k is used"),
    ("weight", 1, "a_ij"),
    ("rel_pose", 6, "eta_j - eta_i"),
    ("eta_dot", 6, "neighbour's Earth-frame pose rate eta_dot_j"),
    ("e1", 6, "neighbour's shared consensus error e1_j"),
)


def _offsets(fields: tuple[tuple[str, int, str], ...]) -> dict[str, int]:
    out, pos = {}, 0
    for name, n, _ in fields:
        out[name] = pos
        pos += n
    return out


OWN_OFFSET = _offsets(OWN_FIELDS)
SLOT_OFFSET = _offsets(SLOT_FIELDS)
OWN_DIM = sum(n for _, n, _ in OWN_FIELDS)
SLOT_DIM = sum(n for _, n, _ in SLOT_FIELDS)
#: Every observation component lies in [-OBS_BOUND, OBS_BOUND]; reaching it ends the episode (state_exploded).
OBS_BOUND = 1e6

# the kernel's offsets (module-level ints: numba compiles them in as constants)
O_ETA, O_NU, O_E1, O_E1_DOT = OWN_OFFSET["eta"], OWN_OFFSET["nu"], OWN_OFFSET["e1"], OWN_OFFSET["e1_dot"]
O_REF_ACC, O_PINNING = OWN_OFFSET["ref_acc"], OWN_OFFSET["pinning"]
O_REF_POSE, O_REF_VEL = OWN_OFFSET["ref_pose"], OWN_OFFSET["ref_vel"]
S_MASK, S_WEIGHT, S_REL_POSE = SLOT_OFFSET["mask"], SLOT_OFFSET["weight"], SLOT_OFFSET["rel_pose"]
S_ETA_DOT, S_E1 = SLOT_OFFSET["eta_dot"], SLOT_OFFSET["e1"]


def observation_dim(max_degree: int) -> int:
    return OWN_DIM + SLOT_DIM * max_degree


def observation_table(rst: bool = False) -> list[str]:
    """The documentation table's rows (markdown), from the field tables; ``rst`` quotes names with double backticks."""
    q = "``" if rst else "`"
    rows = []
    for name, n, meaning in OWN_FIELDS:
        o = OWN_OFFSET[name]
        idx = f"{o}" if n == 1 else f"{o}:{o + n}"
        rows.append(f"| {idx} | {q}{name}{q} | {meaning} |")
    for name, n, meaning in SLOT_FIELDS:
        o = OWN_DIM + SLOT_OFFSET[name]
        idx = f"{o}+{SLOT_DIM}k" if n == 1 else f"{o}+{SLOT_DIM}k : {o + n}+{SLOT_DIM}k"
        rows.append(f"| {idx} | {q}{name}{q} | {meaning} |")
    return rows


def observation_slots(d: int) -> int:
    """K, the neighbour slots of an observation of length ``d`` = 43 + 20 K (refused if none fits)."""
    k, rem = divmod(d - OWN_DIM, SLOT_DIM)
    if rem or k < 0:
        raise ValueError(f"split_observation: {d} is not a valid observation length")
    return k


def split_observation(obs: np.ndarray, max_degree: int | None = None) -> dict[str, Any]:
    """Split flat observations [..., D] into named parts.

    Returns a dict with the own fields of :data:`OWN_FIELDS` (each [..., n];
    ``pinning`` as [...]) and ``"neighbours"``: a dict of the
    :data:`SLOT_FIELDS`, each [..., K, n] (``mask`` and ``weight`` as [..., K]).
    """
    obs = np.asarray(obs)
    d = obs.shape[-1]
    if max_degree is None:
        max_degree = observation_slots(d)
    if d != observation_dim(max_degree):
        raise ValueError(
            f"split_observation: expected length {observation_dim(max_degree)} for max_degree={max_degree}, got {d}"
        )
    out: dict[str, Any] = {}
    for name, n, _ in OWN_FIELDS:
        o = OWN_OFFSET[name]
        out[name] = obs[..., o] if n == 1 else obs[..., o : o + n]
    slots = obs[..., OWN_DIM:].reshape(obs.shape[:-1] + (max_degree, SLOT_DIM))
    out["neighbours"] = {
        name: slots[..., SLOT_OFFSET[name]] if n == 1 else slots[..., SLOT_OFFSET[name] : SLOT_OFFSET[name] + n]
        for name, n, _ in SLOT_FIELDS
    }
    return out


# --------------------------------------------------------------------------
# termination codes, limits, reward weights
# --------------------------------------------------------------------------
RUNNING, PITCH_SINGULARITY, NON_FINITE_STATE, STATE_EXPLODED, ROLL_LIMIT = 0, 1, 2, 3, 4
TERMINATION_REASONS = {
    RUNNING: None,
    PITCH_SINGULARITY: "pitch_singularity",
    NON_FINITE_STATE: "non_finite_state",
    STATE_EXPLODED: "state_exploded",
    ROLL_LIMIT: "roll_limit",  # a vehicle rolled past roll_limit (wrapped |phi|): it is on its side or over
}


def termination_reason(code: int) -> str | None:
    """The name of an info's ``termination_code`` (None for 0: still running)."""
    if code not in TERMINATION_REASONS:
        raise ValueError(f"termination_code must be one of {sorted(TERMINATION_REASONS)}, got {short(code)}")
    return TERMINATION_REASONS[code]


#: Order of the packed limits array. One bound per observation component follows them, from index
#: ``L_HIGH``: a value beyond its bound reads the bound and ends the episode (state_exploded);
#: ``wrap_angles`` (1 in version 3) writes every angle and angle difference into (-pi, pi].
LIMIT_NAMES = ("pitch_limit", "position_limit", "velocity_limit", "wrap_angles", "roll_limit")
L_PITCH, L_POSITION, L_VELOCITY, L_WRAP, L_ROLL = range(len(LIMIT_NAMES))
L_HIGH = len(LIMIT_NAMES)

#: Order of the packed reward weights (``RewardWeights.array``).
WEIGHT_NAMES = (
    "pos", "att", "vel", "effort", "smooth", "termination_penalty", "clip", "form_pos", "form_att",
    "track_pos", "track_att", "track_vel", "alive", "track_consensus",
)  # fmt: skip
(
    W_POS, W_ATT, W_VEL, W_EFFORT, W_SMOOTH, W_PENALTY, W_CLIP, W_FORM_POS, W_FORM_ATT,
    W_TRACK_POS, W_TRACK_ATT, W_TRACK_VEL, W_ALIVE, W_TRACK_CONS,
) = range(len(WEIGHT_NAMES))  # fmt: skip

#: Length scales of the tracking kernels exp(-|x| / sigma) of the version-2 reward (docs/reward.md):
#: half-decade steps, so that the mean of the kernels falls roughly linearly in log |x| over the whole
#: range and every distance from a centimetre to a hundred metres has a slope.
TRACK_POS_SCALES = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)  # m, formation position error
TRACK_ATT_SCALES = (0.01, 0.03, 0.1, 0.3, 1.0)  # rad, formation attitude error
TRACK_VEL_SCALES = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0)  # m/s, the approach-velocity error (below)
#: Time constant [s] of the approach the velocity kernel rewards: its argument is the sliding variable
#: |xi_dot + xi / tau| (Earth frame, positions), zero when the vehicle closes on its slot as exp(-t / tau).
#: A plain velocity match (xi_dot alone) would pay a vehicle far behind its slot for *not* catching up.
TRACK_VEL_TAU = 1.0


# --------------------------------------------------------------------------
# the parts
# --------------------------------------------------------------------------
@_inline
def _termination(eta_b: np.ndarray, nu_b: np.ndarray, ref_b: np.ndarray, limits: np.ndarray) -> int:
    """The fleet's termination code from its true state (non-finite beats exploded beats pitch beats roll).
    Roll is compared wrapped to (-pi, pi] (the state's roll angle is not wrapped); a limit of pi never ends one.

    Positions count from the reference centre ``ref_b`` (a survey far from the origin is fine)."""
    code = RUNNING
    for i in range(eta_b.shape[0]):
        for k in range(6):
            if not (np.isfinite(eta_b[i, k]) and np.isfinite(nu_b[i, k])):
                return NON_FINITE_STATE
        if abs(eta_b[i, 4]) > limits[L_PITCH] and code in (RUNNING, ROLL_LIMIT):
            code = PITCH_SINGULARITY
        # wrapped |phi| > limit <=> cos(phi) < cos(limit) (one cosine; a limit of pi, the default for neutral
        # vehicles, skips even that)
        if code == RUNNING and limits[L_ROLL] < np.pi and np.cos(eta_b[i, 3]) < np.cos(limits[L_ROLL]):
            code = ROLL_LIMIT
        for k in range(3):
            if abs(eta_b[i, k] - ref_b[k]) > limits[L_POSITION] or abs(nu_b[i, k]) > limits[L_VELOCITY]:
                code = STATE_EXPLODED
        for k in range(3, 6):
            if abs(nu_b[i, k]) > limits[L_VELOCITY]:
                code = STATE_EXPLODED
    return code


@_inline
def _wrap(x):  # noqa: ANN001, ANN202
    """An angle into (-pi, pi], as :func:`auv_formation_env.metrics.wrap_angle`."""
    return x - 2.0 * np.pi * np.ceil((x - np.pi) / (2.0 * np.pi))


@_inline
def _observe_agent(o, b, i, state, errors, refs, graph, seen, use_recv, limits, code):  # noqa: ANN001, ANN202
    """Write agent i's observation into ``o``; return the fleet's code, raised if a value is out of bounds.

    With ``limits[L_WRAP]`` the angles (roll and yaw, the attitude errors, the reference attitude, the
    neighbours' relative attitude and attitude errors) are wrapped into (-pi, pi]. A value beyond its
    bound ``limits[L_HIGH + k]`` is clipped to it (the state exploded); a NaN is never passed on
    (written as 0: the state is not finite). The tuples are those of :func:`evaluate`.
    """
    eta, _, eta_dot = state
    e1 = errors[1]
    ref_pose, ref_vel, ref_acc = refs
    offsets, nbr_idx, nbr_w, pinning = graph
    seen_eta, seen_nu, seen_e1, seen_e1_dot, recv = seen
    pinned = pinning[i] > 0
    for k in range(6):
        o[O_ETA + k] = seen_eta[b, i, k]
        o[O_NU + k] = seen_nu[b, i, k]
        o[O_E1 + k] = seen_e1[b, i, k]
        o[O_E1_DOT + k] = seen_e1_dot[b, i, k]
        o[O_REF_ACC + k] = ref_acc[b, k]
        o[O_REF_POSE + k] = ref_pose[b, k] + offsets[i, k] if pinned else 0.0
        o[O_REF_VEL + k] = ref_vel[b, k] if pinned else 0.0
    o[O_PINNING] = pinning[i]
    for s in range(nbr_idx.shape[1]):
        base = OWN_DIM + SLOT_DIM * s
        j = nbr_idx[i, s]
        if j < 0:
            for k in range(SLOT_DIM):
                o[base + k] = 0.0
            continue
        o[base + S_MASK] = 1.0
        o[base + S_WEIGHT] = nbr_w[i, s]
        for k in range(6):
            if use_recv:  # what arrived (delayed, possibly lost) minus the own measurement
                o[base + S_REL_POSE + k] = recv[b, i, s, k] - seen_eta[b, i, k]
                o[base + S_ETA_DOT + k] = recv[b, i, s, 6 + k]
                o[base + S_E1 + k] = recv[b, i, s, 12 + k]
            else:
                o[base + S_REL_POSE + k] = eta[b, j, k] - eta[b, i, k]
                o[base + S_ETA_DOT + k] = eta_dot[b, j, k]
                o[base + S_E1 + k] = e1[b, j, k]
    if limits[L_WRAP] > 0:
        o[O_ETA + 3] = _wrap(o[O_ETA + 3])
        o[O_ETA + 5] = _wrap(o[O_ETA + 5])
        for k in range(3, 6):
            o[O_E1 + k] = _wrap(o[O_E1 + k])
            o[O_REF_POSE + k] = _wrap(o[O_REF_POSE + k])
            for s in range(nbr_idx.shape[1]):
                o[OWN_DIM + SLOT_DIM * s + S_REL_POSE + k] = _wrap(o[OWN_DIM + SLOT_DIM * s + S_REL_POSE + k])
                o[OWN_DIM + SLOT_DIM * s + S_E1 + k] = _wrap(o[OWN_DIM + SLOT_DIM * s + S_E1 + k])
    for k in range(o.shape[0]):
        bound = limits[L_HIGH + k]
        if not abs(o[k]) <= bound:
            if o[k] != o[k]:
                o[k] = 0.0
                if code == RUNNING:
                    code = NON_FINITE_STATE
            else:
                o[k] = bound if o[k] > 0 else -bound
                if code == RUNNING:
                    code = STATE_EXPLODED
    return code


def _decade_chains(scales: tuple[float, ...]) -> tuple[tuple[float, int], ...]:
    """``scales`` as chains of factors of 10, each (largest sigma, length): exp(-x / (sigma / 10)) is
    exp(-x / sigma) ** 10, so a chain costs one exp and a few multiplications (the reward kernels ran at
    every step for every agent, and their exps were half the batched step's evaluation)."""
    left, chains = sorted(scales, reverse=True), []
    while left:
        top, n = left.pop(0), 1
        while any(math.isclose(top / 10**n, s, rel_tol=1e-12) for s in left):
            left = [s for s in left if not math.isclose(top / 10**n, s, rel_tol=1e-12)]
            n += 1
        chains.append((top, n))
    return tuple(chains)


_POS_CHAINS = _decade_chains(TRACK_POS_SCALES)
_ATT_CHAINS = _decade_chains(TRACK_ATT_SCALES)
_VEL_CHAINS = _decade_chains(TRACK_VEL_SCALES)
#: the tracking kernels in the reward's order (position, attitude, velocity, consensus): weight slot,
#: chains and number of scales
_TRACK_WEIGHTS = (W_TRACK_POS, W_TRACK_ATT, W_TRACK_VEL, W_TRACK_CONS)
_TRACK_CHAINS = (_POS_CHAINS, _ATT_CHAINS, _VEL_CHAINS, _POS_CHAINS)
_TRACK_COUNTS = (len(TRACK_POS_SCALES), len(TRACK_ATT_SCALES), len(TRACK_VEL_SCALES), len(TRACK_POS_SCALES))


@_inline
def _kernel_mean(x: float, chains: tuple[tuple[float, int], ...], count: int) -> float:
    """Mean over the ``count`` scales of ``chains`` (:func:`_decade_chains`) of exp(-x / sigma): 1 at
    x = 0, smoothly to 0 far beyond the largest scale. Each chain: one exp, then its tenth powers (an
    exact identity; rounding of a few ulps); a term below 1e-30 ends its chain (the next would be below
    1e-300, and products in the subnormal range are slow)."""
    acc = 0.0
    for top, n in chains:
        e = np.exp(-x / top)
        acc += e
        for _ in range(n - 1):
            if e < 1e-30:
                break
            e2 = e * e
            e4 = e2 * e2
            e = e4 * e4 * e2
            acc += e
    return acc / count


@_inline
def _agent_reward(b, i, errors, eta_dot, ref_vel, action, prev_action, weights, code):  # noqa: ANN001, ANN202
    """Agent i's reward (true state): tracking kernels (version 2) and weighted error norms (versions 0, 1),
    action terms, clipped, minus the penalty."""
    formation_error, e1, e1_dot = errors
    ep = 0.0
    ea = 0.0
    ev = 0.0
    eu = 0.0
    edu = 0.0
    fp = 0.0
    fa = 0.0
    for k in range(3):
        ep += e1[b, i, k] ** 2
        ea += e1[b, i, 3 + k] ** 2
        fp += formation_error[b, i, k] ** 2
        fa += formation_error[b, i, 3 + k] ** 2
    for k in range(6):
        ev += e1_dot[b, i, k] ** 2
        eu += action[b, i, k] ** 2
        edu += (action[b, i, k] - prev_action[b, i, k]) ** 2
    r = -(
        weights[W_POS] * np.sqrt(ep)
        + weights[W_ATT] * np.sqrt(ea)
        + weights[W_VEL] * np.sqrt(ev)
        + weights[W_EFFORT] * eu / 6.0
        + weights[W_SMOOTH] * edu / 6.0
    )
    # the formation terms only where weighted (0 * inf would turn an exploded step's reward to NaN)
    if weights[W_FORM_POS] > 0:
        r -= weights[W_FORM_POS] * np.sqrt(fp)
    if weights[W_FORM_ATT] > 0:
        r -= weights[W_FORM_ATT] * np.sqrt(fa)
    if weights[W_CLIP] > 0 and r < -weights[W_CLIP]:
        r = -weights[W_CLIP]
    # version 2: positive tracking kernels plus a constant for being alive (only where weighted, so the
    # older versions' arithmetic is untouched); a non-finite error gives exp(-inf) = 0 or NaN, caught below
    if (
        weights[W_TRACK_POS] > 0 or weights[W_TRACK_ATT] > 0 or weights[W_TRACK_VEL] > 0 or weights[W_ALIVE] > 0
        or weights[W_TRACK_CONS] > 0
    ):  # fmt: skip
        ev_track = 0.0
        for k in range(3):
            ev_track += (eta_dot[b, i, k] - ref_vel[b, k] + formation_error[b, i, k] / TRACK_VEL_TAU) ** 2
        # summed in a fixed order (position, attitude, velocity, consensus); a kernel whose weight is 0 is
        # skipped (it would add exactly 0.0). One loop, so one inlined copy of the kernel mean.
        track = 0.0
        for q in range(4):
            w = weights[_TRACK_WEIGHTS[q]]
            if w > 0:
                sq = fp if q == 0 else (fa if q == 1 else (ev_track if q == 2 else ep))
                track += w * _kernel_mean(np.sqrt(sq), _TRACK_CHAINS[q], _TRACK_COUNTS[q])
        r += track + weights[W_ALIVE]
    if not np.isfinite(r):
        r = 0.0  # the episode ends (non-finite or exploded): only the termination penalty counts
    if code != RUNNING:
        r -= weights[W_PENALTY]
    return r


@numba.njit(cache=True, nogil=True)
def evaluate(state, actions, refs, graph, weights, limits, env_mask, errors, seen, use_recv, out):  # noqa: ANN001, ANN202
    """Termination codes, observations (what each agent knows) and rewards (true state) of the envs in ``env_mask``.

    Arguments are grouped in tuples of arrays (shapes in :class:`~.task.FormationTask`):

    * ``state = (eta, nu, eta_dot)`` [B, N, 6] each, the true state;
    * ``actions = (action, prev_action)`` [B, N, 6];
    * ``refs = (ref_pose, ref_vel, ref_acc)`` [B, 6], the formation centre's reference;
    * ``graph = (offsets [N, 6], nbr_idx [N, K], nbr_w [N, K], pinning [N])``;
    * ``errors = (formation_error, e1, e1_dot)`` [B, N, 6], outputs of the consensus step here;
    * ``seen = (seen_eta, seen_nu, seen_e1, seen_e1_dot, recv)``: what each agent knows of itself
      and, with ``use_recv``, the received (eta_j, eta_dot_j, e1_j) per slot [B, N, K, 18]
      (:mod:`.conditions`). With ideal sensing and communication the caller passes the true arrays
      (``e1`` and ``e1_dot`` of ``errors`` themselves) and the slots read the neighbours directly;
    * ``out = (obs [B, N, D] float32, reward [B, N], termination_code [B])``, written.
    """
    eta, nu, eta_dot = state
    action, prev_action = actions
    ref_pose, ref_vel, _ = refs
    offsets, nbr_idx, nbr_w, pinning = graph
    formation_error, e1, e1_dot = errors
    obs, reward, termination_code = out
    consensus_errors(
        eta, ref_pose, ref_vel, offsets, nbr_idx, nbr_w, pinning, env_mask, eta_dot, formation_error, e1, e1_dot,
        seen[4], False,
    )  # fmt: skip
    for b in range(eta.shape[0]):
        if not env_mask[b]:
            continue
        code = _termination(eta[b], nu[b], ref_pose[b], limits)
        for i in range(eta.shape[1]):
            if code == NON_FINITE_STATE:
                obs[b, i, :] = 0.0
                continue
            code = _observe_agent(obs[b, i], b, i, state, errors, refs, graph, seen, use_recv, limits, code)
        termination_code[b] = code
        for i in range(eta.shape[1]):
            if code == NON_FINITE_STATE:
                reward[b, i] = -weights[W_PENALTY]
            else:
                reward[b, i] = _agent_reward(b, i, errors, eta_dot, ref_vel, action, prev_action, weights, code)


@numba.njit(cache=True, nogil=True, parallel=True)
def evaluate_threaded(state, actions, refs, graph, weights, limits, env_mask, errors, seen, use_recv, out, chunks):  # noqa: ANN001, ANN202
    """:func:`evaluate` on ``chunks`` contiguous ranges of fleets, run on numba's threads.

    Each range is one call of the serial kernel on views (fleet b's work reads only fleet b's rows),
    so the result is bit-identical for any number of threads or chunks. The received-data buffer is
    sliced only when it is used (otherwise it is a placeholder of one row).
    """
    nb_ = state[0].shape[0]
    for c in numba.prange(chunks):
        lo, hi = c * nb_ // chunks, (c + 1) * nb_ // chunks
        recv = seen[4][lo:hi] if use_recv else seen[4]
        evaluate(
            (state[0][lo:hi], state[1][lo:hi], state[2][lo:hi]),
            (actions[0][lo:hi], actions[1][lo:hi]),
            (refs[0][lo:hi], refs[1][lo:hi], refs[2][lo:hi]),
            graph,
            weights,
            limits,
            env_mask[lo:hi],
            (errors[0][lo:hi], errors[1][lo:hi], errors[2][lo:hi]),
            (seen[0][lo:hi], seen[1][lo:hi], seen[2][lo:hi], seen[3][lo:hi], recv),
            use_recv,
            (out[0][lo:hi], out[1][lo:hi], out[2][lo:hi]),
        )


@_inline
def _force_command(action, drive):  # noqa: ANN001, ANN202
    """The force level of a fused step: clip the action, tau = c tau_max [B, N, 6], and mark where it
    saturated (``drive`` as in :func:`step_ideal`)."""
    clipped, tau, saturated, tau_max = drive[0], drive[1], drive[2], drive[6]
    for b in range(action.shape[0]):
        for i in range(action.shape[1]):
            for k in range(6):
                c = min(max(action[b, i, k], -1.0), 1.0)
                clipped[b, i, k] = c
                tau[b, i, k] = c * tau_max
                saturated[b, i, k] = abs(c) >= 1.0


@_inline
def _accel_command(action, drive, nominal):  # noqa: ANN001, ANN202
    """The acceleration level of a fused step: clip the action and turn it into tau [B, N, 6] by the
    nominal inverse dynamics at the measured state, clipped at tau_max (as ``_force``), marking where
    it saturated. ``nominal = (mass [N, 6], packed [N, P])``, the controllers' model."""
    clipped, tau, saturated, meas_eta, meas_nu, tau_max, accel_max = (
        drive[0], drive[1], drive[2], drive[4], drive[5], drive[6], drive[7]
    )  # fmt: skip
    nominal_mass, nominal_packed = nominal
    x = np.empty(12)
    zero = np.zeros(6)
    dx = np.empty(12)
    for b in range(action.shape[0]):
        for i in range(action.shape[1]):
            for k in range(6):  # the nominal model's free acceleration at the measured state
                x[k] = meas_eta[b, i, k]
                x[6 + k] = meas_nu[b, i, k]
            _deriv(x, zero, nominal_packed[i], dx)
            for k in range(6):
                a = action[b, i, k]
                c = min(max(a, -1.0), 1.0)
                clipped[b, i, k] = c
                f = nominal_mass[i, k] * (c * accel_max[k] - dx[6 + k])
                saturated[b, i, k] = abs(f) > tau_max or abs(a) > 1.0
                tau[b, i, k] = min(max(f, -tau_max), tau_max)


@_inline
def _observe_after_step(level, effort, drive, sim, dt, reference, graph, weights, limits, env_mask, errors, out):  # noqa: ANN001, ANN202
    """The rest of a fused step after the physics: the clock, the reference at the new time, the
    evaluation (rewards with ``effort`` [B, N, 6] as the action) and, at the acceleration level, what each
    vehicle measured (the true state: ideal sensing)."""
    prev_action, meas_eta, meas_nu = drive[3], drive[4], drive[5]
    eta, nu, eta_dot, t = sim
    code, packed, refs = reference
    for b in range(t.shape[0]):
        t[b] += dt
    _reference_kernel(code, packed, t, refs)
    # use_recv is False here, as a runtime value: the literal False would type a second specialisation of
    # evaluate (Literal[bool]) beside the one the Python callers use, 4 s more of first-use compilation
    no_recv = level < 0
    evaluate(
        (eta, nu, eta_dot), (effort, prev_action), (refs[0], refs[1], refs[2]), graph, weights, limits, env_mask,
        errors, (eta, nu, errors[1], errors[2], np.zeros((1, 1, 1, 18))), no_recv, out,
    )  # fmt: skip
    if level == 1:
        for b in range(eta.shape[0]):
            for i in range(eta.shape[1]):
                for k in range(6):
                    meas_eta[b, i, k] = eta[b, i, k]
                    meas_nu[b, i, k] = nu[b, i, k]


@numba.njit(cache=True, nogil=True)
def step_ideal(level, action, drive, nominal, sim, plant, reference, graph, weights, limits, env_mask, errors, out):  # noqa: ANN001, ANN202, E501
    """One control step of every env in one compiled call, under ideal conditions (nothing happens
    between the action and the physics, and every agent observes the true state): the task's
    ``_step`` composed of the same kernels in the same order, so bit-identical to it, without the
    Python between them (for one env, that glue cost more than the arithmetic).

    * ``level``: 0 force, 1 acceleration; ``action`` [B, N, 6] finite (checked by the caller);
    * ``drive = (clipped, tau, saturated, prev_action, meas_eta, meas_nu, tau_max, accel_max)``: the
      first three written;
    * ``nominal``: None at the force level, ``(mass [N, 6], packed [N, P])`` of the controllers' model
      at the acceleration level. Its type selects the level's code: numba prunes the ``is None``
      branch before inlining, so the force level's kernel holds no copy of the nominal dynamics;
    * ``sim = (eta, nu, eta_dot, t)``, advanced; ``plant = (params, dist, d_extra, current, dt, substeps)``;
    * ``reference = (code, packed, refs [3, B, 6])``, refs written at the new time;
    * the rest as :func:`evaluate`, which this calls (``errors`` and ``out`` written).

    Fleets without restoring forces or thrusters only (the paper's RK4 kernel; the others take
    :func:`step_ideal_thrusters` or the general path, so their kernels are compiled only where used).
    """
    eta, nu, eta_dot, t = sim
    params, dist, d_extra, current, dt, substeps = plant
    if nominal is None:
        _force_command(action, drive)
    else:
        _accel_command(action, drive, nominal)
    rk4_step(eta, nu, eta_dot, t, drive[1], params, dist, d_extra, current, dt, substeps)
    _observe_after_step(level, drive[0], drive, sim, dt, reference, graph, weights, limits, env_mask, errors, out)


@numba.njit(cache=True, nogil=True, parallel=True)
def step_ideal_threaded(
    level, action, drive, nominal, sim, plant, reference, graph, weights, limits, env_mask, errors, out, chunks
):  # noqa: ANN001, ANN202, E501
    """:func:`step_ideal` on ``chunks`` contiguous ranges of fleets, run on numba's threads: each range
    is one call of the serial fused step on views (fleet b's work reads and writes only fleet b's rows),
    so the result is bit-identical for any number of threads or chunks (as :func:`evaluate_threaded`)."""
    nb_ = action.shape[0]
    for c in numba.prange(chunks):
        lo, hi = c * nb_ // chunks, (c + 1) * nb_ // chunks
        step_ideal(
            level,
            action[lo:hi],
            (drive[0][lo:hi], drive[1][lo:hi], drive[2][lo:hi], drive[3][lo:hi], drive[4][lo:hi], drive[5][lo:hi],
             drive[6], drive[7]),
            nominal,
            (sim[0][lo:hi], sim[1][lo:hi], sim[2][lo:hi], sim[3][lo:hi]),
            (plant[0][lo:hi], plant[1], plant[2][lo:hi], _rows(plant[3], lo, hi), plant[4], plant[5]),
            (reference[0], reference[1], reference[2][:, lo:hi]),
            graph,
            weights,
            limits,
            env_mask[lo:hi],
            (errors[0][lo:hi], errors[1][lo:hi], errors[2][lo:hi]),
            (out[0][lo:hi], out[1][lo:hi], out[2][lo:hi]),
        )  # fmt: skip


@_inline
def thrusters_level(action, alloc, lo, hi, tau_max, clipped, saturated, command, tau, effort):  # noqa: ANN001, ANN202
    """The thrusters action level: ``action`` [B, N, M] clipped to [-1, 1] is a of each thruster's
    forward (a >= 0) or reverse limit; writes the clipped action, where |a| > 1, the thrust command, the
    commanded tau = alloc @ command and the reward's effort clip(tau / tau_max, -1, 1) [B, N, 6].
    One compiled loop for the fused step and the general path (so both give the same bits)."""
    B, N, M = action.shape[0], action.shape[1], action.shape[2]
    for b in range(B):
        for i in range(N):
            for j in range(M):
                a = action[b, i, j]
                c = min(max(a, -1.0), 1.0)
                clipped[b, i, j] = c
                saturated[b, i, j] = abs(a) > 1.0
                command[b, i, j] = c * hi[i, j] if c >= 0.0 else -c * lo[i, j]
            for k in range(6):
                acc = 0.0
                for j in range(M):
                    acc += alloc[i, k, j] * command[b, i, j]
                tau[b, i, k] = acc
                effort[b, i, k] = min(max(acc / tau_max, -1.0), 1.0)


@numba.njit(cache=True, nogil=True)
def step_ideal_thrusters(
    level, action, drive, nominal, sim, plant, thr, reference, graph, weights, limits, env_mask, errors, out
):  # noqa: ANN001, ANN202
    """:func:`step_ideal` for vehicles with thrusters (and restoring forces), ``level`` 2 the thrusters
    level: ``action`` [B, N, M] is a command per thruster (a of its forward or reverse limit), the
    commanded tau = alloc @ command and the reward's effort clip(tau / tau_max); at levels 0 and 1 tau is
    allocated and a DOF the thrusters cannot give counts as saturated (``nominal`` as in :func:`step_ideal`:
    None except at the acceleration level). ``thr = (alloc, weighted, pinv,
    hess, lo, hi, decay, thrust_in, command, achieved, unmet, effort, thrust)`` (the simulator's arrays;
    command, achieved, unmet, effort and thrust written). The same kernels in the same order as the task's general path, so the same bits."""
    eta, nu, eta_dot, t = sim
    params, dist, d_extra, current, dt, substeps = plant
    alloc, weighted, pinv, hess, lo, hi, decay, thrust_in, command, achieved, unmet, effort, thrust = thr
    clipped, tau, saturated, tau_max = drive[0], drive[1], drive[2], drive[6]
    B, N = command.shape[0], command.shape[1]
    if level == 2:
        thrusters_level(action, alloc, lo, hi, tau_max, clipped, saturated, command, tau, effort)
    else:
        if nominal is None:
            _force_command(action, drive)
        else:
            _accel_command(action, drive, nominal)
        allocate(tau, alloc, weighted, pinv, hess, lo, hi, command, unmet)
        for b in range(B):
            for i in range(N):
                for k in range(6):
                    saturated[b, i, k] = saturated[b, i, k] or unmet[b, i, k]
                    effort[b, i, k] = clipped[b, i, k]
    rk4_step_thrusters(
        eta,
        nu,
        eta_dot,
        t,
        (alloc, decay, thrust_in, command, achieved, thrust),
        params,
        dist,
        d_extra,
        current,
        dt,
        substeps,
    )
    _observe_after_step(level, effort, drive, sim, dt, reference, graph, weights, limits, env_mask, errors, out)
