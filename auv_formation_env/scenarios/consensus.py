"""The paper's consensus quantities (eq. 2, 10), as compiled kernels.

With the formation error ``xi_i = eta_i - c_i - eta^d`` (the vehicle's
deviation from its own place in the formation), eq. 2 reads
``e1_i = sum_j a_ij (xi_i - xi_j) + b_i xi_i``, i.e. ``e1 = H formation_error`` with
``H = L + B``; likewise ``e1_dot = H (eta_dot - eta_dot^d)``. The sliding variable
(eq. 10) is ``s_i = k1 [(deg_i + b_i) e1_i - sum_j a_ij e1_j] + e1_dot_i``.
"""

from __future__ import annotations

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)


@_jit
def consensus_errors(
    eta: np.ndarray,
    ref_pose: np.ndarray,
    ref_vel: np.ndarray,
    offsets: np.ndarray,
    nbr_idx: np.ndarray,
    nbr_w: np.ndarray,
    pinning: np.ndarray,
    env_mask: np.ndarray,
    eta_dot: np.ndarray,
    formation_error: np.ndarray,
    e1: np.ndarray,
    e1_dot: np.ndarray,
    received: np.ndarray,
    use_received: bool,
) -> None:
    """Fill formation_error (formation error), e1 and e1_dot, all [B, N, 6], for envs in ``env_mask``.

    ``eta_dot`` = J(eta) nu [B, N, 6] is an input: the simulator keeps it with the state.
    Neighbour j's pose and pose rate are read from the state arrays (ideal
    communication), or, with ``use_received``, from what agent i last received
    from its slot s: ``received[b, i, s, :6]`` (eta_j) and ``[..., 6:12]``
    (eta_dot_j), possibly delayed or held (:mod:`.conditions`); then ``eta`` and
    ``eta_dot`` are agent i's own measurements.
    """
    nb_, na, kmax = eta.shape[0], eta.shape[1], nbr_idx.shape[1]
    for b in range(nb_):
        if not env_mask[b]:
            continue
        for i in range(na):
            for k in range(6):
                formation_error[b, i, k] = eta[b, i, k] - offsets[i, k] - ref_pose[b, k]
        for i in range(na):
            for k in range(6):
                e = pinning[i] * formation_error[b, i, k]
                ed = pinning[i] * (eta_dot[b, i, k] - ref_vel[b, k])
                for s in range(kmax):
                    j = nbr_idx[i, s]
                    if j < 0:
                        break
                    if use_received:
                        xj = received[b, i, s, k] - offsets[j, k] - ref_pose[b, k]
                        xdj = received[b, i, s, 6 + k]
                    else:
                        xj = formation_error[b, j, k]
                        xdj = eta_dot[b, j, k]
                    e += nbr_w[i, s] * (formation_error[b, i, k] - xj)
                    ed += nbr_w[i, s] * (eta_dot[b, i, k] - xdj)
                e1[b, i, k] = e
                e1_dot[b, i, k] = ed
