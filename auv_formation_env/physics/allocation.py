"""Thrust allocation, compiled with numba: the thruster commands that meet a body force and moment within
each thruster's limits (a box-constrained least-squares problem per vehicle, solved by a primal active-set
method), and which components cannot be met. docs/model.md explains the weighting."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .dynamics import _inline, _jit

#: the allocation's regularisation, relative to the mean squared column of the allocation matrix:
#: small enough that a feasible tau is met to ~1e-9 of its size, large enough to make the box problem
#: strictly convex (it picks the least-cost thrust among those that give the same tau)
ALLOCATION_MU = 1e-9
#: the weight of a moment's shortfall [per (N m)^2] against a force's [per N^2] when the thrusters cannot
#: give all that is asked: 100, so 1 N m counts as 10 N (about a thruster's 0.1-0.2 m lever on a
#: BlueROV2-sized vehicle, and attitude keeps priority over translation in saturation)
ALLOCATION_MOMENT_WEIGHT = 100.0


def allocation_arrays(vehicles: Sequence[Any]) -> tuple[np.ndarray, ...]:
    """The arrays :func:`allocate` takes for ``vehicles`` (each with the same number M of thrusters):
    ``(alloc [N, 6, M], weighted, pinv [N, M, 6], hess [N, M, M], lo [N, M], hi [N, M])``. The one
    builder: the simulator's allocation and a controller's model of its own thrusters share it."""
    A = np.stack([v.allocation_matrix() for v in vehicles])  # [N, 6, M]
    M = A.shape[-1]
    w = np.stack([[t.weight for t in v.thrusters] for v in vehicles])  # [N, M]
    # weighted pseudo-inverse: the least sum_j w_j f_j^2 with A f = tau (any rank: via pinv of A W^-1/2)
    ws = 1.0 / np.sqrt(w)
    pinv = np.ascontiguousarray(ws[:, :, None] * np.linalg.pinv(A * ws[:, None, :]))
    S = np.array([1.0, 1.0, 1.0, *(3 * [ALLOCATION_MOMENT_WEIGHT])])
    weighted = np.ascontiguousarray(A * S[None, :, None])  # S A: the gradient's g = (S A)' tau
    ata = np.einsum("nki,nkj->nij", A, weighted)
    mu = ALLOCATION_MU * np.trace(ata, axis1=1, axis2=2) / M
    hess = np.ascontiguousarray(ata + mu[:, None, None] * (w[:, :, None] * np.eye(M)))
    lims = [v.thrust_limits() for v in vehicles]
    lo = np.ascontiguousarray(np.stack([lo for lo, _ in lims]))
    hi = np.ascontiguousarray(np.stack([hi for _, hi in lims]))
    return np.ascontiguousarray(A), weighted, pinv, hess, lo, hi


# --------------------------------------------------------------------------
# thrust allocation
# --------------------------------------------------------------------------
@_inline
def _box_qp(hess, g, lo, hi, f, free, m, hf, rhs, sol):  # noqa: ANN001, ANN202
    """Minimise 1/2 f'Hf - g'f over lo <= f <= hi (H positive definite, m <= 16 thrusters) from a
    feasible ``f``, by the primal active-set method: solve for the free thrusters with the others held
    at their limits, step until a free one meets a limit (it is then held), and free a held one whose
    multiplier has the wrong sign. Finite for a strictly convex problem; capped at 8 m + 8 iterations."""
    for _ in range(8 * m + 8):
        # the free thrusters' optimum with the held ones fixed: H_FF f_F = g_F - H_FA f_A
        nf = 0
        for j in range(m):
            if free[j]:
                acc = g[j]
                for q2 in range(m):
                    if not free[q2]:
                        acc -= hess[j, q2] * f[q2]
                rhs[nf] = acc
                c = 0
                for q2 in range(m):
                    if free[q2]:
                        hf[nf, c] = hess[j, q2]
                        c += 1
                nf += 1
        # Cholesky (H_FF is a principal block of a positive-definite matrix)
        for r in range(nf):
            for c in range(r + 1):
                acc = hf[r, c]
                for q in range(c):
                    acc -= hf[r, q] * hf[c, q]
                if r == c:
                    hf[r, r] = math.sqrt(max(acc, 1e-300))
                else:
                    hf[r, c] = acc / hf[c, c]
        for r in range(nf):
            acc = rhs[r]
            for q in range(r):
                acc -= hf[r, q] * sol[q]
            sol[r] = acc / hf[r, r]
        for r in range(nf - 1, -1, -1):
            acc = sol[r]
            for q in range(r + 1, nf):
                acc -= hf[q, r] * sol[q]
            sol[r] = acc / hf[r, r]
        # step towards it as far as the limits allow
        alpha, block, at, c = 1.0, -1, 0.0, 0
        for j in range(m):
            if free[j]:
                d = sol[c] - f[j]
                if sol[c] > hi[j] and d > 0.0 and (hi[j] - f[j]) / d < alpha:
                    alpha, block, at = (hi[j] - f[j]) / d, j, hi[j]
                elif sol[c] < lo[j] and d < 0.0 and (lo[j] - f[j]) / d < alpha:
                    alpha, block, at = (lo[j] - f[j]) / d, j, lo[j]
                c += 1
        c = 0
        for j in range(m):
            if free[j]:
                f[j] += alpha * (sol[c] - f[j])
                c += 1
        if block >= 0:
            f[block] = at  # (exactly on its limit)
            free[block] = False
            continue
        # optimal on this face: release the held thruster whose multiplier is most negative, if any
        worst, release = -1e-12, -1
        for j in range(m):
            if not free[j]:
                grad = -g[j]
                for q2 in range(m):
                    grad += hess[j, q2] * f[q2]
                lam = grad if f[j] <= lo[j] else -grad  # (at the lower limit the gradient must be >= 0)
                if lam < worst:
                    worst, release = lam, j
        if release < 0:
            return
        free[release] = True


@_jit
def allocate(tau, alloc, weighted, pinv, hess, lo, hi, command, unmet):  # noqa: ANN001, ANN201
    """Thrust commands [B, N, M] for the generalized forces ``tau`` [B, N, 6] of every vehicle, and
    ``unmet`` [B, N, 6]: where alloc @ command misses tau by more than 1e-6 (1 + |tau|).

    The weighted pseudo-inverse ``pinv`` [N, M, 6] gives the least-cost thrust that yields ``tau``
    exactly; where it stays within every thruster's limits ``[lo, hi]`` [N, M] it is the answer. Where it
    does not, the thrust solves the box-constrained least squares ``min |alloc f - tau|_S^2 + mu |f|_W^2``
    (``weighted`` = S alloc [N, 6, M], S weighting the moments' shortfall above the forces';
    ``hess`` [N, M, M] = alloc' S alloc + mu W) by :func:`_box_qp`: a feasible tau is still met (to the
    regularisation's 1e-9 relative size), an infeasible one as nearly as the limits allow, every
    thruster within its limits.
    """
    nb_, na, m = command.shape[0], command.shape[1], command.shape[2]
    f = np.empty(m)
    g = np.empty(m)
    free = np.empty(m, dtype=np.bool_)
    hf = np.empty((m, m))
    rhs = np.empty(m)
    sol = np.empty(m)
    for b in range(nb_):
        for i in range(na):
            inside = True
            for j in range(m):
                acc = 0.0
                for k in range(6):
                    acc += pinv[i, j, k] * tau[b, i, k]
                f[j] = acc
                if acc > hi[i, j] or acc < lo[i, j]:
                    inside = False
            if not inside:
                for j in range(m):
                    acc = 0.0
                    for k in range(6):
                        acc += weighted[i, k, j] * tau[b, i, k]
                    g[j] = acc
                    f[j] = min(max(f[j], lo[i, j]), hi[i, j])  # a feasible start: the clipped pseudo-inverse
                    free[j] = lo[i, j] < f[j] < hi[i, j]
                _box_qp(hess[i], g, lo[i], hi[i], f, free, m, hf, rhs, sol)
            for j in range(m):
                command[b, i, j] = f[j]
            for k in range(6):
                miss = False
                if not inside:
                    acc = -tau[b, i, k]
                    for j in range(m):
                        acc += alloc[i, k, j] * f[j]
                    miss = abs(acc) > 1e-6 * (1.0 + abs(tau[b, i, k]))
                unmet[b, i, k] = miss
