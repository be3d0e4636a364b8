"""Policy-side features: the actors' (the env's ``observation_type="body"``, re-exported under the names
checkpoints record) and a centralised critic's view of the global state.

The same body features feed training and :func:`baselines.load_policy`, so a checkpoint always sees
what it was trained on (:mod:`auv_formation_env.envs.observation` documents them).
"""

from __future__ import annotations

import numpy as np

# the body features are the env's own observation type (observation_type="body"): one implementation
from auv_formation_env.envs.observation import BODY_CLIP as CLIP
from auv_formation_env.envs.observation import BODY_DIM as FEATURE_DIM
from auv_formation_env.envs.observation import BODY_SPACE as FEATURE_SPACE
from auv_formation_env.envs.observation import BODY_VERSION as FEATURE_VERSION
from auv_formation_env.envs.observation import body_features, symlog

__all__ = [
    "CLIP",
    "FEATURE_DIM",
    "FEATURE_SPACE",
    "FEATURE_VERSION",
    "body_features",
    "critic_dim",
    "critic_features",
    "symlog",
]


def critic_features(states: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """A centralised critic's view of the global state: [B, state_dim] -> [B, N, 12 N + 6 + N].

    Every agent row gets the same fleet-wide part (each vehicle's formation error, i.e. its pose minus
    the reference minus its slot, symmetric-log scaled, and its body velocity; the reference velocity)
    followed by its own one-hot identity. ``offsets`` [N, 6] are the formation's slots; the layout of
    ``states`` is :meth:`auv_formation_env.envs.task.FormationTask.states`. Privileged: no actor sees it.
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
