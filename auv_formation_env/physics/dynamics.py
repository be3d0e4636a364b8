"""Fossen 6-DOF rigid-body + hydrodynamic model, compiled with numba.

This module is the **single implementation** of the vehicle physics. The
per-vehicle kernels (``_deriv``) are scalar code compiled by numba because the
model is a few dozen flops per vehicle: numpy's per-call overhead (~1 us per
array operation) would dominate, both for one environment (B = 1) and for
thousands of batched ones. Batched loops over ``[batch, agent]`` call the same
kernel. The public helpers (:func:`rotation_matrix`, :func:`jacobian`, ...)
return the matrices of the paper for analysis, controllers and tests.

Model (paper eq. 1, corrected as in docs/model.md §1)::

    eta_dot = J(eta) v
    M v_dot + C(v) v + D(v) v = tau + d

with ``J = blockdiag(Rzyx, Tzyx)``, ``C = C_RB + C_A`` in Fossen's signs,
``D(v) = D_lin + D_quad |v|`` (diagonal).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .vehicle import PARAM_SIZE, VehicleParams

__all__ = [
    "PARAM_SIZE",
    "coriolis_matrix",
    "coriolis_vector",
    "damping_matrix",
    "jacobian",
    "jacobian_dot",
    "jacobian_inverse",
    "kinetic_energy",
    "mass_matrix",
    "rk4_step",
    "rotation_matrix",
    "state_derivative",
    "transform_matrix",
]

_jit = numba.njit(cache=True, fastmath=False, nogil=True)
# The per-vehicle kernels are inlined into their loops at numba-IR level: as
# separate calls their argument arrays are rebuilt per call and nothing is
# optimised across the call (benchmarks/profile_step.py times the kernel).
_inline = numba.njit(cache=True, nogil=True, inline="always")


# --------------------------------------------------------------------------
# scalar kernels (the physics)
# --------------------------------------------------------------------------
@_inline
def _kinematics_cs(
    nu: np.ndarray, cphi: float, sphi: float, cth: float, sth: float, cpsi: float, spsi: float, out: np.ndarray
) -> None:
    """out = J(eta) nu from the cosines/sines of (phi, theta, psi)."""
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    # eta1_dot = Rzyx v1 (Fossen; entry (2,3) corrected vs. the paper)
    out[0] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * v + (spsi * sphi + cpsi * cphi * sth) * w
    out[1] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v + (-cpsi * sphi + sth * spsi * cphi) * w
    out[2] = -sth * u + cth * sphi * v + cth * cphi * w
    # eta2_dot = Tzyx w
    ic = 1.0 / cth
    tth = sth * ic
    out[3] = p + sphi * tth * q + cphi * tth * r
    out[4] = cphi * q - sphi * r
    out[5] = (sphi * q + cphi * r) * ic


@_inline
def _kinematics(eta: np.ndarray, nu: np.ndarray, out: np.ndarray) -> None:
    """out = J(eta) nu (Earth-frame pose rates) for one vehicle."""
    phi, th, psi = eta[3], eta[4], eta[5]
    _kinematics_cs(nu, math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi), out)


@_inline
def _cos_sin_shifted(c: float, s: float, d: float) -> tuple[float, float]:
    """(cos(a + d), sin(a + d)) from c = cos a, s = sin a by the addition theorem.

    The RK4 stages move the angles by d = O(h * rate), tiny for a sampled
    controller; for |d| < 0.05 the Taylor series below (to d^8) is exact to
    double precision (next terms < 3e-18), and four multiply-adds are several
    times cheaper than the libm calls they replace. Larger d falls back to libm.
    """
    if abs(d) < 0.05:
        d2 = d * d
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    else:
        sd = math.sin(d)
        cd = math.cos(d)
    return c * cd - s * sd, s * cd + c * sd


@_inline
def _deriv(x: np.ndarray, f: np.ndarray, params: np.ndarray, dx: np.ndarray) -> None:
    """dx = d/dt [eta, v] for one vehicle; f = tau + d (body frame, 6)."""
    _kinematics(x[:6], x[6:], dx)
    if _has_restoring(params):
        g = _restoring(params, math.cos(x[3]), math.sin(x[3]), math.cos(x[4]), math.sin(x[4]))
    else:
        g = _NO_G
    _dynamics(x, f, g, params, dx)


@_inline
def _dynamics(x: np.ndarray, f: np.ndarray, g: tuple, params: np.ndarray, dx: np.ndarray) -> None:
    """dx[6:] = v_dot = M^-1 (f - g(eta) - C(v) v - D(v) v) for one vehicle (paper eq. 1 with the restoring
    forces ``g``, 6 scalars from :func:`_restoring`, or :data:`_NO_G`: a constant 0.0 that the compiler
    drops, x - 0.0 being x, so the paper's vehicle's arithmetic is what it always was)."""
    u, v, w, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    # (C_RB + C_A) v, expanded: force = w x ((m+Ma) v1); moment = v1 x (Ma v1) + w x ((I+Ia) w)
    a0, a1, a2 = params[18] * u, params[19] * v, params[20] * w
    b0, b1, b2 = params[21] * u, params[22] * v, params[23] * w
    c0, c1, c2 = params[24] * p, params[25] * q, params[26] * r
    cf0 = q * a2 - r * a1
    cf1 = r * a0 - p * a2
    cf2 = p * a1 - q * a0
    cm0 = (v * b2 - w * b1) + (q * c2 - r * c1)
    cm1 = (w * b0 - u * b2) + (r * c0 - p * c2)
    cm2 = (u * b1 - v * b0) + (p * c1 - q * c0)
    dx[6] = params[0] * (f[0] - g[0] - cf0 - (params[6] + params[12] * abs(u)) * u)
    dx[7] = params[1] * (f[1] - g[1] - cf1 - (params[7] + params[13] * abs(v)) * v)
    dx[8] = params[2] * (f[2] - g[2] - cf2 - (params[8] + params[14] * abs(w)) * w)
    dx[9] = params[3] * (f[3] - g[3] - cm0 - (params[9] + params[15] * abs(p)) * p)
    dx[10] = params[4] * (f[4] - g[4] - cm1 - (params[10] + params[16] * abs(q)) * q)
    dx[11] = params[5] * (f[5] - g[5] - cm2 - (params[11] + params[17] * abs(r)) * r)


@_inline
def _has_restoring(params: np.ndarray) -> bool:
    """Whether the vehicle has restoring forces (W != B or CG != CB): the paper's vehicle has none, and
    its arithmetic is then the same as without the term, bit for bit."""
    return params[27] != 0.0 or params[28] != 0.0 or params[29] != 0.0 or params[30] != 0.0


#: the restoring forces of a vehicle without them (see :func:`_dynamics`)
_NO_G = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@_inline
def _restoring(params: np.ndarray, cph: float, sph: float, cth: float, sth: float) -> tuple:
    """g(eta) as 6 scalars: Fossen (2011) eq. 4.6 with Euler angles, from W - B and the moments
    (x_g W - x_b B, y_g W - y_b B, z_g W - z_b B) the packed parameters hold. Scalars, not an array: a
    scratch array written and read at every stage made the restoring kernel markedly slower than the
    paper's (benchmarks/profile_step.py times both)."""
    wb, gx, gy, gz = params[27], params[28], params[29], params[30]
    return (
        wb * sth,
        -(wb * cth * sph),
        -(wb * cth * cph),
        -gy * cth * cph + gz * cth * sph,
        gz * sth + gx * cth * cph,
        -gx * cth * sph - gy * sth,
    )


@_inline
def _disturbance(dist: np.ndarray, t: float, out: np.ndarray) -> None:
    """out = bias + amp * sin(omega t + phase), per DOF; dist is (4, 6)."""
    for k in range(6):
        out[k] = dist[3, k] + dist[0, k] * math.sin(dist[1, k] * t + dist[2, k])


@_inline
def _stage(xs, cph, sph, cth, sth, cps, sps, f, params, has_cur, cu0, cu1, cu2, xr, dx, has_g):  # noqa: ANN001, ANN202
    """One RK4 stage: dx = d/dt [eta, v] at xs, given the cos/sin of its three angles, in a current
    (cu0, cu1, cu2) where ``has_cur``. With restoring forces (``has_g``, a constant of each compiled
    specialisation), g(eta) at the stage's own angles is subtracted from ``f``."""
    _kinematics_cs(xs[6:], cph, sph, cth, sth, cps, sps, dx)
    g = _restoring(params, cph, sph, cth, sth) if has_g else _NO_G
    if has_cur:
        _current_dynamics(xs, cph, sph, cth, sth, cps, sps, f, g, params, cu0, cu1, cu2, xr, dx)
    else:
        _dynamics(xs, f, g, params, dx)


@_inline
def _stage_still(xs, cph, sph, cth, sth, cps, sps, f, params, dx, has_g):  # noqa: ANN001, ANN202
    """:func:`_stage` in still water: the kernels without a current inline this, one copy of the
    dynamics per call site instead of two (the current's copy was about 40 % of the RK4 kernel's compile time)."""
    _kinematics_cs(xs[6:], cph, sph, cth, sth, cps, sps, dx)
    g = _restoring(params, cph, sph, cth, sth) if has_g else _NO_G
    _dynamics(xs, f, g, params, dx)


@_inline
def _current_dynamics(xs, cph, sph, cth, sth, cps, sps, f, g, params, cu0, cu1, cu2, xr, dx):  # noqa: ANN001, ANN202
    """dx[6:] of a stage in the ocean current (cu0, cu1, cu2) [Earth frame, m/s].

    Fossen (2011, §10.3) for an irrotational current: with v_r = v - v_c, ``M v_r_dot + C(v_r) v_r +
    D(v_r) v_r = f`` and ``v_dot = v_r_dot + v_c_dot``, where a current fixed in the Earth frame gives
    ``v_c_dot = -w x v_c`` in the body frame (``xr`` is scratch).
    """
    # v_c (body) = R^T v_c (Earth), R = Rzyx
    vb0 = cps * cth * cu0 + sps * cth * cu1 - sth * cu2
    vb1 = (-sps * cph + cps * sth * sph) * cu0 + (cps * cph + sph * sth * sps) * cu1 + cth * sph * cu2
    vb2 = (sps * sph + cps * cph * sth) * cu0 + (-cps * sph + sth * sps * cph) * cu1 + cth * cph * cu2
    for k in range(12):
        xr[k] = xs[k]
    xr[6] -= vb0
    xr[7] -= vb1
    xr[8] -= vb2
    _dynamics(xr, f, g, params, dx)
    p, q, r = xs[9], xs[10], xs[11]
    dx[6] -= q * vb2 - r * vb1
    dx[7] -= r * vb0 - p * vb2
    dx[8] -= p * vb1 - q * vb0


@_inline
def _shifted_trig(cph0, sph0, cth0, sth0, cps0, sps0, d0, d1, d2):  # noqa: ANN001, ANN202
    """cos/sin of the three angles (cos/sin cph0..sps0) shifted by (d0, d1, d2)."""
    cph, sph = _cos_sin_shifted(cph0, sph0, d0)
    cth, sth = _cos_sin_shifted(cth0, sth0, d1)
    cps, sps = _cos_sin_shifted(cps0, sps0, d2)
    return cph, sph, cth, sth, cps, sps


@_jit
def _rk4(
    eta: np.ndarray,
    nu: np.ndarray,
    eta_dot: np.ndarray,
    t: np.ndarray,
    tau: np.ndarray,
    params: np.ndarray,
    dist: np.ndarray,
    d_extra: np.ndarray,
    current: np.ndarray | None,
    dt: float,
    substeps: int,
    restoring: bool,
    thr: tuple | None,
) -> None:
    """The RK4 step of :func:`rk4_step` (``restoring``: a constant of each compiled kernel).

    Advance every vehicle of every environment by ``dt`` in place (classic RK4).

    Shapes: ``eta, nu, eta_dot, tau, d_extra: [B, N, 6]``; ``t: [B]``;
    ``params: [B, N, P]``; ``dist: [N, 4, 6]``; ``current: [B, 3]`` (Earth frame), or None in still
    water. ``tau``, ``d_extra`` and ``current`` are held over the step (zero-order
    hold, as a sampled controller would apply them); the sinusoidal disturbance
    is evaluated at each RK4 stage time. On return ``eta_dot`` = J(eta) nu at the
    new state (the consensus errors need it; computed here from the trig the
    step already has). ``t`` is not advanced here.

    ``restoring``: whether any vehicle has restoring forces g(eta); each value is its own compiled
    kernel (:func:`rk4_step`, :func:`rk4_step_restoring`): without, the loop is the one it always was
    (the paper's vehicle, bit for bit and as fast); with, every vehicle subtracts g at every stage
    (exact zeros for a neutral one in such a fleet: the same bits as without the term).

    ``thr`` (:func:`rk4_step_thrusters`; None without thrusters): the force is not ``tau`` but the
    thrust of each vehicle's thrusters, ``thr = (alloc [N, 6, M], decay [N, M, 2], thrust_in [B, N, M],
    command [B, N, M], achieved [B, N, 6], thrust [B, N, M])``: the thrust at the start of the step is
    read from ``thrust_in`` and the thrust at its end written to ``thrust`` (the same array, or a fresh
    one the caller hands out without a copy). Each thrust follows its command (held over the substep)
    with the first-order lag ``T f_dot = u - f``, solved exactly: ``f(s) = u + (f0 - u) exp(-s / T)``,
    so each RK4 stage sees the thrust at its own time (``decay`` holds exp(-h / 2T) and exp(-h / T))
    and the lag is stable for any T, however short against h. ``achieved`` = alloc @ thrust at the end
    of the step.

    ``current`` and ``thr`` select their code by type: numba prunes an ``is None`` branch on an
    argument before it inlines the stages, so a still-water kernel holds no copy of the current's
    dynamics and a kernel without thrusters no thrust code (a literal flag prunes nothing: its
    branches are inlined and typed all the same). docs/speed.md, "Cold start", has the figures.
    """
    numba.literally(restoring)
    nb_, na = eta.shape[0], eta.shape[1]
    h = dt / substeps
    x = np.empty(12)
    xs = np.empty(12)
    kk = np.empty((4, 12))
    k1 = kk[0]
    ff = np.empty((3, 6))  # the force at the substep's start, middle and end
    f0 = ff[0]
    fh = ff[1]
    f1 = ff[2]
    d0 = np.empty(6)
    dh = np.empty(6)
    d1 = np.empty(6)
    p = np.empty(params.shape[2])
    xr = np.empty(12)
    shared_dist = True
    for i in range(1, na):
        for r in range(4):
            for k in range(6):
                if dist[i, r, k] != dist[0, r, k]:
                    shared_dist = False
    for b in range(nb_):
        if current is not None:
            cu0, cu1, cu2 = current[b, 0], current[b, 1], current[b, 2]
            has_cur = cu0 != 0.0 or cu1 != 0.0 or cu2 != 0.0
        for i in range(na):
            for k in range(params.shape[2]):  # contiguous copy (params may be a stride-0 view)
                p[k] = params[b, i, k]
            # (in the restoring kernels every vehicle takes the term: with zero coefficients it subtracts exact
            # zeros, and a per-vehicle branch here made the kernel ~40 % slower than one that always takes it)
            has_g = restoring
            for k in range(6):
                x[k] = eta[b, i, k]
                x[6 + k] = nu[b, i, k]
            if thr is not None:  # the thrust at the step's start (thrust_in) into the thrust it advances
                thrust_in, thrust = thr[2], thr[5]
                for j in range(thrust.shape[2]):
                    thrust[b, i, j] = thrust_in[b, i, j]
            tb = t[b]
            for s in range(substeps):
                ts = tb + s * h
                # agents with the same disturbance row share its evaluation (the paper: all four)
                if i == 0 or not shared_dist or substeps > 1:
                    _disturbance(dist[i], ts, d0)
                    _disturbance(dist[i], ts + 0.5 * h, dh)
                    _disturbance(dist[i], ts + h, d1)
                if thr is not None:  # the thrust at the stage times 0, h/2, h (exact first-order response)
                    _stage_thrust(thr, b, i, f0, fh, f1)
                    for k in range(6):
                        f0[k] += d0[k] + d_extra[b, i, k]
                        fh[k] += dh[k] + d_extra[b, i, k]
                        f1[k] += d1[k] + d_extra[b, i, k]
                else:
                    for k in range(6):
                        base = tau[b, i, k] + d_extra[b, i, k]
                        f0[k] = d0[k] + base
                        fh[k] = dh[k] + base
                        f1[k] = d1[k] + base
                # libm trig once per substep; later stages shift the angles by the addition theorem
                cph0, sph0 = math.cos(x[3]), math.sin(x[3])
                cth0, sth0 = math.cos(x[4]), math.sin(x[4])
                cps0, sps0 = math.cos(x[5]), math.sin(x[5])
                if current is None:
                    _stage_still(x, cph0, sph0, cth0, sth0, cps0, sps0, f0, p, k1, has_g)
                else:
                    _stage(x, cph0, sph0, cth0, sth0, cps0, sps0, f0, p, has_cur, cu0, cu1, cu2, xr, k1, has_g)
                # the three later stages share one inlined copy of the stage (four copies were most of the
                # kernel's compile time); each starts from x plus a multiple of the stage before it
                for j in range(3):
                    c = h if j == 2 else 0.5 * h
                    prev = kk[j]
                    for k in range(12):
                        xs[k] = x[k] + c * prev[k]
                    fj = ff[1 + j // 2]
                    nxt = kk[j + 1]
                    # the stage's angles are x's shifted by a small step
                    cph, sph, cth, sth, cps, sps = _shifted_trig(
                        cph0, sph0, cth0, sth0, cps0, sps0, xs[3] - x[3], xs[4] - x[4], xs[5] - x[5]
                    )
                    if current is None:
                        _stage_still(xs, cph, sph, cth, sth, cps, sps, fj, p, nxt, has_g)
                    else:
                        _stage(xs, cph, sph, cth, sth, cps, sps, fj, p, has_cur, cu0, cu1, cu2, xr, nxt, has_g)
                for k in range(12):
                    xs[k] = h / 6.0 * (kk[0, k] + 2.0 * kk[1, k] + 2.0 * kk[2, k] + kk[3, k])
                for k in range(12):
                    x[k] += xs[k]
            # pose rates at the new state, by the same addition theorem (xs holds the last increment)
            cph, sph, cth, sth, cps, sps = _shifted_trig(cph0, sph0, cth0, sth0, cps0, sps0, xs[3], xs[4], xs[5])
            _kinematics_cs(x[6:], cph, sph, cth, sth, cps, sps, eta_dot[b, i])
            for k in range(6):
                eta[b, i, k] = x[k]
                nu[b, i, k] = x[6 + k]


@_inline
def _stage_thrust(thr, b, i, f0, fh, f1):  # noqa: ANN001, ANN202
    """The thrusters' force at a substep's start, middle and end (f0, fh, f1 [6]) of vehicle i of fleet
    b, each thrust following its command with the exact first-order lag; advances ``thrust`` to the
    substep's end and writes the force there to ``achieved`` (the step's, after its last substep)."""
    alloc, decay, _, command, achieved, thrust = thr
    for k in range(6):
        f0[k] = 0.0
        fh[k] = 0.0
        f1[k] = 0.0
    for j in range(alloc.shape[2]):
        u = command[b, i, j]
        th0 = thrust[b, i, j]
        e = th0 - u
        thh = u + e * decay[i, j, 0]
        th1 = u + e * decay[i, j, 1]
        for k in range(6):
            a = alloc[i, k, j]
            f0[k] += a * th0
            fh[k] += a * thh
            f1[k] += a * th1
        thrust[b, i, j] = th1
    for k in range(6):
        achieved[b, i, k] = f1[k]


@_jit
def rk4_step(eta, nu, eta_dot, t, tau, params, dist, d_extra, current, dt, substeps):  # noqa: ANN001, ANN201
    """Advance every vehicle of every environment by ``dt`` in place (classic RK4), without restoring
    forces; see :func:`_rk4` (shapes, the zero-order hold, the pose rates it leaves in ``eta_dot``).
    ``current``: [B, 3], or None in still water (a kernel without the current's code, compiled apart)."""
    _rk4(eta, nu, eta_dot, t, tau, params, dist, d_extra, current, dt, substeps, False, None)


@_jit
def rk4_step_restoring(eta, nu, eta_dot, t, tau, params, dist, d_extra, current, dt, substeps):  # noqa: ANN001, ANN201
    """:func:`rk4_step` for fleets in which a vehicle has restoring forces g(eta) (W != B or CG != CB)."""
    _rk4(eta, nu, eta_dot, t, tau, params, dist, d_extra, current, dt, substeps, True, None)


@_jit
def rk4_step_thrusters(eta, nu, eta_dot, t, thr, params, dist, d_extra, current, dt, substeps):  # noqa: ANN001, ANN201
    """:func:`rk4_step` for fleets driven by thrusters (with restoring forces, which such a vehicle has):
    the force is the lagged thrust of ``thr = (alloc, decay, thrust_in, command, achieved, thrust)``, see
    :func:`_rk4`."""
    _rk4(eta, nu, eta_dot, t, thr[4], params, dist, d_extra, current, dt, substeps, True, thr)


@_jit
def pose_rates(eta: np.ndarray, nu: np.ndarray, out: np.ndarray) -> None:
    """out = J(eta) nu for arrays [..., N, 6] flattened to [M, 6] (after a reset)."""
    for m in range(eta.shape[0]):
        _kinematics(eta[m], nu[m], out[m])


# --------------------------------------------------------------------------
# matrices of the paper (numpy; for analysis, controllers and tests)
# --------------------------------------------------------------------------
def skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a x b; works on [..., 3]."""
    a = np.asarray(a, dtype=float)
    z = np.zeros(a.shape[:-1])
    return np.stack(
        [
            np.stack([z, -a[..., 2], a[..., 1]], -1),
            np.stack([a[..., 2], z, -a[..., 0]], -1),
            np.stack([-a[..., 1], a[..., 0], z], -1),
        ],
        -2,
    )


def rotation_matrix(eta2: np.ndarray) -> np.ndarray:
    """J1 = Rzyx(phi, theta, psi), body -> Earth; [..., 3] -> [..., 3, 3]."""
    eta2 = np.asarray(eta2, dtype=float)
    phi, th, psi = eta2[..., 0], eta2[..., 1], eta2[..., 2]
    cphi, sphi, cth, sth = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    return np.stack(
        [
            np.stack([cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth], -1),
            np.stack([spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi], -1),
            np.stack([-sth, cth * sphi, cth * cphi], -1),
        ],
        -2,
    )


def transform_matrix(eta2: np.ndarray) -> np.ndarray:
    """J2 = Tzyx, body rates -> Euler-angle rates; singular at |theta| = pi/2."""
    eta2 = np.asarray(eta2, dtype=float)
    phi, th = eta2[..., 0], eta2[..., 1]
    cphi, sphi, cth, tth = np.cos(phi), np.sin(phi), np.cos(th), np.tan(th)
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    return np.stack(
        [
            np.stack([one, sphi * tth, cphi * tth], -1),
            np.stack([zero, cphi, -sphi], -1),
            np.stack([zero, sphi / cth, cphi / cth], -1),
        ],
        -2,
    )


def jacobian(eta: np.ndarray) -> np.ndarray:
    """J(eta) = blockdiag(J1, J2); [..., 6] -> [..., 6, 6]."""
    eta = np.asarray(eta, dtype=float)
    out = np.zeros(eta.shape[:-1] + (6, 6))
    out[..., :3, :3] = rotation_matrix(eta[..., 3:])
    out[..., 3:, 3:] = transform_matrix(eta[..., 3:])
    return out


def jacobian_inverse(eta: np.ndarray) -> np.ndarray:
    """J^-1 in closed form: blockdiag(R^T, T^-1)."""
    eta = np.asarray(eta, dtype=float)
    phi, th = eta[..., 3], eta[..., 4]
    cphi, sphi, cth, sth = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th)
    out = np.zeros(eta.shape[:-1] + (6, 6))
    out[..., :3, :3] = np.swapaxes(rotation_matrix(eta[..., 3:]), -1, -2)
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    out[..., 3:, 3:] = np.stack(
        [
            np.stack([one, zero, -sth], -1),
            np.stack([zero, cphi, cth * sphi], -1),
            np.stack([zero, -sphi, cth * cphi], -1),
        ],
        -2,
    )
    return out


def jacobian_dot(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """dJ/dt along the motion: blockdiag(R S(w), T_dot) (docs/model.md §1)."""
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    w = nu[..., 3:]
    R = rotation_matrix(eta[..., 3:])
    T = transform_matrix(eta[..., 3:])
    rates = np.einsum("...ij,...j->...i", T, w)
    phid, thd = rates[..., 0], rates[..., 1]
    phi, th = eta[..., 3], eta[..., 4]
    cphi, sphi, cth, sth, tth = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.tan(th)
    zero = np.zeros_like(phi)
    c2 = cth**2
    Td = np.stack(
        [
            np.stack([zero, cphi * tth * phid + sphi * thd / c2, -sphi * tth * phid + cphi * thd / c2], -1),
            np.stack([zero, -sphi * phid, -cphi * phid], -1),
            np.stack(
                [zero, (cphi * cth * phid + sphi * sth * thd) / c2, (-sphi * cth * phid + cphi * sth * thd) / c2],
                -1,
            ),
        ],
        -2,
    )
    out = np.zeros(eta.shape[:-1] + (6, 6))
    out[..., :3, :3] = R @ skew(w)
    out[..., 3:, 3:] = Td
    return out


def mass_matrix(params: VehicleParams) -> np.ndarray:
    """M (6x6, diagonal) under the vehicle's inertia reading."""
    return np.diag(params.mass_diag)


def damping_matrix(params: VehicleParams, nu: np.ndarray | None = None) -> np.ndarray:
    """D(v) = D_lin + D_quad |v| (diagonal); ``nu=None`` gives D_lin."""
    d = params.damping_diag.copy()
    if nu is not None:
        d = d + np.asarray(params.quad_damping) * np.abs(np.asarray(nu, dtype=float))
    return np.diag(d) if d.ndim == 1 else d[..., None] * np.eye(6)


def coriolis_matrix(params: VehicleParams, nu: np.ndarray) -> np.ndarray:
    """C(v) = C_RB(v) + C_A(v) in the paper's block form with Fossen's signs.

    ``C_RB = [[0, -S(m v1)], [-S(m v1), -S(I w)]]``,
    ``C_A = [[0, -S(Ma v1)], [-S(Ma v1), -S(Ia w)]]`` (the paper prints
    C_A1 with the wrong sign and a ``v_y`` for ``omega_y`` in C_A2).
    Skew-symmetric, so ``v^T C(v) v = 0``.
    """
    nu = np.asarray(nu, dtype=float)
    v1, w = nu[..., :3], nu[..., 3:]
    ma = -np.asarray(params.added_mass_lin)
    ia = -np.asarray(params.added_mass_rot)
    c1 = -skew((params.mass + ma) * v1)
    c2 = -skew((np.asarray(params.inertia) + ia) * w)
    out = np.zeros(nu.shape[:-1] + (6, 6))
    out[..., :3, 3:] = c1
    out[..., 3:, :3] = c1
    out[..., 3:, 3:] = c2
    return out


def coriolis_vector(params: VehicleParams, nu: np.ndarray) -> np.ndarray:
    """C(v) v, the product the kernels compute (via :func:`state_derivative`)."""
    nu = np.asarray(nu, dtype=float)
    zero = np.zeros(nu.shape[:-1] + (6,))
    # dynamics with tau = d = 0, D = 0: M v_dot = -C(v) v
    p = params.packed()
    p[6:18] = 0.0
    xdot = state_derivative(zero, nu, zero, p)
    return -xdot[..., 6:] / p[:6]


def state_derivative(eta: np.ndarray, nu: np.ndarray, force: np.ndarray, packed: np.ndarray) -> np.ndarray:
    """[eta_dot, v_dot] from the compiled kernel; arrays [..., 6], packed [P] or [..., P]."""
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    shape = np.broadcast_shapes(eta.shape, nu.shape, np.shape(force))
    x = np.concatenate([np.broadcast_to(eta, shape), np.broadcast_to(nu, shape)], axis=-1).reshape(-1, 12)
    f = np.ascontiguousarray(np.broadcast_to(force, shape), dtype=float).reshape(-1, 6)
    p = np.ascontiguousarray(np.broadcast_to(packed, shape[:-1] + (PARAM_SIZE,)), dtype=float)
    p = p.reshape(-1, PARAM_SIZE)
    out = np.empty_like(x)
    _deriv_many(x, f, p, out)
    return out.reshape(shape[:-1] + (12,))


@_jit
def _deriv_many(x: np.ndarray, f: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    for n in range(x.shape[0]):
        _deriv(x[n], f[n], p[n], out[n])


def kinetic_energy(params: VehicleParams, nu: np.ndarray) -> np.ndarray:
    """T = 1/2 v^T M v (conserved when D = 0, tau = 0, d = 0)."""
    nu = np.asarray(nu, dtype=float)
    return 0.5 * np.sum(params.mass_diag * nu**2, axis=-1)


@numba.njit(cache=True, nogil=True, parallel=True)
def rk4_step_threaded(
    eta: np.ndarray,
    nu: np.ndarray,
    eta_dot: np.ndarray,
    t: np.ndarray,
    tau: np.ndarray,
    params: np.ndarray,
    dist: np.ndarray,
    d_extra: np.ndarray,
    current: np.ndarray,
    dt: float,
    substeps: int,
    restoring: bool,
    chunks: int,
) -> None:
    """:func:`rk4_step` on ``chunks`` contiguous ranges of fleets, run on numba's threads.

    Each range is one call of the serial kernel on views of the arrays: every fleet's arithmetic
    is exactly the serial kernel's and nothing is summed across fleets, so the result is
    bit-identical for any number of threads or chunks.
    """
    nb_ = eta.shape[0]
    for c in numba.prange(chunks):
        lo, hi = c * nb_ // chunks, (c + 1) * nb_ // chunks
        cur = _rows(current, lo, hi)
        if restoring:
            rk4_step_restoring(
                eta[lo:hi], nu[lo:hi], eta_dot[lo:hi], t[lo:hi], tau[lo:hi], params[lo:hi], dist, d_extra[lo:hi],
                cur, dt, substeps,
            )  # fmt: skip
        else:
            rk4_step(
                eta[lo:hi], nu[lo:hi], eta_dot[lo:hi], t[lo:hi], tau[lo:hi], params[lo:hi], dist, d_extra[lo:hi],
                cur, dt, substeps,
            )  # fmt: skip


@numba.extending.register_jitable
def _rows(a, lo, hi):  # noqa: ANN001, ANN202
    """Rows lo:hi of ``a``, or None where ``a`` is None (the still-water current)."""
    if a is None:
        return None
    return a[lo:hi]


@numba.njit(cache=True, nogil=True, parallel=True)
def rk4_step_thrusters_threaded(eta, nu, eta_dot, t, thr, params, dist, d_extra, current, dt, substeps, chunks):  # noqa: ANN001, ANN201
    """:func:`rk4_step_thrusters` on ``chunks`` contiguous ranges of fleets (as :func:`rk4_step_threaded`)."""
    nb_ = eta.shape[0]
    alloc, decay, thrust_in, command, achieved, thrust = thr
    for c in numba.prange(chunks):
        lo, hi = c * nb_ // chunks, (c + 1) * nb_ // chunks
        part = (alloc, decay, thrust_in[lo:hi], command[lo:hi], achieved[lo:hi], thrust[lo:hi])
        rk4_step_thrusters(
            eta[lo:hi], nu[lo:hi], eta_dot[lo:hi], t[lo:hi], part,
            params[lo:hi], dist, d_extra[lo:hi], _rows(current, lo, hi), dt, substeps,
        )  # fmt: skip
