"""Batched multi-AUV simulator: state arrays and a physics step, no RL concepts.

``FormationSim`` holds ``B`` independent copies of one scenario's fleet
(``eta, nu: [B, N, 6]``, ``t: [B]``) and advances them with the compiled RK4
kernel of :mod:`auv_formation_env.dynamics`. Every environment in this
package (PettingZoo, Gymnasium, vector, SB3) runs on it; the single env is
simply ``B = 1``.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from ._fields import check_threads, short
from .dynamics import PARAM_SIZE, pose_rates, rk4_step, rk4_step_restoring, rk4_step_threaded
from .scenario import Scenario


def run_kernel(serial: Any, threaded: Any, args: tuple[Any, ...], num_envs: int, threads: int) -> None:
    """``serial(*args)``, or with several threads and fleets ``threaded(*args, chunks)``: the fleets split
    into ``4 x threads`` contiguous ranges on numba's threads (bit-identical results either way)."""
    if threads > 1 and num_envs > 1:
        numba.set_num_threads(threads)
        threaded(*args, min(num_envs, 4 * threads))
    else:
        serial(*args)


class FormationSim:
    """B copies of a scenario's fleet, stepped together.

    Args:
        scenario: the task definition.
        num_envs: batch size B.
        threads: numba threads the fleets are split over (1: one core; results are
            bit-identical for any count, each fleet's arithmetic being the same).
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

    def step(self, tau: np.ndarray) -> None:
        """Hold ``tau`` [B, N, 6] (already saturated) for one control period."""
        args = (self.eta, self.nu, self.eta_dot, self.t, tau, self.params, self.dist, self.d_extra, self.current)
        if self.threads > 1 and self.num_envs > 1:
            args_t = (*args, self.dt, self.substeps, self.restoring)
            run_kernel(rk4_step, rk4_step_threaded, args_t, self.num_envs, self.threads)
        else:
            (rk4_step_restoring if self.restoring else rk4_step)(*args, self.dt, self.substeps)
        self.t += self.dt

    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Formation-centre reference (pose, velocity, acceleration), each [B, 6], at ``t``."""
        return self.scenario.trajectory(self.t)
