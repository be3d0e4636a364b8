"""What each vehicle of the SMCs' observer forms estimates from its own measurements and commands: the
force its actuators apply (:class:`AppliedForce`), the current and the rest of the disturbance
(:class:`CurrentObserver`), and the lead ahead of its thrusters' lag (:class:`LeadFilter`).

docs/controllers.md ("Observer", "The observer form on the real vehicle") derives each piece and gives
the figures. Nothing here reads the true current, the true applied force or another vehicle's state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from auv_formation_env.physics.allocation import allocate, allocation_arrays
from auv_formation_env.physics.dynamics import rotation_matrix, state_derivative

#: the speed [m/s] below which the current estimate's damping slope is taken at this speed
MIN_SLOPE_SPEED = 0.1
#: the observer forms' lead on the force ahead of the thrusters' lag (``lag_lead``): the share of the
#: command that brings the estimated applied force to the wanted one within one control period (1: all of
#: it, the exact inverse of the modelled first-order lag over a period; 0: none, the observer form of 0.10)
LAG_LEAD = 1.0


class AppliedForce:
    """Each vehicle's model of the force its actuators apply, from its own commands [..., 6].

    * ``thrusters=False`` (0.11-0.15's observer forms): the command clipped at tau_max, lagged by the
      largest thruster time constant on the generalized force;
    * ``thrusters=True``: the command clipped at tau_max, allocated to the vehicle's own thrusters within
      their limits (the allocation the vehicle runs, :func:`~auv_formation_env.physics.allocation.allocate`,
      so a saturated thruster is in the model), each thrust lagged by its own time constant, and
      ``tau_hat = A thrust_hat``;
    * ``delay`` control periods: the command reaches the model that many periods late (a known actuator
      delay, rounded to periods).
    """

    def __init__(self, nominal: list[Any], dt: float, tau_max: float, delay: int = 0, thrusters: bool = False) -> None:
        self.dt, self.tau_max, self.delay = float(dt), float(tau_max), int(delay)
        lags = [t.time_constant for v in nominal for t in v.thrusters]
        lag = max(lags, default=0.0)
        #: the share of a held command a lag of the largest time constant reaches in one period
        self.lag_gain = 1.0 - np.exp(-dt / lag) if lag > 0 else 1.0
        self.thrusters = bool(thrusters and nominal[0].n_thrusters)
        if self.thrusters:
            self.arrays = allocation_arrays(nominal)
            T = np.array([[t.time_constant for t in v.thrusters] for v in nominal])
            with np.errstate(divide="ignore"):
                self.decay = np.exp(-dt / T)  # [N, M] per control period (T = 0: the thrust is its command)

    def width(self) -> int:
        """What the delay line carries per vehicle: the thrust commands, or the generalized force."""
        return self.arrays[0].shape[-1] if self.thrusters else 6

    def reset_rows(self, st: dict[str, np.ndarray], rows: Any) -> None:
        """Nothing applied and nothing in flight for ``rows`` of the state ``st``."""
        st["tau"][rows] = 0.0
        if "lagged" in st:
            st["lagged"][rows] = 0.0
        if "line" in st:
            st["line"][:, rows] = 0.0
        if "thrust" in st:
            st["thrust"][rows] = 0.0

    def commanded(self, st: dict[str, np.ndarray], tau: np.ndarray, ids: np.ndarray) -> None:
        """Advance the model by one period with the new command ``tau`` [..., 6] of vehicles ``ids``."""
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        if not self.thrusters and not self.delay:  # 0.11-0.15's form, the same expression
            st["tau"] = st["tau"] + self.lag_gain * (tau - st["tau"])
            return
        # the lag alone, with no delay and no allocation: what the 0.15 lead inverts
        st["lagged"] = st.get("lagged", np.zeros(tau.shape)) + self.lag_gain * (tau - st.get("lagged", 0.0))
        u = self._thrust_command(tau, ids) if self.thrusters else tau
        if self.delay:
            if "line" not in st or st["line"].shape[1:] != u.shape:
                st["line"], st["k"] = np.zeros((self.delay, *u.shape)), np.zeros((), dtype=np.int64)
            k = int(st["k"]) % self.delay
            u, st["line"][k] = st["line"][k].copy(), u
            st["k"] = st["k"] + 1
        if not self.thrusters:
            st["tau"] = st["tau"] + self.lag_gain * (u - st["tau"])
            return
        thrust = st.get("thrust")
        if thrust is None or thrust.shape != u.shape:
            thrust = np.zeros(u.shape)
        decay = self.decay[ids]
        st["thrust"] = u + (thrust - u) * decay
        st["tau"] = np.einsum("...kj,...j->...k", self.arrays[0][ids], st["thrust"])

    def in_flight(self, st: dict[str, np.ndarray], ids: np.ndarray) -> list[np.ndarray]:
        """The force the model applies over each of the next ``delay`` periods [..., 6], from the commands
        already in the delay line (oldest first); the state is not changed."""
        if "line" not in st:
            return [st["tau"]] * self.delay
        k, out, tau = int(st["k"]), [], st["tau"]
        thrust = st.get("thrust")
        for j in range(self.delay):
            u = st["line"][(k + j) % self.delay]
            if self.thrusters:
                thrust = u + ((np.zeros(u.shape) if thrust is None else thrust) - u) * self.decay[ids]
                tau = np.einsum("...kj,...j->...k", self.arrays[0][ids], thrust)
            else:
                tau = tau + self.lag_gain * (u - tau)
            out.append(tau)
        return out

    def _thrust_command(self, tau: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """The vehicle's allocation of ``tau`` [..., 6] to its thrusters (rows flattened for the kernel)."""
        flat_ids = np.broadcast_to(ids, tau.shape[:-1]).reshape(-1)
        rows = np.ascontiguousarray(tau.reshape(1, -1, 6))
        key = flat_ids.tobytes()  # (the rows' vehicles rarely change: gathered once for them)
        if getattr(self, "_gathered_key", None) != key:
            self._gathered = tuple(np.ascontiguousarray(a[flat_ids]) for a in self.arrays)
            self._gathered_key = key
        alloc, weighted, pinv, hess, lo, hi = self._gathered
        command = np.empty((1, rows.shape[1], alloc.shape[-1]))
        unmet = np.empty((1, rows.shape[1], 6), dtype=bool)
        allocate(rows, alloc, weighted, pinv, hess, lo, hi, command, unmet)
        return command.reshape(*tau.shape[:-1], alloc.shape[-1])


class LeadFilter:
    """A bounded lead ahead of a first-order actuator lag: ``(T s + 1) / (T_f s + 1)`` in discrete form.

    With the lag's per-period gain ``g = 1 - exp(-h / T)`` and ``g_f = 1 - exp(-h / T_f)``, the output
    is ``y = x + (g_f / g) (u - x)`` and the state ``x`` (the filter's copy of what the lag makes of its
    output) moves by ``g_f (u - x)``: a lag fed ``y`` gives ``u`` through the faster lag ``T_f``. Its
    gain from ``u`` to ``y`` rises from 1 at DC to at most about ``(g_f / g) (1 + g_f / (2 - g_f))`` at
    the Nyquist rate (:meth:`gain`); ``T_f = T / 3`` keeps it below 3 at 50 Hz and ``T`` = 0.15 s.
    The state starts at the first input, so a step at the start is not led.
    """

    def __init__(self, dt: float, lag: float, lead_time: float) -> None:
        g = 1.0 - np.exp(-dt / lag) if lag > 0 else 1.0
        g_f = 1.0 - np.exp(-dt / lead_time) if lead_time > 0 else 1.0
        self.ratio, self.g_f = g_f / g, g_f
        self.state: dict[str, np.ndarray] = {}

    def reset(self, key: str | None = None, rows: Any = None) -> None:
        """Forget every state, or (batched use) that of the fleets ``rows`` of ``key``: each starts again
        at its next input."""
        if key is None:
            self.state = {}
        elif key in self.state and rows is not None:
            self.state[key][np.asarray(rows)] = np.nan

    def __call__(self, key: str, u: np.ndarray) -> np.ndarray:
        x = self.state.get(key)
        x = u.copy() if x is None or x.shape != u.shape else np.where(np.isnan(x), u, x)
        y = x + self.ratio * (u - x)
        self.state[key] = x + self.g_f * (u - x)
        return y

    def gain(self, omega_h: np.ndarray) -> np.ndarray:
        """|y / u| at the normalised frequencies ``omega_h`` = omega h in [0, pi] (the analytic response)."""
        z = np.exp(1j * np.asarray(omega_h, dtype=float))
        x_over_u = self.g_f / (z - 1.0 + self.g_f)
        return np.abs(self.ratio + (1.0 - self.ratio) * x_over_u)


class CurrentObserver:
    """Each vehicle's estimate of the ocean current and of the rest of the generalized disturbance, from
    its own measured pose and velocity and the force it commanded (never the true current).

    The vehicle model with a current is ``M v_dot = tau - n(eta, v_r) + d``, where ``v_r = v - R^T v_c`` is
    the velocity through the water and ``n`` the nominal Coriolis, damping and restoring terms. Two
    estimates share the residual of that model (docs/controllers.md, "Observer"):

    * the disturbance observer of Chen (2000): ``d_hat = z + L M v``, ``z_dot = -L d_hat + L (n(eta,
      v_r_hat) - tau_hat)``, so that ``d_hat_dot = L (d - d_hat)``: a first-order estimate of bandwidth
      ``L`` [1/s] of whatever the nominal model misses (integral action on the dynamics' residual, with no
      derivative of a measured velocity);
    * the current: ``v_c_hat_dot = gamma R (d_hat[:3] / k)``, ``k`` each axis's damping slope at the
      estimated relative velocity (linear plus twice the quadratic coefficient times the speed, the speed
      taken as at least :data:`MIN_SLOPE_SPEED`), which moves
      the force residual a current leaves into the estimate of the water's velocity, so the computed
      torque sees the drag of the water-relative velocity (at rate ``gamma`` [1/s]; zero disables it).

    ``tau_hat`` is the force the vehicle applied, as its :class:`AppliedForce` model gives it. The
    estimate of the disturbance is bounded by ``bound`` x tau_max, so a saturated actuator does not wind it up.
    """

    def __init__(
        self, packed: np.ndarray, mass: np.ndarray, dt: float, tau_max: float, applied: AppliedForce,
        gain: float = 2.0, current_gain: float = 0.5, bound: float = 0.5,
    ) -> None:  # fmt: skip
        if not (np.isfinite(gain) and gain > 0 and gain * dt < 1):
            raise ValueError(f"observer_gain must be in (0, 1/dt) = (0, {1 / dt:g}) 1/s, got {gain!r}")
        if not (np.isfinite(current_gain) and 0 <= current_gain < 1 / dt):
            raise ValueError(f"current_gain must be in [0, 1/dt) = [0, {1 / dt:g}) 1/s, got {current_gain!r}")
        self.packed, self.mass, self.dt, self.tau_max = packed, mass, float(dt), float(tau_max)
        self.gain, self.current_gain, self.bound = float(gain), float(current_gain), float(bound)
        self.applied = applied
        self.lag_gain = applied.lag_gain  # the applied force per period
        self.d_lin = np.abs(packed[..., 6:9])  # [N, 3] linear damping (positive)
        self.d_quad = np.abs(packed[..., 12:15])  # [N, 3] quadratic damping
        self.state: dict[str, dict[str, np.ndarray]] = {}

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Forget every estimate, or (batched use) those of the fleets ``env_ids``."""
        if env_ids is None or "batch" not in self.state:
            self.state = {}
        else:
            self.state["batch"]["fresh"][np.asarray(env_ids)] = True

    def _relative(self, eta: np.ndarray, nu: np.ndarray, vc: np.ndarray) -> np.ndarray:
        nu_r = nu.copy()
        nu_r[..., :3] -= np.einsum("...ji,...j->...i", rotation_matrix(eta[..., 3:]), vc)  # R^T v_c
        return nu_r

    def update(self, key: str, eta: np.ndarray, nu: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance the estimates by one control period with the newest measurement; (v_r_hat, d_hat)."""
        mass, packed = self.mass[ids], self.packed[ids]
        st = self.state.get(key)
        if st is None or st["z"].shape != nu.shape:  # first call: no disturbance, no current, nothing applied
            st = {"z": np.zeros(nu.shape), "vc": np.zeros(nu.shape[:-1] + (3,)), "tau": np.zeros(nu.shape)}
            st["fresh"] = np.ones(nu.shape[:1] if key == "batch" else (), dtype=bool)
            self.state[key] = st
        if st["fresh"].any():  # (fleets reset since: d_hat = 0, no current, nothing applied)
            rows = st["fresh"]
            st["z"][rows] = (-self.gain * mass * nu)[rows]
            st["vc"][rows] = 0.0
            self.applied.reset_rows(st, rows)
            st["fresh"][...] = False
        nu_r = self._relative(eta, nu, st["vc"])
        n = -mass * state_derivative(eta, nu_r, np.zeros_like(nu), packed)[..., 6:]
        d_hat = st["z"] + self.gain * mass * nu
        st["z"] = st["z"] + self.dt * self.gain * (n - st["tau"] - d_hat)
        d_hat = np.clip(st["z"] + self.gain * mass * nu, -self.bound * self.tau_max, self.bound * self.tau_max)
        if self.current_gain > 0:
            # (the slope at no less than 0.1 m/s: a vehicle with no linear damping has none at rest)
            speed = np.maximum(np.abs(nu_r[..., :3]), MIN_SLOPE_SPEED)
            body = d_hat[..., :3] / np.maximum(self.d_lin[ids] + 2.0 * self.d_quad[ids] * speed, 1e-3)
            st["vc"] = st["vc"] + self.dt * self.current_gain * np.einsum(
                "...ij,...j->...i", rotation_matrix(eta[..., 3:]), body
            )
            nu_r = self._relative(eta, nu, st["vc"])
        st["d"] = d_hat
        return nu_r, d_hat

    def commanded(self, key: str, tau: np.ndarray, ids: np.ndarray | None = None) -> None:
        """The force just commanded [..., 6] by vehicles ``ids``: the applied-force model moves on."""
        self.applied.commanded(self.state[key], tau, np.arange(tau.shape[-2]) if ids is None else ids)

    def current(self, key: str = "agents") -> np.ndarray | None:
        """The current estimate [..., 3] (Earth frame, m/s) of the dict interface's agents (or ``"batch"``)."""
        st = self.state.get(key)
        return None if st is None else st["vc"].copy()
