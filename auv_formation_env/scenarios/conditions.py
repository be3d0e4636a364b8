"""Imperfect conditions: model uncertainty, currents, random loads, sensing and communication.

The paper assumes a perfect model, calm water and ideal, instantaneous
communication; its conclusion names these as the open problems. Each condition
here is off by default (``Conditions()`` is the paper) and is one field of the
scenario. Their batched runtime, which the task drives, is
:class:`auv_formation_env.envs.conditions.ConditionState`: it draws everything from each
environment's own seeded generator, so a run is reproducible per environment whatever the batch size.

What each condition does (``h`` = control period):

* ``model_uncertainty = f``: at every reset each vehicle's plant gets its mass,
  inertia, linear and rotational added mass and damping multiplied by five
  independent factors ~ U(1 - f, 1 + f). The controllers keep the nominal model
  (``scenario.nominal``): this is the model mismatch SMC is meant to absorb.
* ``current`` (Earth frame, m/s) plus ``current_variation``: a first-order
  Gauss-Markov variation per axis with stationary standard deviation
  ``current_variation`` and time constant ``current_time_constant`` (Fossen
  2011, §8.3), updated once per control step. It acts through the relative
  velocity ``v_r = v - R^T v_c`` in the dynamics (:mod:`.dynamics`).
* ``random_force`` / ``random_moment``: body-frame Gauss-Markov loads per vehicle
  and axis (stationary standard deviation, time constant ``random_time_constant``),
  added to the paper's sinusoid and held over each step.
* ``noise_position``, ``noise_attitude``, ``noise_velocity``: zero-mean Gaussian
  measurement noise (standard deviations) on each vehicle's own pose and body
  velocity, drawn each step. Everything the vehicle computes and shares is based
  on its measurement; rewards, terminations and metrics use the true state.
* ``delay_steps = k``: what a neighbour shares (pose, pose rate, consensus error)
  arrives ``k`` control steps late.
* ``packet_loss = p``: each message on each link is lost with probability ``p``
  per step; the receiver holds the last value it got.
* ``rate_limit``: |d tau / dt| per component is bounded [N/s or N m/s] (0 = off);
  the actuators start from zero force at each reset.
* ``actuator_delay`` [s]: the time between a command (a policy's or a controller's, at any action
  level) and the actuators' input, rounded to whole physics substeps (``dt / substeps``): the topside
  computer, tether, autopilot and ESCs of a real vehicle. Where the vehicles have thrusters it delays
  their thrust commands; otherwise the generalized force. The delay line starts from zero force at each
  reset. It is not the neighbour-message delay ``delay_steps``. docs/scenarios.md has the details.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from .._fields import check_int, check_keys, check_number, check_real, limit, real_array, short, tuples

_NONNEG = (
    "model_uncertainty",
    "current_variation",
    "random_force",
    "random_moment",
    "noise_position",
    "noise_attitude",
    "noise_velocity",
    "packet_loss",
    "rate_limit",
    "actuator_delay",
)
_POSITIVE = ("current_time_constant", "random_time_constant")


@dataclass(frozen=True)
class Conditions:
    """Imperfect conditions of a scenario; every field's default switches it off (see module doc)."""

    model_uncertainty: float = 0.0
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)
    current_variation: float = 0.0
    current_time_constant: float = 30.0
    random_force: float = 0.0
    random_moment: float = 0.0
    random_time_constant: float = 2.0
    noise_position: float = 0.0
    noise_attitude: float = 0.0
    noise_velocity: float = 0.0
    delay_steps: int = 0
    packet_loss: float = 0.0
    rate_limit: float = 0.0
    actuator_delay: float = 0.0

    def __post_init__(self) -> None:
        for name in _NONNEG + _POSITIVE:
            check_number(getattr(self, name), f"Conditions.{name}", strict=name in _POSITIVE)
            check_real(getattr(self, name), f"Conditions.{name}")  # and within the magnitude limit
        if self.model_uncertainty >= 1:
            raise ValueError(f"Conditions.model_uncertainty is a fraction in [0, 1), got {self.model_uncertainty}")
        if self.packet_loss >= 1:
            raise ValueError(f"Conditions.packet_loss is a probability in [0, 1), got {self.packet_loss}")
        check_int(self.delay_steps, "Conditions.delay_steps", 0, limit("delay_steps"))
        if self.actuator_delay > limit("actuator_delay"):
            raise ValueError(
                f"Conditions.actuator_delay = {short(self.actuator_delay)} s is above the limit {limit('actuator_delay'):g} s"
            )
        cur = real_array(self.current, "Conditions.current (Earth frame, m/s)", shape=(3,), maximum=100.0)
        object.__setattr__(self, "current", tuple(float(c) for c in cur))
        object.__setattr__(self, "delay_steps", int(self.delay_steps))

    # ------------------------------------------------------------------
    @property
    def affects_observations(self) -> bool:
        return bool(
            self.noise_position or self.noise_attitude or self.noise_velocity or self.delay_steps or self.packet_loss
        )

    def actuator_delay_substeps(self, dt: float, substeps: int) -> int:
        """``actuator_delay`` in whole physics substeps of ``dt / substeps`` (rounded to the nearest); a
        delay that is not zero but rounds to none is refused, naming the substep."""
        h = float(dt) / int(substeps)
        d = int(round(self.actuator_delay / h))
        if self.actuator_delay > 0 and d == 0:
            raise ValueError(
                f"conditions.actuator_delay = {self.actuator_delay:g} s is less than half a physics substep "
                f"(dt / substeps = {h:g} s) and would round to no delay; give 0 or at least {h / 2:g} s"
            )
        return d

    @property
    def is_ideal(self) -> bool:
        return self == Conditions()

    def to_dict(self) -> dict[str, Any]:
        """Only the fields that differ from the defaults (so ``{}`` is the paper)."""
        default = Conditions()
        return {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items() if v != getattr(default, k)
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Conditions:
        if not isinstance(data, dict):
            raise ValueError(f"Conditions: expected a table of fields, got {type(data).__name__}")
        check_keys(data, cls.__dataclass_fields__, "Conditions")
        return cls(**{k: tuples(v) for k, v in data.items()})
