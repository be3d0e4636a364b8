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
