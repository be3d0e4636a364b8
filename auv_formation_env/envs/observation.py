"""The two observation types every front end offers (``observation_type=``).

* ``"raw"`` (default): the neighbour-local observation of the env docstring, Earth frame, 43 + 20 K
  values, exactly what the kernel computes and what the reference controllers act on.
* ``"body"``: 33 features of that same observation (nothing else is read): the errors in the
  vehicle's body frame (so a force means the same at any heading), on fixed scales (a symmetric log
  for the errors: resolution at centimetres, metres still in range), the attitude as sin/cos, all
  clipped to +-10. The learned baselines train on these; a user of ``gym.make``, TorchRL, RLlib or
  BenchMARL gets them with one option instead of copying a feature function.

| index | feature |
|---|---|
| 0:3 | symlog(R^T e1[:3], 0.05): own consensus position error, body frame |
| 3:6 | symlog(e1[3:], 0.005): own consensus attitude error |
| 6:9, 9:12 | the same of e1_dot |
| 12:15, 15:18 | the same of the neighbourhood error z = (sum_j a_ij + b_i) e1_i - sum_j a_ij e1_j |
| 18:24 | nu / (5, 5, 5, 1, 1, 1): own body velocity |
| 24:27, 27:30 | sin, cos of (phi, theta, psi) |
| 30:33 | R^T ref_acc[:3] / 5: the reference acceleration, body frame |

``symlog(x, s) = sign(x) log(1 + |x| / s)``.

With ``error_memory = T`` (seconds; 0, the default, is off) every front end appends, after the
observation and the command, 6 features of each agent's leaky integral of its own neighbourhood error,
m <- exp(-dt / T) m + dt z, zero at reset (:func:`memory_features`): what an integral term or a
disturbance observer remembers, as an observation of the agent's own past. :data:`BODY_VERSION` is bumped whenever the features
change: a trained checkpoint records the version it was trained on.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from gymnasium import spaces

from .._fields import short
from ..physics.dynamics import rotation_matrix
from .kernel import (
    O_E1,
    O_E1_DOT,
    O_ETA,
    O_NU,
    O_PINNING,
    O_REF_ACC,
    OBS_BOUND,
    OWN_DIM,
    S_E1,
    S_MASK,
    S_WEIGHT,
    SLOT_DIM,
    observation_dim,
    observation_slots,
    split_observation,
)

_jit = numba.njit(cache=True, nogil=True, inline="always")

OBSERVATION_TYPES = ("raw", "body")
BODY_DIM = 33
#: Bumped whenever :func:`body_features` changes: a checkpoint records the version it was trained on.
BODY_VERSION = 1
#: Every body feature lies in [-BODY_CLIP, BODY_CLIP].
BODY_CLIP = 10.0
BODY_SPACE = spaces.Box(-BODY_CLIP, BODY_CLIP, (BODY_DIM,), np.float32)


@_jit
def _clip(x: float) -> float:
    """x clipped to +-BODY_CLIP, a NaN kept (as np.clip)."""
    return x if x != x else min(max(x, -BODY_CLIP), BODY_CLIP)


@_jit
def _symlog(x: float, scale: float) -> float:
    return np.sign(x) * np.log1p(abs(x) / scale)


@_jit
def _neighbourhood(o, k_slots, w, z):  # noqa: ANN001, ANN202
    """z = (sum_j a_ij + b_i) e1_i - sum_j a_ij e1_j of one raw observation row ``o`` into ``z`` [6]
    (``w`` [k_slots] scratch: each slot's weight a_ij x mask), summed over the slots in order."""
    wsum = 0.0
    for s in range(k_slots):
        w[s] = float(o[OWN_DIM + SLOT_DIM * s + S_WEIGHT]) * float(o[OWN_DIM + SLOT_DIM * s + S_MASK])
        wsum += w[s]
    for k in range(6):
        acc = 0.0
        for s in range(k_slots):
            acc += w[s] * float(o[OWN_DIM + SLOT_DIM * s + S_E1 + k])
        z[k] = (wsum + float(o[O_PINNING])) * float(o[O_E1 + k]) - acc


@numba.njit(cache=True, nogil=True)
def _neighbourhood_rows(obs, k_slots, out):  # noqa: ANN001, ANN202
    """:func:`_neighbourhood` of each row of ``obs`` [M, D] into ``out`` [M, 6]."""
    w = np.empty(k_slots)
    for m in range(obs.shape[0]):
        _neighbourhood(obs[m], k_slots, w, out[m])


@numba.njit(cache=True, nogil=True)
def _body_rows(obs, cs, k_slots, out):  # noqa: ANN001, ANN202
    """The features of each row of ``obs`` [M, D] into ``out`` [M, 33] (float32), given the cos and sin
    of its three angles ``cs`` [M, 6] (numpy's: its vectorised trig rounds differently from libm's, and
    the features are the numpy formula's to the bit). R^T v is summed over j in order, as einsum does."""
    z = np.empty(6)
    w = np.empty(k_slots)  # each slot's weight a_ij x mask
    for m in range(obs.shape[0]):
        o = obs[m]
        cph, cth, cps, sph, sth, sps = cs[m, 0], cs[m, 1], cs[m, 2], cs[m, 3], cs[m, 4], cs[m, 5]
        r00, r01, r02 = cps * cth, -sps * cph + cps * sth * sph, sps * sph + cps * cph * sth
        r10, r11, r12 = sps * cth, cps * cph + sph * sth * sps, -cps * sph + sth * sps * cph
        r20, r21, r22 = -sth, cth * sph, cth * cph
        _neighbourhood(o, k_slots, w, z)
        f = out[m]
        for blk in range(3):  # e1, e1_dot, z: position in the body frame and attitude, on symlog scales
            if blk == 2:
                v0, v1, v2, a0, a1, a2 = z[0], z[1], z[2], z[3], z[4], z[5]
            else:
                src = O_E1 if blk == 0 else O_E1_DOT
                v0, v1, v2 = float(o[src]), float(o[src + 1]), float(o[src + 2])
                a0, a1, a2 = float(o[src + 3]), float(o[src + 4]), float(o[src + 5])
            f[6 * blk] = _clip(_symlog(r00 * v0 + r10 * v1 + r20 * v2, 0.05))
            f[6 * blk + 1] = _clip(_symlog(r01 * v0 + r11 * v1 + r21 * v2, 0.05))
            f[6 * blk + 2] = _clip(_symlog(r02 * v0 + r12 * v1 + r22 * v2, 0.05))
            f[6 * blk + 3] = _clip(_symlog(a0, 0.005))
            f[6 * blk + 4] = _clip(_symlog(a1, 0.005))
            f[6 * blk + 5] = _clip(_symlog(a2, 0.005))
        for k in range(6):
            f[18 + k] = _clip(float(o[O_NU + k]) / (5.0 if k < 3 else 1.0))
        f[24], f[25], f[26], f[27], f[28], f[29] = sph, sth, sps, cph, cth, cps
        v0, v1, v2 = float(o[O_REF_ACC]), float(o[O_REF_ACC + 1]), float(o[O_REF_ACC + 2])
        f[30] = _clip((r00 * v0 + r10 * v1 + r20 * v2) / 5.0)
        f[31] = _clip((r01 * v0 + r11 * v1 + r21 * v2) / 5.0)
        f[32] = _clip((r02 * v0 + r12 * v1 + r22 * v2) / 5.0)


def symlog(x: np.ndarray, scale: float) -> np.ndarray:
    """sign(x) log(1 + |x| / scale): resolution at centimetre errors, metres still in range."""
    return np.sign(x) * np.log1p(np.abs(x) / scale)


def body_features(obs: np.ndarray) -> np.ndarray:
    """[..., D] raw observations -> [..., 33] body features (float32, clipped to +-10).

    One compiled pass over the rows (the numpy formula's array temporaries were half of a multi-task
    env's step), bit for bit the formula of the module docstring (``tests/test_observation_type.py``
    checks it against a plain numpy transcription)."""
    x = np.asarray(obs)
    if x.dtype != np.float32 and x.dtype != np.float64:
        x = x.astype(float)
    d = x.shape[-1] if x.ndim else 0
    k_slots = observation_slots(d)
    rows = np.ascontiguousarray(x.reshape(-1, d))
    angles = rows[:, O_ETA + 3 : O_ETA + 6].astype(float)
    cs = np.ascontiguousarray(np.concatenate([np.cos(angles), np.sin(angles)], axis=1))
    out = np.empty((rows.shape[0], BODY_DIM), np.float32)
    _body_rows(rows, cs, k_slots, out)
    return out.reshape(x.shape[:-1] + (BODY_DIM,))


def neighbourhood_errors(obs: np.ndarray) -> np.ndarray:
    """[..., D] raw observations -> [..., 6] neighbourhood errors z = (sum_j a_ij + b_i) e1_i - sum_j a_ij e1_j
    (Earth frame; float64): the error the controllers' sliding surface is built on, from the agent's own
    observation alone (its own e1 and each neighbour's, as received)."""
    x = np.asarray(obs, dtype=float)
    d = x.shape[-1]
    rows = np.ascontiguousarray(x.reshape(-1, d))
    out = np.empty((rows.shape[0], 6))
    _neighbourhood_rows(rows, observation_slots(d), out)
    return out.reshape(x.shape[:-1] + (6,))


#: Width of the error-memory features (``error_memory``): one per degree of freedom.
MEMORY_DIM = 6


def memory_features(raw: np.ndarray, memory: np.ndarray) -> np.ndarray:
    """The error memory as the agent observes it: [..., D] raw observations and their [..., 6] memories
    (the leaky integral of z, Earth frame, m s and rad s) -> [..., 6] float32:
    symlog(R^T m[:3], 0.05) (body frame, as the body features' errors) and symlog(m[3:], 0.005),
    clipped to +-10. R is the attitude the same observation reports (docs/usage.md, "Error memory")."""
    x = np.asarray(raw, dtype=float)
    m = np.asarray(memory, dtype=float)
    r = rotation_matrix(x[..., O_ETA + 3 : O_ETA + 6])  # [..., 3, 3], rows i, columns j: R_ij
    body = np.einsum("...ij,...i->...j", r, m[..., :3])  # R^T m
    with np.errstate(invalid="ignore"):
        out = np.concatenate([symlog(body, 0.05), symlog(m[..., 3:], 0.005)], axis=-1)
    return np.clip(out, -BODY_CLIP, BODY_CLIP).astype(np.float32)


def check_observation_type(value: object) -> str:
    if not isinstance(value, str) or value not in OBSERVATION_TYPES:
        raise ValueError(f"observation_type must be one of {list(OBSERVATION_TYPES)}, got {short(value)}")
    return value


#: The first env version whose raw observation wraps its angles and declares the bounds below.
WRAPPED_VERSION = 3
#: Version 3's default ``velocity_limit`` [m/s, rad/s]: a body velocity beyond it ends the episode
#: (state_exploded). 20 times the BlueROV2's top speed; random actions reach about 5 rad/s on every
#: vehicle here, controllers far less.
V3_VELOCITY_LIMIT = 20.0
#: A float32 pi (a hair above pi): the bound of a wrapped angle, which rounding may leave at pi + 1 ulp.
_PI = float(np.float32(np.pi))


def raw_observation_high(
    scenario: Any, max_degree: int, pitch_limit: float, velocity_limit: float, horizon: float, env_version: int
) -> np.ndarray:
    """The bound of each raw observation component [D] (the kernel clips there; reaching it ends the episode).

    Before :data:`WRAPPED_VERSION`, OBS_BOUND everywhere. From it, what the episode's own limits
    guarantee (docs/usage.md, "Version 3"): wrapped angles within pi, pitch within
    pi/2; positions within ``position_limit`` of the reference (whose extent over the episode's
    ``horizon + duration`` is read from the trajectory), velocities within ``velocity_limit`` and the
    pose rates that follow from them at ``pitch_limit``; times 1.5, plus 10 standard deviations of the
    measurement noise and the motion during a communication delay. No component is narrower than +-1.
    """
    d = observation_dim(max_degree)
    if env_version < WRAPPED_VERSION:
        return np.full(d, OBS_BOUND)
    dt = scenario.dt
    t = np.arange(0.0, horizon + scenario.duration + 2 * dt, dt)
    pose, vel, acc = (np.abs(x).max(axis=0) for x in scenario.trajectory(t))
    off = np.abs(scenario.formation.offsets).max(axis=0)
    P, V, c = scenario.position_limit, velocity_limit, scenario.conditions
    tan, sec = np.tan(pitch_limit), 1.0 / np.cos(pitch_limit)
    # |R v| <= sqrt(3) V per component; T(Theta) omega: |phi_dot| <= V (1 + sqrt 2 tan theta), ...
    rate = np.array([np.sqrt(3) * V] * 3 + [V * (1 + np.sqrt(2) * tan), np.sqrt(2) * V, np.sqrt(2) * V * sec])
    gain = max(np.sqrt(3), 1 + np.sqrt(2) * tan, np.sqrt(2) * sec)
    noise = 10.0 * max(c.noise_position, c.noise_attitude, c.noise_velocity) * gain
    drift = rate[:3] * (c.delay_steps + 1) * dt  # a neighbour's delayed pose against the own current one
    pos, ang = slice(0, 3), slice(3, 6)
    own = {
        "eta": np.r_[pose[pos] + P, 0, 0, 0],
        "nu": np.full(6, V),
        "e1": np.r_[P + off[pos], 0, 0, 0],
        "e1_dot": rate + vel,
        "ref_acc": acc,
        "ref_pose": np.r_[pose[pos] + off[pos], 0, 0, 0],
        "ref_vel": vel,
    }
    slot = {"rel_pose": np.r_[2 * P + drift, 0, 0, 0], "eta_dot": rate, "e1": own["e1"]}
    idx = split_observation(np.arange(d), max_degree)
    high = np.zeros(d)
    for name, value in own.items():
        high[idx[name]] = value
    for name, value in slot.items():
        high[idx["neighbours"][name]] = value
    high = np.maximum(1.5 * high + noise, 1.0)
    for part in (idx["eta"][ang], idx["e1"][ang], idx["ref_pose"][ang]):
        high[part] = _PI
    high[idx["eta"][4]] = np.pi / 2  # pitch: not wrapped; the episode ends at pitch_limit < pi/2
    for name in ("rel_pose", "e1"):
        high[idx["neighbours"][name][..., ang]] = _PI
    for name in ("mask", "weight"):
        high[idx["neighbours"][name]] = OBS_BOUND  # (exact bounds declared by the front end; never reached)
    high[idx["pinning"]] = OBS_BOUND
    return high
