"""Batched multi-AUV simulator: state arrays and a physics step, no RL concepts.

``FormationSim`` holds ``B`` independent copies of one scenario's fleet
(``eta, nu: [B, N, 6]``, ``t: [B]``) and advances them with the compiled RK4
kernel of :mod:`auv_formation_env.physics.dynamics`. Every environment in this
package (PettingZoo, Gymnasium, vector, SB3) runs on it; the single env is
simply ``B = 1``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numba
import numpy as np

from .._fields import check_threads, short
from ..physics.allocation import ALLOCATION_MOMENT_WEIGHT, ALLOCATION_MU, allocate, allocation_arrays
from ..physics.dynamics import (
    PARAM_SIZE,
    pose_rates,
    rk4_step,
    rk4_step_restoring,
    rk4_step_threaded,
    rk4_step_thrusters,
    rk4_step_thrusters_threaded,
)
from ..scenarios.scenario import Scenario


def run_kernel(serial: Any, threaded: Any, args: tuple[Any, ...], num_envs: int, threads: int) -> None:
    """``serial(*args)``, or with several threads and fleets ``threaded(*args, chunks)``: the fleets split
    into ``4 x threads`` contiguous ranges on numba's threads (bit-identical results either way)."""
    if threads > 1 and num_envs > 1:
        numba.set_num_threads(threads)
        threaded(*args, min(num_envs, 4 * threads))
    else:
        serial(*args)


_NOTICE_GIVEN = False


def _uncached(kernels: tuple[Any, ...]) -> bool:
    """Whether one of ``kernels`` (numba dispatchers) has no cache index yet: its first call compiles.
    Only numba's default cache (``__pycache__`` beside the source) is checked."""
    if numba.config.CACHE_DIR:
        return False
    for k in kernels:
        py = getattr(k, "py_func", k)
        code = py.__code__
        folder = Path(code.co_filename).parent / "__pycache__"
        name = f"{py.__module__.rsplit('.', 1)[-1]}.{py.__name__}-{code.co_firstlineno}.*.nbi"
        if not any(folder.glob(name)):
            return True
    return False


def compile_notice(kernels: tuple[Any, ...]) -> None:
    """One line on stderr, once per process, when a kernel a new simulator needs compiles on first use: a
    library user's first ``gym.make`` and steps otherwise sit in numba's compiler for 15 s to minutes with
    no word. ``AUV_FORMATION_QUIET=1`` silences it."""
    global _NOTICE_GIVEN
    if _NOTICE_GIVEN or os.environ.get("AUV_FORMATION_QUIET") or not _uncached(kernels):
        return
    _NOTICE_GIVEN = True
    print(
        "auv_formation_env: compiling the simulation kernels for this configuration (first use on this machine, "
        "15 s to a few minutes; cached afterwards) ...",
        file=sys.stderr,
        flush=True,
    )


class FormationSim:
    """B copies of a scenario's fleet, stepped together.

    Args:
        scenario: the task definition.
        num_envs: batch size B.
        threads: numba threads the fleets are split over (1: one core; results are
            bit-identical for any count, each fleet's arithmetic being the same).

    ``current`` [B, 3] is each fleet's Earth-frame current. A scenario without one (no
    ``conditions.current`` and no ``current_variation``) steps with kernels that read none, and its
    ``current`` is read-only, so that a write cannot be silently ignored; give the scenario a current
    to set one per fleet.
    """

    def __init__(self, scenario: Scenario, num_envs: int = 1, threads: int = 1) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {short(num_envs)}")
        self.scenario = scenario
        self.num_envs = B = int(num_envs)
        self.n_agents = N = scenario.n_agents
        self.eta = np.zeros((B, N, 6))
        self.nu = np.zeros((B, N, 6))
        self.eta_dot = np.zeros((B, N, 6))  # J(eta) nu, kept consistent with (eta, nu)
        # Earth-frame ocean current, held over each step (the mean; ConditionState adds any variation)
        self.current = np.tile(np.asarray(scenario.conditions.current, dtype=float), (B, 1))
        cond = scenario.conditions
        self._still_water = not (any(cond.current) or cond.current_variation > 0)
        if self._still_water:  # (its kernels read no current: a write would be ignored, so it is refused)
            self.current.flags.writeable = False
        self.t = np.zeros(B)
        packed = np.stack([v.packed() for v in scenario.vehicles])
        # homogeneous over the batch: a stride-0 view, no copy (per-env plants use set_params)
        self.params = np.broadcast_to(packed, (B, N, PARAM_SIZE))
        #: whether any vehicle has restoring forces g(eta) (the RK4 kernel's compiled specialisation)
        self.restoring = bool(np.any(packed[:, 27:31]))
        self.dist = scenario.disturbance.table(N)
        self.d_extra = np.zeros((B, N, 6))
        self.dt = float(scenario.dt)
        self.substeps = int(scenario.substeps)
        self.threads = check_threads(threads)
        self._setup_thrusters(scenario, B, N)
        from . import kernel

        step = (
            (rk4_step_thrusters, kernel.step_ideal_thrusters)
            if self.n_thrusters
            else (rk4_step_restoring if self.restoring else rk4_step, kernel.step_ideal)
        )
        compile_notice((*step, kernel.evaluate))

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickled or copied: numpy does not carry an array's read-only flag, so set it again."""
        self.__dict__.update(state)
        if self._still_water:
            self.current.flags.writeable = False

    @property
    def kernel_current(self) -> np.ndarray | None:
        """The current as the RK4 kernels take it: None in still water (no mean current, no variation),
        which selects kernels without the current's code (compiled apart, in about 40 % less time)."""
        return None if self._still_water else self.current

    #: the allocation's weighting (:data:`~auv_formation_env.physics.allocation.ALLOCATION_MU`, ``..._MOMENT_WEIGHT``)
    ALLOCATION_MU = ALLOCATION_MU
    ALLOCATION_MOMENT_WEIGHT = ALLOCATION_MOMENT_WEIGHT

    def _setup_thrusters(self, scenario: Scenario, B: int, N: int) -> None:
        """The thrusters' arrays (every vehicle of a scenario has the same number m of them, or none):
        the allocation's (:func:`~auv_formation_env.physics.allocation.allocation_arrays`), the lag's
        per-substep decay factors, and the state: thrust, its command and the generalized force it gives."""
        vehicles = scenario.vehicles
        self.n_thrusters = M = vehicles[0].n_thrusters
        if not M:
            return
        arrays = allocation_arrays(vehicles)
        self.alloc, self.alloc_weighted, self.alloc_pinv, self.alloc_hess = arrays[:4]
        self.thrust_lo, self.thrust_hi = arrays[4:]
        T = np.stack([[t.time_constant for t in v.thrusters] for v in vehicles])
        h = self.dt / self.substeps
        with np.errstate(divide="ignore"):  # T = 0: the thrust is its command (exp(-inf) = 0)
            self.thrust_decay = np.ascontiguousarray(np.stack([np.exp(-0.5 * h / T), np.exp(-h / T)], axis=-1))
        self.thrust = np.zeros((B, N, M))
        self.thrust_cmd = np.zeros((B, N, M))
        self.tau_achieved = np.zeros((B, N, 6))
        self.unmet = np.zeros((B, N, 6), dtype=bool)

    def set_params(self, env_id: int, packed: np.ndarray) -> None:
        """Give environment ``env_id`` its own plant parameters ([N, P] packed)."""
        if not self.params.flags.writeable:
            self.params = self.params.copy()
        self.params[env_id] = packed
        self.restoring = self.restoring or bool(np.any(np.asarray(packed)[..., 27:31]))

    def set_state(self, env_id: int, eta: np.ndarray, nu: np.ndarray, t: float = 0.0) -> None:
        self.eta[env_id] = eta
        self.nu[env_id] = nu
        self.t[env_id] = t
        pose_rates(self.eta[env_id], self.nu[env_id], self.eta_dot[env_id])
        if self.n_thrusters:  # thrusters at rest
            self.thrust[env_id] = 0.0
            self.thrust_cmd[env_id] = 0.0
            self.tau_achieved[env_id] = 0.0

    def allocate(self, tau: np.ndarray) -> np.ndarray:
        """The thrust command [B, N, M] for the generalized forces ``tau`` [B, N, 6]
        (:func:`~auv_formation_env.physics.allocation.allocate`), kept as ``thrust_cmd``; ``unmet`` [B, N, 6] marks the
        components the thrusters cannot give."""
        allocate(
            tau, self.alloc, self.alloc_weighted, self.alloc_pinv, self.alloc_hess, self.thrust_lo, self.thrust_hi,
            self.thrust_cmd, self.unmet,
        )  # fmt: skip
        return self.thrust_cmd

    def step_thrust(self, command: np.ndarray, lead: np.ndarray | None = None, lead_substeps: int = 0) -> None:
        """Hold the thrust ``command`` [B, N, M] (within the limits) for one control period: each thrust
        follows it with its lag; ``tau_achieved`` is the generalized force at the end of the period.
        With ``lead`` and ``lead_substeps`` > 0 (an actuator delay that is not a whole number of control
        periods), the period's first ``lead_substeps`` physics substeps hold ``lead`` instead.
        ``thrust`` and ``tau_achieved`` are fresh arrays after each step (never written again: a step's
        infos hold them without a copy)."""
        t0 = self.t.copy() if lead_substeps else None
        for cmd, dt, substeps in self._segments(command, lead, lead_substeps):
            if cmd is not self.thrust_cmd:
                self.thrust_cmd[...] = cmd
            thr = self.thruster_arrays()
            args = (self.eta, self.nu, self.eta_dot, self.t, thr, self.params, self.dist, self.d_extra,
                    self.kernel_current)  # fmt: skip
            run_kernel(rk4_step_thrusters, rk4_step_thrusters_threaded, (*args, dt, substeps), self.num_envs,
                       self.threads)  # fmt: skip
            self.thrust, self.tau_achieved = thr[5], thr[4]
            self.t += dt
        if t0 is not None:  # (the pieces' sum may differ from dt in the last bit)
            self.t[...] = t0 + self.dt

    def _segments(
        self, hold: np.ndarray, lead: np.ndarray | None, lead_substeps: int
    ) -> list[tuple[np.ndarray, float, int]]:
        """The control period as (input, duration, substeps) pieces: all of it holding ``hold``, or the
        first ``lead_substeps`` substeps holding ``lead`` and the rest ``hold`` (each piece's substep is the
        period's own, dt / substeps)."""
        if lead is None or lead_substeps <= 0:
            return [(hold, self.dt, self.substeps)]
        h = self.dt / self.substeps
        return [(lead, h * lead_substeps, lead_substeps), (hold, h * (self.substeps - lead_substeps),
                                                          self.substeps - lead_substeps)]  # fmt: skip

    def detach_thrust(self) -> None:
        """Copy ``thrust`` and ``tau_achieved`` before writing into them (a reset): the current arrays
        may be held by the last step's infos."""
        if self.n_thrusters:
            self.thrust, self.tau_achieved = self.thrust.copy(), self.tau_achieved.copy()

    def thruster_arrays(self) -> tuple[np.ndarray, ...]:
        """The RK4 kernel's thruster tuple for one step: (alloc, decay, thrust now, command, a fresh array
        for the force at the end, a fresh one for the thrust at the end); the caller makes the last two
        ``tau_achieved`` and ``thrust`` after the kernel."""
        return (
            self.alloc, self.thrust_decay, self.thrust, self.thrust_cmd, np.empty_like(self.tau_achieved),
            np.empty_like(self.thrust),
        )  # fmt: skip

    def step(self, tau: np.ndarray, lead: np.ndarray | None = None, lead_substeps: int = 0) -> None:
        """Hold ``tau`` [B, N, 6] (already saturated) for one control period; with thrusters, ``tau`` is
        what the thrusters are asked for (:meth:`allocate`), and their thrust is what acts. ``lead`` and
        ``lead_substeps``: the period's first substeps hold ``lead`` (:meth:`step_thrust`)."""
        if self.n_thrusters:
            first = None if lead is None or lead_substeps <= 0 else self.allocate(lead).copy()
            self.step_thrust(self.allocate(tau), first, lead_substeps)
            return
        t0 = self.t.copy() if lead_substeps else None
        for force, dt, substeps in self._segments(tau, lead, lead_substeps):
            args = (self.eta, self.nu, self.eta_dot, self.t, force, self.params, self.dist, self.d_extra,
                    self.kernel_current)  # fmt: skip
            if self.threads > 1 and self.num_envs > 1:
                args_t = (*args, dt, substeps, self.restoring)
                run_kernel(rk4_step, rk4_step_threaded, args_t, self.num_envs, self.threads)
            else:
                (rk4_step_restoring if self.restoring else rk4_step)(*args, dt, substeps)
            self.t += dt
        if t0 is not None:
            self.t[...] = t0 + self.dt

    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Formation-centre reference (pose, velocity, acceleration), each [B, 6], at ``t``."""
        return self.scenario.trajectory(self.t)
