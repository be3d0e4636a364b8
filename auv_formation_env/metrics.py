"""Tracking, effort and chattering metrics on recorded episodes (definitions: docs/model.md §6).

All functions take an :class:`~auv_formation_env.envs.rollout.Episode` (or arrays)
and a steady window ``[t0, T]``. Conventions (per agent, then averaged over
agents unless noted; ``||.||`` is the Euclidean norm over the 3 components of a
position or attitude error, ``u`` the applied force/moment 6-vector):

* ``rms``     = sqrt(mean_{t >= t0} ||e||^2)                  (steady-state RMS)
* ``iae``     = int_0^T ||e|| dt,  ``ise`` = int_0^T ||e||^2 dt,  ``itae`` = int_0^T t ||e|| dt
* ``final``   = max over agents of ||e|| at the last sample
* ``settling``= first time after which max_agents ||e|| stays <= ``band`` (NaN if never)
* ``effort``  = int_0^T ||u||^2 dt,  ``peak`` = max |u_k|,  ``sat_frac`` = share of
  samples with |u_k| >= 0.999 tau_max (over the steady window)
* ``tv``      = sum_{t >= t0} ||u_{k+1} - u_k||_1 / (T - t0)     (total variation per second)
* ``hf``      = spectral energy of u above ``f_cut`` / total (steady window, mean removed)
* ``reversals`` = sign changes of du per component per second (steady window)
* ``caps``    = CAPS's frequency-weighted smoothness (Mysore et al., ICRA 2021):
  ``Sm = 2 / (n f_s) sum_i M_i f_i`` over the n one-sided frequency bins of each channel (mean
  removed, ``M_i`` the bin's amplitude, ``f_s`` the sampling rate), averaged over channels and agents;
  lower is smoother. Its scale follows the signal's: the benchmark takes it on the action in [-1, 1]
  (:func:`caps_smoothness`)
* ``saturated_share``: share of agent-steps in which some action value saturated (steady window)
* vehicles with thrusters: ``achieved_force_tv`` (``tv`` of the force the thrust gave), ``thrust_tv``
  (sum_k |f_{k+1} - f_k| per thruster per second [N/s], mean over thrusters and agents: what wears a
  motor and draws its current)
* T200 thrusters (:func:`thruster_energy`, given the episode's vehicles): ``energy_wh``, the electrical
  energy per vehicle over the whole episode [Wh], and ``power_w``, the mean electrical power per vehicle
  over the steady window [W], from Blue Robotics' published power against thrust at the supply voltage
  each vehicle's thruster limits imply (:mod:`auv_formation_env.physics.t200`)
* ``roll_rms``, ``pitch_rms``, ``attitude_rms`` (both), ``roll_max``, ``pitch_max``: wrapped roll and pitch
  over the steady window [rad]
"""

from __future__ import annotations

from typing import Any

import numpy as np

PARTS = {"pos": slice(0, 3), "att": slice(3, 6)}


def _window(t: np.ndarray, t0: float) -> np.ndarray:
    m = t >= t0 - 1e-9
    if m.sum() < 3:
        raise ValueError(f"steady window t >= {t0} holds fewer than 3 samples (episode ends at {t[-1]:.3f} s)")
    return m


def error_metrics(t: np.ndarray, e: np.ndarray, dt: float, t0: float, band: float) -> dict[str, float]:
    """Metrics of one error signal ``e`` [T, N, 3] sampled at ``t`` [T]."""
    n = np.linalg.norm(e, axis=-1)  # [T, N]
    m = _window(t, t0)
    worst = n.max(axis=1)
    outside = np.flatnonzero(worst > band)
    if len(outside) == 0:
        settling = float(t[0] - dt)
    elif outside[-1] == len(t) - 1:
        settling = float("nan")
    else:
        settling = float(t[outside[-1] + 1])
    return {
        "rms": float(np.sqrt(np.mean(n[m] ** 2))),
        "iae": float(np.mean(n.sum(axis=0) * dt)),
        "ise": float(np.mean((n**2).sum(axis=0) * dt)),
        "itae": float(np.mean((t[:, None] * n).sum(axis=0) * dt)),
        "final": float(worst[-1]),
        "settling": settling,
    }


def control_metrics(
    t: np.ndarray, u: np.ndarray, dt: float, tau_max: float, t0: float, f_cut: float = 5.0
) -> dict[str, float]:
    """Effort and chattering metrics of the applied control ``u`` [T, N, 6]."""
    m = _window(t, t0)
    us = u[m]
    du = np.diff(us, axis=0)
    span = float(t[m][-1] - t[m][0]) or dt
    spec = np.abs(np.fft.rfft(us - us.mean(axis=0), axis=0)) ** 2
    freqs = np.fft.rfftfreq(us.shape[0], dt)
    total = spec.sum()
    signs = np.sign(du)
    rev = ((signs[1:] * signs[:-1]) < 0).sum(axis=0)  # [N, 6]
    return {
        "caps": caps_smoothness(us, dt),
        "effort": float(np.mean((np.linalg.norm(u, axis=-1) ** 2).sum(axis=0) * dt)),
        "peak": float(np.abs(u).max()),
        "sat_frac": float(np.mean(np.abs(us) >= 0.999 * tau_max)),
        "tv": float(np.mean(np.abs(du).sum(axis=(0, 2)) / span)),
        "hf": float(spec[freqs > f_cut].sum() / total) if total > 0 else 0.0,
        "reversals": float(np.mean(rev / span)),
    }


def caps_smoothness(u: np.ndarray, dt: float) -> float:
    """CAPS's smoothness score of ``u`` [T, ...] sampled every ``dt``: ``2 / (n f_s) sum_i M_i f_i`` per
    channel (``M_i`` the one-sided amplitude of frequency ``f_i``, mean removed), averaged over channels.
    It is a mean over the bins, so a pure tone scores its amplitude times ``2 f / f_s`` divided by the bin
    count: compare episodes of one length and rate (a constant signal scores 0; an episode of 400 samples
    alternating between -1 and 1, 0.00995)."""
    x = np.asarray(u, dtype=float)
    x = (x - x.mean(axis=0)).reshape(len(x), -1)
    n_t = len(x)
    amp = np.abs(np.fft.rfft(x, axis=0)) * (2.0 / n_t)  # one-sided amplitude per bin
    freqs = np.fft.rfftfreq(n_t, dt)
    fs = 1.0 / dt
    return float(np.mean(2.0 / (len(freqs) * fs) * (amp * freqs[:, None]).sum(axis=0)))


def episode_metrics(
    ep: Any, t0: float | None = None, band_pos: float = 0.1, band_att: float = 0.01, f_cut: float = 5.0
) -> dict[str, float]:
    """Flat dict of all metrics of an episode; ``t0`` defaults to half the episode."""
    t = ep.t
    t0 = float(t[-1] / 2) if t0 is None else float(t0)
    out: dict[str, float] = {}
    for sig, arr in (("consensus", ep.e1), ("formation", ep.formation_error)):
        for part, sl in PARTS.items():
            band = band_pos if part == "pos" else band_att
            for k, v in error_metrics(t, arr[..., sl], ep.dt, t0, band).items():
                out[f"{sig}_{part}_{k}"] = v
    for part, sl in (("force", slice(0, 3)), ("moment", slice(3, 6))):
        for k, v in control_metrics(t, ep.tau[..., sl], ep.dt, ep.tau_max, t0, f_cut).items():
            out[f"{part}_{k}"] = v
    m = _window(t, t0)
    span = float(t[m][-1] - t[m][0]) or ep.dt
    if getattr(ep, "saturated", None) is not None:
        out["saturated_share"] = float(np.mean(np.asarray(ep.saturated)[m].any(axis=-1)))
    if getattr(ep, "tau_achieved", None) is not None:
        out["achieved_force_tv"] = control_metrics(t, ep.tau_achieved[..., :3], ep.dt, ep.tau_max, t0, f_cut)["tv"]
    if getattr(ep, "thrust", None) is not None:
        out["thrust_tv"] = float(np.mean(np.abs(np.diff(ep.thrust[m], axis=0)).sum(axis=0) / span))
    eta = getattr(ep, "eta", None)
    if eta is not None and len(eta) == len(t) + 1:  # (a rollout's eta starts with the initial pose)
        out.update(attitude_metrics(t, eta[1:], t0))
    out["return"] = ep.episode_return
    out["t0"] = t0
    return out


def thruster_energy(ep: Any, vehicles: Any, t0: float | None = None) -> dict[str, float]:
    """``energy_wh`` (per vehicle, the whole episode) and ``power_w`` (per vehicle, mean over the steady
    window from ``t0``, default half the episode) of an episode flown by vehicles with T200 thrusters.

    ``vehicles``: the episode's :class:`~auv_formation_env.physics.vehicle.VehicleParams`, one per agent
    (``scenario.vehicles``). Each thruster's power is the published power at the thrust it gave (the
    episode's ``thrust`` at each decision) and at the supply voltage its forward limit implies
    (:func:`~auv_formation_env.physics.t200.t200_voltage`), held over the decision's ``dt``: a thrust cycle
    faster than the decisions is seen only where they sample it."""
    from .physics.t200 import t200_power, t200_voltage

    thrust = getattr(ep, "thrust", None)
    if thrust is None:
        raise ValueError("thruster_energy: the episode has no thrust (a vehicle without thrusters)")
    thrust = np.asarray(thrust, dtype=float)
    if len(vehicles) != thrust.shape[1]:
        raise ValueError(f"thruster_energy: {len(vehicles)} vehicles for an episode of {thrust.shape[1]} agents")
    power = np.empty(thrust.shape[:2])  # [T, N]: each vehicle's electrical power at each decision
    for i, vehicle in enumerate(vehicles):
        if len(vehicle.thrusters) != thrust.shape[2]:
            raise ValueError(
                f"thruster_energy: vehicle {i} has {len(vehicle.thrusters)} thrusters, the episode {thrust.shape[2]}"
            )
        volts = t200_voltage([th.max_forward for th in vehicle.thrusters])
        power[:, i] = sum(t200_power(thrust[:, i, k], float(v)) for k, v in enumerate(volts))
    t = np.asarray(ep.t)
    m = _window(t, float(t[-1] / 2) if t0 is None else float(t0))
    return {"energy_wh": float(power.sum(axis=0).mean() * ep.dt / 3600.0), "power_w": float(power[m].mean())}


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles into (-pi, pi]: roll and yaw are integrated without wrapping."""
    return np.angle(np.exp(1j * np.asarray(angle, dtype=float)))


def attitude_metrics(t: np.ndarray, eta: np.ndarray, t0: float) -> dict[str, float]:
    """Roll and pitch over the steady window (``eta`` [T, N, 6] at ``t``): RMS of each, of both together
    (``attitude_rms``), and the largest |roll| and |pitch| [rad]. A formation error alone hides a fleet
    that tracks its slots while pitching 30 degrees."""
    att = wrap_angle(eta[_window(t, t0)][..., 3:5])  # [T, N, 2]
    return {
        "roll_rms": float(np.sqrt(np.mean(att[..., 0] ** 2))),
        "pitch_rms": float(np.sqrt(np.mean(att[..., 1] ** 2))),
        "attitude_rms": float(np.sqrt(np.mean((att**2).sum(axis=-1)))),
        "roll_max": float(np.abs(att[..., 0]).max()),
        "pitch_max": float(np.abs(att[..., 1]).max()),
    }


#: the smoothness budget of the benchmark's score: force and moment TV within this multiple of the
#: reference's (the bioinspired SMC with the paper's gains) on the same task
TV_BUDGET = 2.0


def budget_ratios(
    rms: Any, force_tv: Any, moment_tv: Any, ref_rms: Any, ref_force_tv: Any, ref_moment_tv: Any,
    budget: float = TV_BUDGET,
) -> np.ndarray:  # fmt: skip
    """Per task: RMS over the reference's RMS, times ``max(1, TV / (budget x reference TV))`` for the force
    and for the moment (docs/benchmark.md, "The score"). Within the budget it is the plain RMS ratio (a
    TV-capped RMS); beyond it, each doubling of the excess TV costs as much as a doubling of the error.
    A lost episode (an infinite RMS) gives infinity."""
    rms, ftv, mtv = (np.asarray(x, dtype=float) for x in (rms, force_tv, moment_tv))
    r_rms, r_ftv, r_mtv = (np.asarray(x, dtype=float) for x in (ref_rms, ref_force_tv, ref_moment_tv))
    with np.errstate(invalid="ignore", divide="ignore"):
        over_f = np.maximum(1.0, ftv / (budget * r_ftv))
        over_m = np.maximum(1.0, mtv / (budget * r_mtv))
        out = rms / r_rms * over_f * over_m
    return np.where(np.isfinite(rms), out, np.inf)


def budget_score(*args: Any, budget: float = TV_BUDGET) -> float:
    """The benchmark's smoothness-aware score: the geometric mean over tasks of :func:`budget_ratios`
    (so a 5 mm and a 50 cm task weigh alike); infinity if any episode lost a vehicle. Lower is better;
    the reference itself scores 1."""
    r = budget_ratios(*args, budget=budget)
    return float(np.exp(np.mean(np.log(r)))) if np.all(np.isfinite(r)) else float("inf")
