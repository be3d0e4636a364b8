"""The paper's distributed controllers (eqs. 10, 16, 17, 24) as observation -> action policies.

Per agent i, from its own observation only (docs/model.md §3)::

    s_i    = k1 [ (deg_i + b_i) e1_i - sum_j a_ij e1_j ] + e1_dot_i
    tau'_i = -k1 e1_dot_i + etaddot^d - beta0 * { sat(s_i / phi) | x_i }
    tau_i  = M_i J_i^-1 (tau'_i - Jdot_i v_i) + C_i(v_i) v_i + D_i(v_i) v_i

(the computed-torque form of ``[J B]^-1 (-A v + tau')``), using the
*nominal* vehicle model (``scenario.nominal``), which equals the plant unless a
model-uncertainty study sets it apart. The disturbance is not known to the
controller. Everything is per component of the 6-vector.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from auv_formation_env.dynamics import jacobian_dot, jacobian_inverse, state_derivative
from auv_formation_env.kernel import split_observation


def shunting_update(x: np.ndarray, s: np.ndarray, h: float, a: float, b: float, d: float) -> np.ndarray:
    """Exact solution over ``h`` of ``x' = -a x + (b - x) s+ - (d + x) s-`` for ``s`` held.

    The ODE is linear in x for fixed s with rate ``a + |s|``; forward Euler
    would need ``h < 2 / (a + |s|)`` (4.5 ms in the paper scenario) and leaves
    [-d, b] otherwise. This update is unconditionally stable and keeps x in
    [-d, b] (docs/model.md §4).
    """
    sp = np.maximum(s, 0.0)
    sm = np.maximum(-s, 0.0)
    lam = a + sp + sm
    x_inf = (b * sp - d * sm) / lam
    return x_inf + (x - x_inf) * np.exp(-lam * h)


_BLUEROV2_GAINS: dict[str, dict[str, float]] = {
    "conventional": {"k1": 2.0, "beta0": 4.0, "phi": 0.5},
    "bioinspired": {"k1": 2.0, "beta0": 4.0, "A": 4.0, "B": 2.0, "D": 2.0},
}
#: gains for the scenario presets whose vehicles are not the paper's, by scenario name: the paper's
#: (k1 = 10, beta0 = 100 or 10, B = D = 30) ask a 13.5 kg BlueROV2 Heavy for accelerations its thrusters
#: cannot give, and it tumbles. How these were chosen and what they give: docs/controllers.md.
SCENARIO_GAINS: dict[str, dict[str, dict[str, float]]] = {
    "square4_bluerov2_lawnmower": _BLUEROV2_GAINS,
    "ring6_bluerov2_helix": _BLUEROV2_GAINS,
}


def _gains(env: Any, law: str, given: dict[str, Any], paper: dict[str, float]) -> dict[str, float]:
    """The gains a controller uses: those given, else its scenario preset's (:data:`SCENARIO_GAINS`), else
    the paper's."""
    scenario = getattr(getattr(env, "unwrapped", env), "scenario", None)
    preset = SCENARIO_GAINS.get(getattr(scenario, "name", ""), {}).get(law, {})
    return {k: (given[k] if given.get(k) is not None else preset.get(k, v)) for k, v in paper.items()}


def _per_dof(value: Any, name: str) -> float | np.ndarray:
    """A gain: one number for every DOF (the paper's), or 6 (x, y, z, phi, theta, psi)."""
    arr = np.asarray(value, dtype=float)
    if arr.shape == ():
        return float(arr)
    if arr.shape != (6,) or not np.isfinite(arr).all():
        raise ValueError(f"{name} must be a number or 6 finite numbers (one per DOF), got {value!r}")
    return arr


class _ConsensusSMCBase:
    """Shared structure: sliding variable, computed torque, dict/array interfaces."""

    def __init__(self, env: Any, k1: float, beta0: float) -> None:
        base = getattr(env, "unwrapped", env)
        scenario = base.scenario
        self.k1 = _per_dof(k1, "k1")
        self.beta0 = _per_dof(beta0, "beta0")
        if np.any(self.k1 <= 0) or np.any(self.beta0 < 0):
            raise ValueError(f"need k1 > 0 and beta0 >= 0, got k1={k1}, beta0={beta0}")
        self.dt = float(scenario.dt)
        self.tau_max = float(scenario.tau_max)
        self.max_degree = max(scenario.graph.max_degree, 1)
        self.agents = list(getattr(base, "possible_agents", [f"auv_{i}" for i in range(scenario.n_agents)]))
        # the actuator interface of the env: force (the paper) or commanded acceleration, whose
        # inverse dynamics the env then applies (the same computed-torque step as below)
        task = getattr(base, "task", None)
        if getattr(task, "observation_type", "raw") != "raw":
            raise ValueError(
                f"{type(self).__name__} acts on the raw neighbour-local observation; this env has "
                f"observation_type={task.observation_type!r} (build it with observation_type='raw')"
            )
        self.action_type = getattr(task, "action_type", "force")
        if self.action_type == "thrusters":
            raise ValueError(
                f"{type(self).__name__} commands a generalized force (6 per agent), which the env allocates to the "
                "thrusters; this env has action_type='thrusters' (build it with action_type='force')"
            )
        if getattr(task, "action_mode", "absolute") != "absolute" or getattr(task, "observe_action", False):
            raise ValueError(
                f"{type(self).__name__} commands the force itself from the raw observation; this env has "
                f"action_mode={task.action_mode!r}, observe_action={task.observe_action!r} (build it with the defaults)"
            )
        self.accel_max = np.asarray(getattr(task, "accel_max", np.ones(6)), dtype=float)
        self._index = {a: i for i, a in enumerate(self.agents)}
        nominal = scenario.nominal
        self._mass = np.stack([v.mass_diag for v in nominal])  # [N, 6]
        packed = np.stack([v.packed() for v in nominal])
        self._packed = packed
        self.reset()

    # --- interface ----------------------------------------------------------
    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Clear internal state (none for the memoryless laws)."""

    def __call__(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Map the ParallelEnv's observation dict to an action dict (float32, in [-1, 1])."""
        names = list(observations)
        try:
            ids = np.array([self._index[a] for a in names], dtype=np.int64)
        except KeyError as exc:
            raise ValueError(f"unknown agent {exc.args[0]!r}; this policy controls {self.agents}") from None
        obs = np.stack([np.asarray(observations[a], dtype=float) for a in names])
        act = self.act(obs, ids)
        return {a: act[k].astype(np.float32) for k, a in enumerate(names)}

    def act(self, obs: np.ndarray, agent_ids: np.ndarray | None = None) -> np.ndarray:
        """Batched form: ``obs`` [..., N, D] (or [M, D] with ``agent_ids`` [M]) -> actions [..., 6].

        Row k's action depends on row k of ``obs`` (and its own internal state) only.
        """
        obs = np.asarray(obs, dtype=float)
        if agent_ids is None:
            if obs.ndim < 2 or obs.shape[-2] != len(self.agents):
                raise ValueError(f"obs must be [..., {len(self.agents)}, D] without agent_ids, got {obs.shape}")
            agent_ids = np.broadcast_to(np.arange(len(self.agents)), obs.shape[:-1])
        agent_ids = np.asarray(agent_ids)
        p = split_observation(obs, self.max_degree)
        nbrs = p["neighbours"]
        w = nbrs["weight"] * nbrs["mask"]
        deg = w.sum(axis=-1)
        sum_e1j = np.einsum("...k,...kj->...j", w, nbrs["e1"])
        e1, e1_dot = p["e1"], p["e1_dot"]
        s = self.k1 * ((deg + p["pinning"])[..., None] * e1 - sum_e1j) + e1_dot
        robust = self._robust(s, agent_ids)
        tau_prime = -self.k1 * e1_dot + p["ref_acc"] - self.beta0 * robust
        self.last_s = s
        nudot_cmd = self._body_acceleration(p["eta"], p["nu"], tau_prime)
        if self.action_type == "acceleration":
            return np.clip(nudot_cmd / self.accel_max, -1.0, 1.0)
        tau = self._computed_torque(p["eta"], p["nu"], nudot_cmd, agent_ids)
        return np.clip(tau / self.tau_max, -1.0, 1.0)

    # --- pieces ---------------------------------------------------------------
    @staticmethod
    def _body_acceleration(eta: np.ndarray, nu: np.ndarray, tau_prime: np.ndarray) -> np.ndarray:
        """v_dot_cmd = J^-1 (tau' - Jdot v): the body acceleration that gives eta_ddot = tau'."""
        jinv = jacobian_inverse(eta)
        jdot_v = np.einsum("...ij,...j->...i", jacobian_dot(eta, nu), nu)
        return np.einsum("...ij,...j->...i", jinv, tau_prime - jdot_v)

    def _computed_torque(self, eta: np.ndarray, nu: np.ndarray, nudot_cmd: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """tau = M (v_dot_cmd - v_dot_free), v_dot_free = -M^-1 (C(v) v + D(v) v)."""
        free = state_derivative(eta, nu, np.zeros_like(nu), self._packed[ids])[..., 6:]
        return self._mass[ids] * (nudot_cmd - free)

    def _robust(self, s: np.ndarray, ids: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class ConventionalSMC(_ConsensusSMCBase):
    """Conventional distributed SMC (paper eqs. 16-17).

    ``sat(s / phi)`` replaces ``sign(s)`` as in the paper's simulations
    (boundary layer ``phi``); ``phi=0`` (or ``switching="sign"``) gives the pure
    sign law. Defaults are the paper's gains ``k1 = 10, beta0 = 100``; the paper
    does not give phi (the reproduction uses ``phi = 1.0`` at ``h = 0.01 s``;
    see the README's chattering map for other values). On a scenario preset of
    :data:`SCENARIO_GAINS` (other vehicles) a gain not given is that preset's.
    """

    def __init__(
        self,
        env: Any,
        k1: float | None = None,
        beta0: float | None = None,
        phi: float | None = None,
        switching: str = "sat",
    ) -> None:
        g = _gains(
            env, "conventional", {"k1": k1, "beta0": beta0, "phi": phi}, {"k1": 10.0, "beta0": 100.0, "phi": 1.0}
        )
        k1, beta0, phi = g["k1"], g["beta0"], g["phi"]
        if switching not in ("sat", "sign"):
            raise ValueError(f"switching must be 'sat' or 'sign', got {switching!r}")
        if phi < 0:
            raise ValueError(f"phi must be >= 0, got {phi}")
        self.phi = float(phi)
        self.switching = "sign" if phi == 0 else switching
        super().__init__(env, k1, beta0)

    def _robust(self, s: np.ndarray, ids: np.ndarray) -> np.ndarray:
        if self.switching == "sign":
            return np.sign(s)
        return np.clip(s / self.phi, -1.0, 1.0)


class BioinspiredSMC(_ConsensusSMCBase):
    """Bioinspired SMC (paper eq. 24): a shunting neuron x_i per DOF replaces sign(s_i).

    ``x' = -A x + (B - x) s+ - (D + x) s-`` is advanced with the exact update of
    :func:`shunting_update` over the control period; the neuron starts at 0
    (``x0``). Defaults are the paper's ``k1 = 10, beta0 = 10, A = 100, B = D = 30``.
    The neuron is advanced with the newest ``s`` before it is used, so the
    robust term reacts without a period of delay.
    """

    def __init__(
        self,
        env: Any,
        k1: float | None = None,
        beta0: float | None = None,
        A: float | None = None,
        B: float | None = None,
        D: float | None = None,
        x0: float = 0.0,
    ) -> None:
        g = _gains(
            env, "bioinspired", {"k1": k1, "beta0": beta0, "A": A, "B": B, "D": D},
            {"k1": 10.0, "beta0": 10.0, "A": 100.0, "B": 30.0, "D": 30.0},
        )  # fmt: skip
        k1, beta0, A, B, D = g["k1"], g["beta0"], g["A"], g["B"], g["D"]
        if A <= 0 or B < 0 or D < 0:
            raise ValueError(f"need A > 0 and B, D >= 0, got A={A}, B={B}, D={D}")
        self.A, self.B, self.D, self.x0 = float(A), float(B), float(D), float(x0)
        super().__init__(env, k1, beta0)

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Neurons back to ``x0``: all of them, or (batched use) those of ``env_ids``."""
        if env_ids is None or getattr(self, "_x_batch", None) is None:
            self._x_agents: np.ndarray | None = None
            self._x_batch: np.ndarray | None = None
        else:
            self._x_batch[np.asarray(env_ids)] = self.x0

    def _robust(self, s: np.ndarray, ids: np.ndarray) -> np.ndarray:
        if ids.ndim == 1:  # one fleet (dict interface): one neuron vector per agent id
            if self._x_agents is None:
                self._x_agents = np.full((len(self.agents), 6), self.x0)
            x = shunting_update(self._x_agents[ids], s, self.dt, self.A, self.B, self.D)
            self._x_agents[ids] = x
        else:  # batched fleets [..., N, 6]
            prev = self._x_batch
            if prev is None or prev.shape != s.shape:
                prev = np.full(s.shape, self.x0)
            x = shunting_update(prev, s, self.dt, self.A, self.B, self.D)
            self._x_batch = x
        return x

    @property
    def neurons(self) -> np.ndarray | None:
        """Shunting state per agent [N, 6] (dict interface), or None before the first call."""
        return self._x_agents


class ZeroPolicy:
    """Applies no force: the baseline every controller must beat."""

    def __init__(self, env: Any) -> None:
        base = getattr(env, "unwrapped", env)
        self.agents = list(base.possible_agents)

    def reset(self) -> None:
        pass

    def __call__(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: np.zeros(6, dtype=np.float32) for a in observations}

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Batched form: obs [..., N, D] -> zeros [..., N, 6]."""
        return np.zeros(np.shape(obs)[:-1] + (6,))


#: the reference policies by name (the studies' and make_policy's names)
REFERENCE: dict[str, Any] = {
    "bioinspired": BioinspiredSMC,
    "smc": ConventionalSMC,  # phi = 1.0: the paper's reproduction setting (or its preset's, SCENARIO_GAINS)
    "smc_phi3": lambda env: ConventionalSMC(env, phi=3.0),
    "zero": ZeroPolicy,
}
