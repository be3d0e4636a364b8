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

``symlog(x, s) = sign(x) log(1 + |x| / s)``. :data:`BODY_VERSION` is bumped whenever the features
change: a trained checkpoint records the version it was trained on.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ._fields import short
from .dynamics import rotation_matrix
from .kernel import split_observation

OBSERVATION_TYPES = ("raw", "body")
BODY_DIM = 33
#: Bumped whenever :func:`body_features` changes: a checkpoint records the version it was trained on.
BODY_VERSION = 1
#: Every body feature lies in [-BODY_CLIP, BODY_CLIP].
BODY_CLIP = 10.0
BODY_SPACE = spaces.Box(-BODY_CLIP, BODY_CLIP, (BODY_DIM,), np.float32)


def _body(R_T: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", R_T, v)


def symlog(x: np.ndarray, scale: float) -> np.ndarray:
    """sign(x) log(1 + |x| / scale): resolution at centimetre errors, metres still in range."""
    return np.sign(x) * np.log1p(np.abs(x) / scale)


def body_features(obs: np.ndarray) -> np.ndarray:
    """[..., D] raw observations -> [..., 33] body features (float32, clipped to +-10)."""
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
    return np.clip(f, -BODY_CLIP, BODY_CLIP).astype(np.float32)


def check_observation_type(value: object) -> str:
    if not isinstance(value, str) or value not in OBSERVATION_TYPES:
        raise ValueError(f"observation_type must be one of {list(OBSERVATION_TYPES)}, got {short(value)}")
    return value
