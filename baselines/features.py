"""Policy-side features computed from one agent's observation only.

Errors in each vehicle's body frame (so a force means the same at any
heading), fixed scales (a symmetric log for the errors), sin/cos attitude. The same function feeds training and
:func:`baselines.load_policy`, so a checkpoint always sees what it was trained on.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from auv_formation_env.dynamics import rotation_matrix
from auv_formation_env.kernel import split_observation

FEATURE_DIM = 33
#: Bumped whenever body_features changes: a checkpoint records the version it was trained on.
FEATURE_VERSION = 1
CLIP = 10.0


def _body(R_T: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", R_T, v)


def symlog(x: np.ndarray, scale: float) -> np.ndarray:
    """sign(x) log(1 + |x| / scale): resolution at centimetre errors, metres still in range."""
    return np.sign(x) * np.log1p(np.abs(x) / scale)


def body_features(obs: np.ndarray) -> np.ndarray:
    """[..., D] observations -> [..., 33] features (float32, clipped to +-10)."""
    p = split_observation(np.asarray(obs, dtype=float))
    nbrs = p["neighbours"]
    R_T = np.swapaxes(rotation_matrix(p["eta"][..., 3:]), -1, -2)
    w = nbrs["weight"] * nbrs["mask"]
    z = (w.sum(-1) + p["pinning"])[..., None] * p["e1"] - np.einsum("...k,...kj->...j", w, nbrs["e1"])
    att = p["eta"][..., 3:]
    f = np.concatenate(
        [
            symlog(_body(R_T, p["e1"][..., :3]), 0.05),
            symlog(p["e1"][..., 3:], 0.005),
            symlog(_body(R_T, p["e1_dot"][..., :3]), 0.05),
            symlog(p["e1_dot"][..., 3:], 0.005),
            symlog(_body(R_T, z[..., :3]), 0.05),
            symlog(z[..., 3:], 0.005),
            p["nu"] / np.array([5.0, 5, 5, 1, 1, 1]),
            np.sin(att),
            np.cos(att),
            _body(R_T, p["ref_acc"][..., :3]) / 5.0,
        ],
        axis=-1,
    )
    return np.clip(f, -CLIP, CLIP).astype(np.float32)


FEATURE_SPACE = spaces.Box(-CLIP, CLIP, (FEATURE_DIM,), np.float32)


def critic_features(states: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """A centralised critic's view of the global state: [B, state_dim] -> [B, N, 12 N + 6 + N].

    Every agent row gets the same fleet-wide part (each vehicle's formation error, i.e. its pose minus
    the reference minus its slot, symmetric-log scaled, and its body velocity; the reference velocity)
    followed by its own one-hot identity. ``offsets`` [N, 6] are the formation's slots; the layout of
    ``states`` is :meth:`auv_formation_env.task.FormationTask.states`. Privileged: no actor sees it.
    """
    s = np.asarray(states, dtype=float)
    N = offsets.shape[0]
    B = s.shape[0]
    per = s[:, : 12 * N].reshape(B, N, 12)
    ref_pose, ref_vel = s[:, 12 * N + 1 : 12 * N + 7], s[:, 12 * N + 7 : 12 * N + 13]
    err = per[..., :6] - ref_pose[:, None] - offsets[None]
    err[..., 3:] = (err[..., 3:] + np.pi) % (2 * np.pi) - np.pi  # attitude error wrapped to [-pi, pi)
    fleet = np.concatenate(
        [
            symlog(err[..., :3], 0.05).reshape(B, -1),
            symlog(err[..., 3:], 0.005).reshape(B, -1),
            (per[..., 6:] / np.array([5.0, 5, 5, 1, 1, 1])).reshape(B, -1),
            ref_vel / 5.0,
        ],
        axis=1,
    )
    ident = np.broadcast_to(np.eye(N), (B, N, N))
    out = np.concatenate([np.broadcast_to(fleet[:, None], (B, N, fleet.shape[1])), ident], axis=-1)
    return np.clip(out, -CLIP, CLIP).astype(np.float32)


def critic_dim(n_agents: int) -> int:
    """Width of :func:`critic_features` for a fleet of ``n_agents``."""
    return 13 * n_agents + 6
