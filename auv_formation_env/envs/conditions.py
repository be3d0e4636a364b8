"""The batched runtime of a scenario's imperfect conditions (:mod:`auv_formation_env.scenarios.conditions`
describes them and what each one does): the draws, the held loads and currents, the measurement noise, the
delayed and lost messages, the actuator rate limit and the actuator delay line, per environment from its own seeded generator."""

from __future__ import annotations

import numpy as np

from ..physics.dynamics import pose_rates
from ..scenarios.conditions import Conditions
from ..scenarios.consensus import consensus_errors
from .core import FormationSim


def _gauss_markov_step(x: np.ndarray, sigma: float, tc: float, dt: float, w: np.ndarray) -> np.ndarray:
    """Exact discretisation of dx = -x/tc dt + noise with stationary std ``sigma``."""
    a = np.exp(-dt / tc)
    return a * x + sigma * np.sqrt(1.0 - a * a) * w


class ConditionState:
    """Batched runtime of a scenario's :class:`Conditions` (B environments, N agents).

    The task calls :meth:`reset` for environments it resets, :meth:`before_step`
    with the commanded forces before each physics step and :meth:`observe` after
    it. With every condition off each call is a no-op.
    """

    def __init__(self, conditions: Conditions, sim: FormationSim, nbr_idx: np.ndarray, nbr_w: np.ndarray) -> None:
        self.c = conditions
        self.sim = sim
        self.B, self.N = sim.num_envs, sim.n_agents
        self.dt = sim.dt
        self.nbr_idx, self.nbr_w = nbr_idx, nbr_w
        self.K = nbr_idx.shape[1]
        c = conditions
        self._stochastic_env = bool(c.current_variation or c.random_force or c.random_moment)
        self._gm_current = np.zeros((self.B, 3))
        self._gm_force = np.zeros((self.B, self.N, 6))
        self._force_sigma = np.array([c.random_force] * 3 + [c.random_moment] * 3)
        self._noise_sigma = np.array([c.noise_position] * 3 + [c.noise_attitude] * 3 + [c.noise_velocity] * 6)
        self._noisy = bool(np.any(self._noise_sigma > 0))
        self.prev_tau = np.zeros((self.B, self.N, 6))
        D = c.delay_steps + 1
        self._depth = D
        self._msg_pose = np.zeros((D, self.B, self.N, 12))  # shared (eta, eta_dot) history
        self._msg_e1 = np.zeros((D, self.B, self.N, 6))  # shared e1 history
        self._recv = np.zeros((self.B, self.N, self.K, 18))  # last received (eta, eta_dot, e1) per slot
        self._slot_ok = nbr_idx >= 0
        self._safe_idx = np.where(self._slot_ok, nbr_idx, 0)
        self._fresh = np.ones(self.B, dtype=bool)  # env has just been reset: fill its buffers
        # the actuator delay line: d substeps = q whole control periods and r substeps more; a ring of
        # the last q + 2 commands (allocated at the first command, whose width it takes: 6 or M thrusters)
        self.delay_substeps = c.actuator_delay_substeps(self.dt, sim.substeps)
        self._delay_q, self._delay_r = divmod(self.delay_substeps, sim.substeps)
        self._line: np.ndarray | None = None
        self._line_k = 0
        #: nothing to do at a step: no random process, no rate limit, ideal sensing and communication
        #: (a constant current and per-env plant parameters live in the simulator's arrays)
        self.passes_through = not (
            self._stochastic_env or c.rate_limit > 0 or c.affects_observations or self.delay_substeps
        )
        if c.model_uncertainty > 0:  # the plants a reset may draw must be valid vehicles: checked at the extremes
            for i, v in enumerate(sim.scenario.vehicles):
                for factor in (1 - c.model_uncertainty, 1 + c.model_uncertainty):
                    try:
                        v.scaled(np.full(5, factor))
                    except ValueError as exc:
                        raise ValueError(
                            f"conditions.model_uncertainty = {c.model_uncertainty:g} scales vehicle {i}'s parameters "
                            f"by up to {factor:g}, beyond a limit ({exc})"
                        ) from None

    # ------------------------------------------------------------------
    def reset(self, b: int, rng: np.random.Generator) -> None:
        """Start environment ``b``'s episode: draw its plant and its processes' initial values."""
        c = self.c
        sc = self.sim.scenario
        if c.model_uncertainty > 0:
            f = c.model_uncertainty
            packed = np.stack([v.scaled(rng.uniform(1 - f, 1 + f, 5)).packed() for v in sc.vehicles])
            self.sim.set_params(b, packed)
        if c.current_variation > 0:
            self._gm_current[b] = c.current_variation * rng.standard_normal(3)
        if c.random_force or c.random_moment:
            self._gm_force[b] = rng.standard_normal((self.N, 6))  # unit variance; scaled per axis when applied
        self._apply_env(b)
        self.prev_tau[b] = 0.0
        if self._line is not None:  # nothing in flight: the actuators start from zero force
            self._line[:, b] = 0.0
        self._fresh[b] = True

    def _apply_env(self, ids: int | slice) -> None:
        """Write the processes' current values into the simulator for env(s) ``ids``."""
        if self.c.current_variation > 0:
            self.sim.current[ids] = np.asarray(self.c.current) + self._gm_current[ids]
        if self.c.random_force or self.c.random_moment:
            self.sim.d_extra[ids] = self._gm_force[ids] * self._force_sigma

    def before_step(self, tau: np.ndarray, rngs: list[np.random.Generator]) -> np.ndarray:
        """Advance the slowly varying processes; return the force the actuators deliver."""
        c = self.c
        if self._stochastic_env:
            # one draw per env from its own generator (reproducible per env); the update is batched
            w = np.stack([rngs[b].standard_normal(3 + self.N * 6) for b in range(self.B)])
            if c.current_variation > 0:
                self._gm_current = _gauss_markov_step(
                    self._gm_current, c.current_variation, c.current_time_constant, self.dt, w[:, :3]
                )
            if c.random_force or c.random_moment:
                self._gm_force = _gauss_markov_step(
                    self._gm_force, 1.0, c.random_time_constant, self.dt, w[:, 3:].reshape(self.B, self.N, 6)
                )
            self._apply_env(slice(None))
        if c.rate_limit > 0:
            step = c.rate_limit * self.dt
            tau = self.prev_tau + np.clip(tau - self.prev_tau, -step, step)
            self.prev_tau = tau.copy()  # private: the returned array is handed out in infos
        return tau

    def delay(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, int]:
        """The actuator delay line: push this period's ``command`` [B, N, W] (the generalized force, or the
        thrust commands where there are thrusters) and return what the actuators receive over the period:
        ``(hold, lead, lead_substeps)``, the period's first ``lead_substeps`` substeps holding ``lead`` (the
        command one period older) and the rest ``hold`` (:meth:`FormationSim.step`). Without a delay:
        ``(command, None, 0)``."""
        if not self.delay_substeps:
            return command, None, 0
        q, r = self._delay_q, self._delay_r
        if self._line is None or self._line.shape[-1] != command.shape[-1]:
            self._line = np.zeros((q + 2, *command.shape))
        n = len(self._line)
        k = self._line_k
        self._line[k % n] = command
        self._line_k = k + 1
        hold = self._line[(k - q) % n].copy()
        return hold, (self._line[(k - q - 1) % n].copy() if r else None), r

    # ------------------------------------------------------------------
    def observe(
        self,
        steps: np.ndarray,
        ref_pose: np.ndarray,
        ref_vel: np.ndarray,
        offsets: np.ndarray,
        pinning: np.ndarray,
        mask: np.ndarray,
        rngs: list[np.random.Generator],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What each agent knows: (eta, nu, e1, e1_dot) as measured/computed locally, and the
        received neighbour data [B, N, K, 18] = (eta_j, eta_dot_j, e1_j) per slot."""
        sim = self.sim
        B, N = self.B, self.N
        eta, nu = sim.eta.copy(), sim.nu.copy()
        ids = np.flatnonzero(mask)
        lost = np.zeros((B, N, self.K), dtype=bool)
        # per-env generators, in the same order for each env (noise, then losses); the rest is batched
        if self._noisy and len(ids):
            n = np.stack([rngs[b].standard_normal((N, 12)) for b in ids]) * self._noise_sigma
            eta[ids] += n[..., :6]
            nu[ids] += n[..., 6:]
        if self.c.packet_loss > 0:
            draw = [b for b in ids if not self._fresh[b]]
            if draw:
                lost[draw] = np.stack([rngs[b].random((N, self.K)) for b in draw]) < self.c.packet_loss
        if self._noisy:  # the pose rates the vehicle computes from its measurement
            eta_dot = np.empty_like(eta)
            pose_rates(eta.reshape(-1, 6), nu.reshape(-1, 6), eta_dot.reshape(-1, 6))
        else:  # read only below
            eta_dot = sim.eta_dot
        D = self._depth
        slot_now = steps % D
        slot_old = (steps - self.c.delay_steps) % D
        fresh = self._fresh & mask
        take = self._slot_ok[None] & ~lost & mask[:, None, None]
        j = self._safe_idx
        bi = np.arange(B)
        # 1) share (eta, eta_dot); a freshly reset env fills its whole history with the first message
        msg = np.concatenate([eta, eta_dot], -1)
        self._msg_pose[slot_now[mask], ids] = msg[ids]
        if fresh.any():
            self._msg_pose[:, fresh] = msg[fresh]
        old_pose = self._msg_pose[slot_old, bi]  # [B, N, 12]
        self._recv[..., :12] = np.where(take[..., None], old_pose[:, j], self._recv[..., :12])
        # 2) each agent's consensus errors (the one implementation, eq. 2) from its measurement and what it received
        e1, e1_dot, formation_error = np.zeros_like(eta), np.zeros_like(eta), np.empty_like(eta)
        consensus_errors(
            eta,
            ref_pose,
            ref_vel,
            offsets,
            self.nbr_idx,
            self.nbr_w,
            pinning,
            mask,
            eta_dot,
            formation_error,
            e1,
            e1_dot,
            self._recv,
            True,
        )
        # 3) share e1 (same packets, same losses)
        self._msg_e1[slot_now[mask], ids] = e1[ids]
        if fresh.any():
            self._msg_e1[:, fresh] = e1[fresh]
        old_e1 = self._msg_e1[slot_old, bi]
        self._recv[..., 12:] = np.where(take[..., None], old_e1[:, j], self._recv[..., 12:])
        self._fresh[mask] = False
        return eta, nu, e1, e1_dot, self._recv
