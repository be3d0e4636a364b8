"""The paper's distributed controllers (eqs. 10, 16, 17, 24) as observation -> action policies.

Per agent i, from its own observation only (docs/model.md §3)::

    s_i    = k1 [ (deg_i + b_i) e1_i - sum_j a_ij e1_j ] + e1_dot_i
    tau'_i = -k1 e1_dot_i + etaddot^d - beta0 * { sat(s_i / phi) | x_i }
    tau_i  = M_i J_i^-1 (tau'_i - Jdot_i v_i) + C_i(v_i) v_i + D_i(v_i) v_i

(the computed-torque form of ``[J B]^-1 (-A v + tau')``), using the
*nominal* vehicle model (``scenario.nominal``), which equals the plant unless a
model-uncertainty study sets it apart. The disturbance is not known to the
controller. Everything is per component of the 6-vector.

``degree_limit=c`` (both laws; docs/controllers.md, "A schedule on the degree") multiplies vehicle i's
feedback (everything but the reference's acceleration) by ``min(1, c / (2 deg_i + b_i))``: the
discrete-time loop gain of the paper's laws grows with the graph's largest eigenvalue, which no row of
``H`` can push past ``2 deg_i + b_i`` (Gershgorin), and each vehicle knows its own degree and pinning.

``observer=True`` (docs/controllers.md, "Observer") adds each vehicle's estimate of the current and
of the rest of the disturbance (:class:`CurrentObserver`), and, where its thrusters lag (time
constant T), a lead on the force: with the estimated applied force ``tau_a`` and one period's lag
gain ``g = 1 - exp(-h / T)``, the command is ``tau + lag_lead (1 - g) / g (tau - tau_a)``, which for
``lag_lead = 1`` brings the modelled applied force to ``tau`` within the period.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from auv_formation_env._fields import check_real, real_array, short
from auv_formation_env.envs.kernel import split_observation
from auv_formation_env.physics.dynamics import jacobian, jacobian_dot, jacobian_inverse, state_derivative

# (CurrentObserver, LAG_LEAD and MIN_SLOPE_SPEED were defined here before 0.16: still importable from here)
from .observer import LAG_LEAD, MIN_SLOPE_SPEED, AppliedForce, CurrentObserver, LeadFilter  # noqa: F401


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
#: gains for vehicles that are not the paper's, by vehicle preset: the paper's (k1 = 10, beta0 = 100 or
#: 10, B = D = 30) ask a 13.5 kg BlueROV2 Heavy for accelerations its thrusters cannot give, and it
#: tumbles. A scenario's vehicles are that preset's when their thrusters sit and push as the preset's
#: do (:func:`vehicle_preset`): the same vehicle in sea water, at another voltage or with another mass
#: keeps its gains. How these were chosen and what they give: docs/controllers.md.
VEHICLE_GAINS: dict[str, dict[str, dict[str, float]]] = {"bluerov2_heavy": _BLUEROV2_GAINS}
#: the same gains by scenario preset (the presets of those vehicles; kept for the names earlier code used)
SCENARIO_GAINS: dict[str, dict[str, dict[str, float]]] = {
    "square4_bluerov2_lawnmower": _BLUEROV2_GAINS,
    "ring6_bluerov2_helix": _BLUEROV2_GAINS,
}


def _layout(vehicle: Any) -> tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]:
    return tuple((t.position, t.direction) for t in vehicle.thrusters)


@cache
def _preset_layout(name: str) -> tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]:
    from auv_formation_env.physics.vehicle import VehicleParams

    return _layout(VehicleParams.preset(name))


def vehicle_preset(scenario: Any) -> str | None:
    """The preset of :data:`VEHICLE_GAINS` whose thruster layout (positions and directions) every vehicle
    of ``scenario``'s nominal model has, or None (the paper's vehicle, or any other)."""
    layouts = {_layout(v) for v in getattr(scenario, "nominal", None) or ()}
    if len(layouts) != 1 or not next(iter(layouts)):
        return None
    layout = layouts.pop()
    return next((name for name in VEHICLE_GAINS if _preset_layout(name) == layout), None)


def _gains(env: Any, law: str, given: dict[str, Any], paper: dict[str, float]) -> dict[str, float]:
    """The gains a controller uses: those given, else its vehicles' preset's (:data:`VEHICLE_GAINS`), else
    the paper's."""
    scenario = getattr(getattr(env, "unwrapped", env), "scenario", None)
    preset = VEHICLE_GAINS.get(vehicle_preset(scenario) or "", {}).get(law, {})
    return {k: (given[k] if given.get(k) is not None else preset.get(k, v)) for k, v in paper.items()}


def _per_dof(value: Any, name: str) -> float | np.ndarray:
    """A gain: one number for every DOF (the paper's), or 6 (x, y, z, phi, theta, psi); finite, real, and
    not a bool or a string (a ``True`` or ``'10'`` from a config file is refused, not read as 1 or 10)."""
    if not isinstance(value, (list, tuple, np.ndarray)) or np.ndim(value) == 0:
        return _scalar_gain(value, name)
    try:
        return real_array(value, name, shape=(6,))
    except ValueError as exc:
        raise ValueError(f"{name} must be a number or 6 finite numbers (one per DOF): {exc}") from None


def _scalar_gain(value: Any, name: str) -> float:
    """One finite real gain (numpy scalars included), named in the error."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    return check_real(value, name)


def gains_text(gains: dict[str, Any]) -> str:
    """``k1 = 20, beta0 = 30, ...``: a controller's gains as its row labels print them."""

    def fmt(v: Any) -> str:
        arr = np.asarray(v, dtype=float)
        return f"{float(arr):g}" if arr.shape == () else "[" + ", ".join(f"{x:g}" for x in arr) + "]"

    return ", ".join(f"{k} = {fmt(v)}" for k, v in gains.items())


#: the observer forms' options (``form=``), as 0.11-0.15 flew them: ``form=OBSERVER_0_15`` is that form bit
#: for bit. ``level``: roll and pitch held level by each vehicle itself instead of by consensus;
#: ``lead_fraction``: the bounded lead's T_f as a fraction of the thrusters' time constant
#: (:class:`~agents.observer.LeadFilter`; None: the 0.15 lead, ``lag_lead``); ``thrust_model``: the
#: applied force through the vehicle's own allocation and thruster lags (:class:`~agents.observer.AppliedForce`); ``actuator_delay`` [s]: the known
#: actuator delay (rounded to control periods) the model holds the commands for and the predictor looks
#: ahead by (None: the scenario's own ``conditions.actuator_delay``, the delay its engineer measured);
#: ``ramp`` [s]: the errors the feedback acts on grow from 0 to their full size over the first ``ramp``
#: seconds of an episode (a start that does not meet the current at full error); ``switching_filter``
#: [s]: the robust term sees the sliding variable through a first-order low-pass of this time constant
#: (0: none), so measurement noise that the graph spreads into ``s`` does not drive the switching.
OBSERVER_0_15: dict[str, Any] = {
    "level": False, "lead_fraction": None, "thrust_model": False, "actuator_delay": 0.0, "ramp": 0.0,
    "switching_filter": 0.0,
}  # fmt: skip
#: the observer form of 0.16 (docs/controllers.md, "The observer form on the real vehicle")
OBSERVER_0_16: dict[str, Any] = {
    "level": True, "lead_fraction": 1 / 3, "thrust_model": True, "actuator_delay": None, "ramp": 0.0,
    "switching_filter": 0.0,
}  # fmt: skip


def _observer_form(form: dict[str, Any] | None, observer: bool, scenario: Any) -> dict[str, Any]:
    """The observer form's options: ``form`` over :data:`OBSERVER_0_15`, each checked and named."""
    out = dict(OBSERVER_0_15)
    if form is None:
        return out
    if not isinstance(form, dict):
        raise TypeError(f"form must be a dict of observer-form options, got {short(form)}")
    unknown = sorted(str(k) for k in form if k not in out)
    if unknown:
        raise ValueError(f"form: unknown option(s) {unknown}; known are {sorted(out)}")
    out.update(form)
    for name in ("level", "thrust_model"):
        if not isinstance(out[name], bool):
            raise TypeError(f"form.{name} must be True or False, got {short(out[name])}")
    if out["lead_fraction"] is not None:
        out["lead_fraction"] = check_real(out["lead_fraction"], "form.lead_fraction", minimum=0.0, maximum=1.0)
    if out["actuator_delay"] is None:  # (the scenario's own, known to whoever commissions the fleet)
        out["actuator_delay"] = float(scenario.conditions.actuator_delay)
    out["actuator_delay"] = check_real(out["actuator_delay"], "form.actuator_delay", minimum=0.0, maximum=10.0)
    out["ramp"] = check_real(out["ramp"], "form.ramp", minimum=0.0, maximum=1e3)
    out["switching_filter"] = check_real(out["switching_filter"], "form.switching_filter", minimum=0.0, maximum=1e3)
    if not observer and any(
        out[k] != v for k, v in OBSERVER_0_15.items() if k not in ("level", "ramp", "switching_filter")
    ):
        raise ValueError("form: the lead, thrust model and delay are parts of the observer form (observer=True)")
    if out["level"]:
        t = np.arange(0.0, scenario.duration + scenario.dt, scenario.dt)
        att = np.abs(np.asarray(scenario.trajectory(t)[0])[..., 3:5]).max()
        if att > 0:
            raise ValueError(
                f"form.level holds roll and pitch at zero, but this scenario's reference reaches {att:.3g} rad "
                "of roll or pitch"
            )
    return out


class _ConsensusSMCBase:
    """Shared structure: sliding variable, computed torque, dict/array interfaces."""

    def __init__(
        self, env: Any, k1: float, beta0: float, observer: bool = False, observer_gain: float = 2.0,
        current_gain: float = 0.5, lag_lead: float = LAG_LEAD, degree_limit: float | None = None,
        form: dict[str, Any] | None = None,
    ) -> None:  # fmt: skip
        base = getattr(env, "unwrapped", env)
        scenario = getattr(base, "scenario", None)
        if scenario is None or not hasattr(scenario, "graph"):
            raise TypeError(
                f"{type(self).__name__} is built from an env (auv_formation_env.parallel_env(...)), got "
                f"{type(env).__name__} {short(env)}"
            )
        self.k1 = _per_dof(k1, "k1")
        # the feedback's schedule on the vehicle's own degree (None: the paper's laws, unscheduled)
        self.degree_limit = None if degree_limit is None else check_real(degree_limit, "degree_limit", 1e-6)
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
        if getattr(task, "error_memory", 0.0):
            raise ValueError(
                f"{type(self).__name__} acts on the raw observation alone (its observer is its own memory); this env "
                f"has error_memory={task.error_memory!r} (build it with error_memory=0)"
            )
        self.accel_max = np.asarray(getattr(task, "accel_max", np.ones(6)), dtype=float)
        self._index = {a: i for i, a in enumerate(self.agents)}
        nominal = scenario.nominal
        self._mass = np.stack([v.mass_diag for v in nominal])  # [N, 6]
        packed = np.stack([v.packed() for v in nominal])
        self._packed = packed
        if not isinstance(observer, bool):
            raise TypeError(f"observer must be True or False, got {observer!r}")
        self.observer: CurrentObserver | None = None
        lead = check_real(lag_lead, "lag_lead", minimum=0.0, maximum=1.0)
        self.lag_lead = 0.0
        self.form = _observer_form(form, observer, scenario)
        self.level = self.form["level"]
        self.lead: LeadFilter | None = None
        self._elapsed: dict[str, np.ndarray] = {}  # control periods since each fleet's reset (the ramp)
        # the sliding variable's low-pass before the switching (None: off), its state per key
        sf = self.form["switching_filter"]
        self._s_gain = -np.expm1(-self.dt / sf) if sf else None
        self._s_low: dict[str, np.ndarray] = {}
        if observer:
            lags = [t.time_constant for v in nominal for t in v.thrusters]
            lag = max(lags, default=0.0)
            delay = int(round(self.form["actuator_delay"] / self.dt))
            applied = AppliedForce(nominal, self.dt, self.tau_max, delay, self.form["thrust_model"])
            self.observer = CurrentObserver(
                packed, self._mass, self.dt, self.tau_max, applied, observer_gain, current_gain
            )
            if self.form["lead_fraction"] is not None and lag > 0:  # the bounded lead (LeadFilter)
                self.lead = LeadFilter(self.dt, lag, self.form["lead_fraction"] * lag)
            else:  # 0.11-0.15: lag_lead x the command that inverts one period's lag (0 without a lag)
                lg = self.observer.lag_gain
                self.lag_lead = lead * (1.0 - lg) / lg
        self.reset()

    # --- interface ----------------------------------------------------------
    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Clear internal state (the observer's estimates; the paper's laws keep none)."""
        if getattr(self, "observer", None) is not None:
            self.observer.reset(env_ids)
        if getattr(self, "lead", None) is not None:
            self.lead.reset(None if env_ids is None else "batch", env_ids)
        if env_ids is None:
            self._elapsed, self._s_low = {}, {}
        else:  # (batched: those fleets start again; NaN marks a low-pass state to restart at its input)
            if "batch" in getattr(self, "_elapsed", {}):
                self._elapsed["batch"][np.asarray(env_ids)] = 0
            if "batch" in getattr(self, "_s_low", {}):
                self._s_low["batch"][np.asarray(env_ids)] = np.nan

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
        if self.form["ramp"] > 0:  # the errors pulled on grow in over the first ramp seconds
            e1, e1_dot, sum_e1j = self._ramped(e1, e1_dot, sum_e1j, agent_ids)
            p = dict(p)
            p["e1"], p["e1_dot"] = e1, e1_dot
        if self.observer is not None and self.observer.applied.delay:  # when the command reaches the actuators
            p, e1, e1_dot = self._predicted(p, deg + p["pinning"], agent_ids)
        s = self.k1 * ((deg + p["pinning"])[..., None] * e1 - sum_e1j) + e1_dot
        if self.level:  # roll and pitch: each vehicle's own attitude against level, not a consensus
            rates = np.einsum("...ij,...j->...i", jacobian(p["eta"])[..., 3:5, :], p["nu"])
            e1_dot = e1_dot.copy()
            e1_dot[..., 3:5] = rates
            s[..., 3:5] = np.broadcast_to(self.k1, (6,))[3:5] * p["eta"][..., 3:5] + rates
        robust = self._robust(s if self._s_gain is None else self._switching(s, agent_ids), agent_ids)
        if self.degree_limit is None:  # the paper's laws
            tau_prime = -self.k1 * e1_dot + p["ref_acc"] - self.beta0 * robust
        else:  # a hub's loop gain grows with its degree: scale its feedback down
            reach = 2.0 * deg + p["pinning"]  # Gershgorin's bound on the eigenvalues its row of H can reach
            g = np.minimum(1.0, self.degree_limit / np.maximum(reach, 1e-12))[..., None]
            tau_prime = p["ref_acc"] + g * (-self.k1 * e1_dot - self.beta0 * robust)
        self.last_s = s
        nudot_cmd = self._body_acceleration(p["eta"], p["nu"], tau_prime)
        if self.observer is None:  # the paper's laws
            if self.action_type == "acceleration":
                return np.clip(nudot_cmd / self.accel_max, -1.0, 1.0)
            tau = self._computed_torque(p["eta"], p["nu"], nudot_cmd, agent_ids)
            return np.clip(tau / self.tau_max, -1.0, 1.0)
        # with the observer: the computed torque on the estimated water-relative velocity, less the
        # estimated disturbance (at the acceleration level, as the acceleration that gives that force
        # through the env's inverse dynamics on the ground velocity)
        key = "agents" if agent_ids.ndim == 1 else "batch"
        nu_r, d_hat = self.observer.update(key, p["eta"], p["nu"], agent_ids)
        tau = self._computed_torque(p["eta"], nu_r, nudot_cmd, agent_ids) - d_hat
        if self.action_type == "acceleration":
            accel = tau / self._mass[agent_ids] + self._free(p["eta"], p["nu"], agent_ids)
            self.observer.commanded(
                key,
                self._computed_torque(
                    p["eta"], p["nu"], np.clip(accel / self.accel_max, -1, 1) * self.accel_max, agent_ids
                ),
                agent_ids,
            )
            return np.clip(accel / self.accel_max, -1.0, 1.0)
        if self.lead is not None:  # the bounded lead
            tau = self.lead(key, tau)
        elif self.lag_lead:  # ahead of the thrusters' lag, from the force the vehicle is estimated to apply
            st = self.observer.state[key]
            tau = tau + self.lag_lead * (tau - st.get("lagged", st["tau"]))
        self.observer.commanded(key, tau, agent_ids)
        return np.clip(tau / self.tau_max, -1.0, 1.0)

    def _switching(self, s: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """The sliding variable through the first-order low-pass ``switching_filter`` (exact for a held
        input); each fleet's starts at its first value after a reset."""
        key = "agents" if ids.ndim == 1 else "batch"
        x = self._s_low.get(key)
        x = s.copy() if x is None or x.shape != s.shape else np.where(np.isnan(x), s, x)
        x = x + self._s_gain * (s - x)
        self._s_low[key] = x
        return x

    def _ramped(
        self, e1: np.ndarray, e1_dot: np.ndarray, sum_e1j: np.ndarray, ids: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The errors scaled by r = min(1, t / ramp) (t since the fleet's reset): the feedback grows in
        from nothing (the feed-forward of the reference and the model acts from the start)."""
        key = "agents" if ids.ndim == 1 else "batch"
        shape = ids.shape[:1] if key == "batch" else ()
        k = self._elapsed.get(key)
        if k is None or k.shape != shape:
            k = self._elapsed[key] = np.zeros(shape, dtype=np.int64)
        r = np.minimum(1.0, k * self.dt / self.form["ramp"])
        r = np.reshape(r, np.shape(r) + (1,) * (e1.ndim - np.ndim(r)))
        self._elapsed[key] = k + 1
        return r * e1, r * e1_dot, r * sum_e1j

    def _predicted(self, p: dict[str, Any], weight: np.ndarray, ids: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray]:
        """A predictor for the known actuator delay (Smith's idea): the vehicle's own pose and velocity
        when this period's command reaches the actuators, from its model driven by the commands already in
        flight (:meth:`AppliedForce.in_flight`), the estimated disturbance and current; ``e1`` and ``e1_dot``
        extrapolated over the delay with its own predicted motion in place of its measured one (the
        neighbours' and the reference's at their present rates; the reference's acceleration is known)."""
        key = "agents" if ids.ndim == 1 else "batch"
        st = self.observer.state.get(key)
        eta, nu = p["eta"], p["nu"]
        if st is None or st["z"].shape != nu.shape or "d" not in st:
            return p, p["e1"], p["e1_dot"]
        forces = self.observer.applied.in_flight(st, ids)
        shift = nu - self.observer._relative(eta, nu, st["vc"])
        e, v = eta, nu
        for f in forces:
            v_dot = state_derivative(e, v - shift, f + st["d"], self._packed[ids])[..., 6:]
            e = e + self.dt * np.einsum("...ij,...j->...i", jacobian(e), v)
            v = v + self.dt * v_dot
        horizon = self.dt * len(forces)
        rate0 = np.einsum("...ij,...j->...i", jacobian(eta), nu)
        rate1 = np.einsum("...ij,...j->...i", jacobian(e), v)
        w = weight[..., None]
        e1 = p["e1"] + horizon * p["e1_dot"] + w * (e - eta - horizon * rate0)
        e1_dot = p["e1_dot"] + w * (rate1 - rate0) - p["pinning"][..., None] * horizon * p["ref_acc"]
        q = dict(p)
        q["eta"], q["nu"] = e, v
        return q, e1, e1_dot

    # --- pieces ---------------------------------------------------------------
    @staticmethod
    def _body_acceleration(eta: np.ndarray, nu: np.ndarray, tau_prime: np.ndarray) -> np.ndarray:
        """v_dot_cmd = J^-1 (tau' - Jdot v): the body acceleration that gives eta_ddot = tau'."""
        jinv = jacobian_inverse(eta)
        jdot_v = np.einsum("...ij,...j->...i", jacobian_dot(eta, nu), nu)
        return np.einsum("...ij,...j->...i", jinv, tau_prime - jdot_v)

    def _free(self, eta: np.ndarray, nu: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """v_dot_free = -M^-1 (C(v) v + D(v) v + g(eta)) of the nominal model."""
        return state_derivative(eta, nu, np.zeros_like(nu), self._packed[ids])[..., 6:]

    def _computed_torque(self, eta: np.ndarray, nu: np.ndarray, nudot_cmd: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """tau = M (v_dot_cmd - v_dot_free), v_dot_free = -M^-1 (C(v) v + D(v) v + g(eta))."""
        return self._mass[ids] * (nudot_cmd - self._free(eta, nu, ids))

    def _robust(self, s: np.ndarray, ids: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class ConventionalSMC(_ConsensusSMCBase):
    """Conventional distributed SMC (paper eqs. 16-17).

    ``sat(s / phi)`` replaces ``sign(s)`` as in the paper's simulations
    (boundary layer ``phi``); ``phi=0`` (or ``switching="sign"``) gives the pure
    sign law. Defaults are the paper's gains ``k1 = 10, beta0 = 100``; the paper
    does not give phi (the reproduction uses ``phi = 1.0`` at ``h = 0.01 s``;
    see the README's chattering map for other values). On another vehicle of
    :data:`VEHICLE_GAINS` (the BlueROV2 Heavy) a gain not given is that vehicle's.
    """

    def __init__(
        self,
        env: Any,
        k1: float | None = None,
        beta0: float | None = None,
        phi: float | None = None,
        switching: str = "sat",
        observer: bool = False,
        observer_gain: float = 2.0,
        current_gain: float = 0.5,
        lag_lead: float = LAG_LEAD,
        degree_limit: float | None = None,
        form: dict[str, Any] | None = None,
    ) -> None:
        g = _gains(
            env, "conventional", {"k1": k1, "beta0": beta0, "phi": phi}, {"k1": 10.0, "beta0": 100.0, "phi": 1.0}
        )
        k1, beta0, phi = g["k1"], g["beta0"], _scalar_gain(g["phi"], "phi")
        if switching not in ("sat", "sign"):
            raise ValueError(f"switching must be 'sat' or 'sign', got {short(switching)}")
        if phi < 0:
            raise ValueError(f"phi must be >= 0, got {phi}")
        self.phi = float(phi)
        self.switching = "sign" if phi == 0 else switching
        super().__init__(env, k1, beta0, observer, observer_gain, current_gain, lag_lead, degree_limit, form)

    @property
    def gains(self) -> dict[str, Any]:
        """The gains this object uses (given, its preset's or the paper's): what its row labels print."""
        g = {"k1": self.k1, "beta0": self.beta0, "phi": self.phi}
        return g if self.degree_limit is None else g | {"degree_limit": self.degree_limit}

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
        observer: bool = False,
        observer_gain: float = 2.0,
        current_gain: float = 0.5,
        lag_lead: float = LAG_LEAD,
        degree_limit: float | None = None,
        form: dict[str, Any] | None = None,
    ) -> None:
        g = _gains(
            env, "bioinspired", {"k1": k1, "beta0": beta0, "A": A, "B": B, "D": D},
            {"k1": 10.0, "beta0": 10.0, "A": 100.0, "B": 30.0, "D": 30.0},
        )  # fmt: skip
        k1, beta0 = g["k1"], g["beta0"]
        A, B, D = (_scalar_gain(g[k], k) for k in ("A", "B", "D"))
        x0 = _scalar_gain(x0, "x0")
        if A <= 0 or B < 0 or D < 0:
            raise ValueError(f"need A > 0 and B, D >= 0, got A={A}, B={B}, D={D}")
        self.A, self.B, self.D, self.x0 = float(A), float(B), float(D), float(x0)
        super().__init__(env, k1, beta0, observer, observer_gain, current_gain, lag_lead, degree_limit, form)

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        """Neurons back to ``x0``: all of them, or (batched use) those of ``env_ids``; the observer's
        estimates are cleared."""
        super().reset(env_ids)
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
    def gains(self) -> dict[str, Any]:
        """The gains this object uses (given, its preset's or the paper's): what its row labels print."""
        g = {"k1": self.k1, "beta0": self.beta0, "A": self.A, "B": self.B, "D": self.D}
        return g if self.degree_limit is None else g | {"degree_limit": self.degree_limit}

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


#: the two laws by name: what a checkpoint's residual prior (``actor.json`` ``prior.law``) and the
#: benchmark's controller rows name
LAWS: dict[str, Any] = {"conventional": ConventionalSMC, "bioinspired": BioinspiredSMC}

#: Both laws tuned on the benchmark's validation split under its smoothness budget (force and moment TV
#: within twice the paper-gain bioinspired SMC's on each task; docs/benchmark.md, "Tuned controllers"):
#: ``ConventionalSMC(env, **TUNED["conventional"])``, ``BioinspiredSMC(env, **TUNED["bioinspired"])``.
#: ``python -m studies.tuning`` is the search (a grid of 27 conventional and 12 bioinspired gain sets, the
#: bioinspired law keeping its published A = 100, B = D = 30); tests/test_tuning.py checks these are its
#: choice. The ``_scheduled`` sets add ``degree_limit`` (the same grids with the schedule on the degree).
TUNED: dict[str, dict[str, float]] = {
    "conventional": {"k1": 10.0, "beta0": 100.0, "phi": 10.0},
    "bioinspired": {"k1": 20.0, "beta0": 30.0},
    # with each vehicle's feedback scheduled on its degree (degree_limit; docs/controllers.md)
    "conventional_scheduled": {"k1": 10.0, "beta0": 100.0, "phi": 3.0, "degree_limit": 6.0},
    "bioinspired_scheduled": {"k1": 30.0, "beta0": 60.0, "degree_limit": 6.0},
}


#: Both laws tuned for the BlueROV2 Heavy on its own validation split (``task_split("validation", 8,
#: vehicle="bluerov2_heavy")``) under the same budget, against ``bioinspired_observer_0_16`` on the
#: vehicle's preset gains, each in its better observer form there (docs/benchmark.md, "Tuned BlueROV2
#: controllers"): ``python -m studies.tuning --vehicle bluerov2_heavy`` is the search, and
#: tests/test_tuning.py checks these are its choice. By name: ``smc_observer_tuned_bluerov2``,
#: ``bioinspired_observer_tuned_bluerov2`` and ``bioinspired_observer_scheduled_bluerov2`` (its feedback
#: scheduled on each vehicle's degree), for BlueROV2 fleets (the gains are this vehicle's).
TUNED_BLUEROV2: dict[str, dict[str, float]] = {
    "conventional_observer": {"k1": 4.0, "beta0": 2.0, "phi": 0.5},  # 0.15's observer form
    "bioinspired_observer_0_16": {"k1": 8.0, "beta0": 8.0},  # 0.16's observer form, the preset's A, B, D
    # the same form with each vehicle's feedback scheduled on its degree (degree_limit)
    "bioinspired_observer_0_16_scheduled": {"k1": 16.0, "beta0": 8.0, "degree_limit": 6.0},
}


#: a residual prior's observer forms (``prior.observer``): none, 0.15's (``true``), 0.16's (``"0.16"``)
OBSERVER_FORMS: dict[Any, dict[str, Any] | None] = {False: None, True: OBSERVER_0_15, "0.16": OBSERVER_0_16}


def check_observer_form(value: Any, where: str) -> bool | str:
    """A key of :data:`OBSERVER_FORMS`: true, false or ``"0.16"`` (a 1 or 0 is refused, not read as a bool)."""
    if not (isinstance(value, bool) or (isinstance(value, str) and value == "0.16")):
        raise ValueError(f"{where} must be true, false or '0.16', got {short(value)}")
    return value


def controller(law: str, env: Any, gains: dict[str, Any] | None = None, observer: bool | str = False) -> Any:
    """The controller of ``law`` (``"conventional"`` or ``"bioinspired"``) on ``env`` with ``gains`` (the
    others its defaults), in an observer form if asked (``observer=True``: 0.15's, :data:`OBSERVER_0_15`;
    ``"0.16"``: :data:`OBSERVER_0_16`): the one constructor a residual's prior and the benchmark's rows
    share."""
    if not isinstance(law, str) or law not in LAWS:
        raise ValueError(f"controller law must be one of {sorted(LAWS)}, got {short(law)}")
    gains = {} if gains is None else gains
    if not isinstance(gains, dict):
        raise TypeError(f"controller gains must be a table of gain names to numbers, got {short(gains)}")
    known = {"conventional": ("k1", "beta0", "phi"), "bioinspired": ("k1", "beta0", "A", "B", "D")}[law]
    known = (*known, "degree_limit")
    unknown = sorted(str(k) for k in gains if k not in known)
    if unknown:
        raise ValueError(f"controller gains {unknown} are not gains of the {law} law (known: {list(known)})")
    form = OBSERVER_FORMS[check_observer_form(observer, "controller observer")]
    return LAWS[law](env, **gains, **({} if form is None else {"observer": True, "form": dict(form)}))


#: the reference policies by name (the studies' and make_policy's names)
REFERENCE: dict[str, Any] = {
    "bioinspired": BioinspiredSMC,
    "smc": ConventionalSMC,  # phi = 1.0: the paper's reproduction setting (or its vehicle's, VEHICLE_GAINS)
    "smc_phi3": lambda env: ConventionalSMC(env, phi=3.0),
    # with each vehicle's current and disturbance observer (CurrentObserver; docs/controllers.md)
    "bioinspired_observer": lambda env: BioinspiredSMC(env, observer=True),
    "smc_observer": lambda env: ConventionalSMC(env, observer=True),
    # the observer forms of 0.16 (OBSERVER_0_16: level, bounded lead, thrust model, delay predictor)
    "bioinspired_observer_0_16": lambda env: BioinspiredSMC(env, observer=True, form=dict(OBSERVER_0_16)),
    "smc_observer_0_16": lambda env: ConventionalSMC(env, observer=True, form=dict(OBSERVER_0_16)),
    # tuned on the benchmark's validation split under its smoothness budget (TUNED)
    "bioinspired_tuned": lambda env: BioinspiredSMC(env, **TUNED["bioinspired"]),
    "smc_tuned": lambda env: ConventionalSMC(env, **TUNED["conventional"]),
    "bioinspired_scheduled": lambda env: BioinspiredSMC(env, **TUNED["bioinspired_scheduled"]),
    "smc_scheduled": lambda env: ConventionalSMC(env, **TUNED["conventional_scheduled"]),
    # tuned for the BlueROV2 Heavy on its validation split (TUNED_BLUEROV2), in their observer forms
    # (the tuning's own constructor: studies.tuning.build)
    "smc_observer_tuned_bluerov2": lambda env: controller(
        "conventional", env, TUNED_BLUEROV2["conventional_observer"], observer=True
    ),
    "bioinspired_observer_tuned_bluerov2": lambda env: controller(
        "bioinspired", env, TUNED_BLUEROV2["bioinspired_observer_0_16"], observer="0.16"
    ),
    "bioinspired_observer_scheduled_bluerov2": lambda env: controller(
        "bioinspired", env, TUNED_BLUEROV2["bioinspired_observer_0_16_scheduled"], observer="0.16"
    ),
    # the same bioinspired gains without any observer: a law with no memory of its own (what a feed-forward
    # network over one observation is), flown beside the observer forms on the BlueROV2 splits
    "bioinspired_tuned_bluerov2": lambda env: controller(
        "bioinspired", env, TUNED_BLUEROV2["bioinspired_observer_0_16"], observer=False
    ),
    "zero": ZeroPolicy,
}
