"""Vehicle parameters (Fossen's diagonal 6-DOF model) and presets.

The paper (Yan, Xu, Yang 2022, Section IV) gives the hydrodynamic coefficients
in Fossen's sign convention: ``beta_vd = (X_udot, Y_vdot, Z_wdot)`` etc., all
negative. Added mass is therefore ``Ma = -beta_vd`` and linear damping
``D = -diag(beta_v, beta_w)``.

Inertia reading (docs/model.md §1): the paper prints
``M = diag(m - beta_vd, Ix, Iy, Iz)`` and leaves the added rotational inertia
``-beta_wd`` out of M while still using it in the added-mass Coriolis matrix.
The physically consistent Fossen choice is ``M = M_RB + M_A``. Both are
available through ``inertia=``; **the default is "fossen"** because only it
makes C(v) the Coriolis matrix *of* M (Kirchhoff's equations).
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .._fields import FieldError, check_keys, check_real, limit, real_array, short, tuples
from .t200 import check_voltage, t200_limits

InertiaReading = Literal["fossen", "paper"]
INERTIA_READINGS: tuple[str, ...] = ("fossen", "paper")

#: Length of the packed parameter vector used by the simulator kernels.
PARAM_SIZE = 31
#: standard gravity [m/s^2]: the default weight is mass * G
G = 9.81


def _vec3(name: str, value: Any, maximum: float | None = None) -> tuple[float, float, float]:
    where = name if "." in name else f"VehicleParams.{name}"
    arr = real_array(value, where, shape=(3,), maximum=maximum)
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class Thruster:
    """One thruster: where it sits, which way it pushes, how hard and how fast (SI units, body frame).

    Its force on the vehicle is ``f * direction`` at ``position``, so it adds the column
    ``[d; r x d]`` to the 6 x m allocation matrix (docs/model.md, thrusters). The thrust ``f`` follows
    its command with a first-order lag ``T f_dot = f_cmd - f`` and the command is limited to
    ``[-max_reverse, max_forward]`` (propellers push less backwards than forwards).

    Attributes:
        position: (x, y, z) of the thruster from the body origin (the centre of gravity) [m].
        direction: the way positive thrust pushes the vehicle (normalised here; must not be zero).
        max_forward: the largest positive thrust [N] (> 0).
        max_reverse: the magnitude of the largest negative thrust [N] (> 0).
        time_constant: T [s] of the first-order lag (0: the thrust is the command).
        weight: the allocation's cost weight (a larger weight spares this thruster; default 1).
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    max_forward: float = 1.0
    max_reverse: float = 1.0
    time_constant: float = 0.0
    weight: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec3("Thruster.position", self.position, maximum=1e3))
        d = np.asarray(_vec3("Thruster.direction", self.direction), dtype=float)
        norm = float(np.linalg.norm(d))
        if not norm > 1e-9:
            raise ValueError(f"Thruster.direction must be a non-zero vector, got {self.direction}")
        object.__setattr__(self, "direction", tuple(float(x) for x in d / norm))
        for name in ("max_forward", "max_reverse", "weight"):
            v = check_real(getattr(self, name), f"Thruster.{name}", maximum=1e7)
            if not v > 0:
                raise ValueError(f"Thruster.{name} must be positive, got {short(getattr(self, name))}")
            object.__setattr__(self, name, v)
        object.__setattr__(
            self, "time_constant", check_real(self.time_constant, "Thruster.time_constant", minimum=0.0, maximum=1e3)
        )

    @property
    def column(self) -> np.ndarray:
        """Its column of the allocation matrix: (d, r x d)."""
        d = np.asarray(self.direction)
        return np.concatenate([d, np.cross(np.asarray(self.position), d)])

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Any, where: str = "Thruster") -> Thruster:
        if isinstance(data, Thruster):
            return data
        if not isinstance(data, dict):
            raise FieldError(f"{where}: expected a table of fields, got {type(data).__name__} {short(data)}")
        check_keys(data, cls.__dataclass_fields__, where)
        try:
            return cls(**{k: tuples(v) for k, v in data.items()})
        except FieldError as exc:
            raise FieldError(f"{where}: {exc}") from None
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None


def _thrusters(value: Any) -> tuple[Thruster, ...]:
    """``VehicleParams.thrusters`` as a tuple of Thruster (tables are read as Thruster fields)."""
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, (list, tuple)):
        raise FieldError(
            f"VehicleParams.thrusters must be a list of thrusters, got {type(value).__name__} {short(value)}"
        )
    if len(value) > limit("thrusters"):
        raise ValueError(f"VehicleParams.thrusters lists {len(value)} thrusters; the limit is {limit('thrusters'):g}")
    return tuple(Thruster.from_dict(t, f"VehicleParams.thrusters[{k}]") for k, t in enumerate(value))


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body and hydrodynamic parameters of one AUV (SI units).

    Coefficients follow Fossen's sign convention (damping and added-mass
    derivatives are negative). By default the vehicle is neutrally buoyant with
    CG = CB at the body origin, so there are no restoring forces (the paper's
    vehicle). ``weight``, ``buoyancy``, ``r_g`` and ``r_b`` give the restoring
    forces g(eta) of Fossen (2011, eq. 4.6) (docs/model.md: the mass matrix stays
    diagonal, exact when the body origin is the CG, ``r_g = 0``).

    Attributes:
        mass: rigid-body mass m [kg].
        inertia: principal moments (Ix, Iy, Iz) [kg m^2].
        added_mass_lin: (X_udot, Y_vdot, Z_wdot) = paper's beta_vd (<= 0).
        added_mass_rot: (K_pdot, M_qdot, N_rdot) = paper's beta_wd (<= 0).
        damping_lin: (X_u, Y_v, Z_w) = paper's beta_v (<= 0).
        damping_rot: (K_p, M_q, N_r) = paper's beta_w (<= 0).
        quad_damping: optional quadratic damping |X_u|u| ...| for the 6 DOF,
            as non-negative magnitudes (the paper has none: zeros).
        inertia_reading: "fossen" (M = M_RB + M_A) or "paper" (as printed).
        weight: W = m g [N] (None: mass x 9.81).
        buoyancy: B [N] (None: equal to the weight, neutral).
        r_g: centre of gravity (x_g, y_g, z_g) in the body frame [m] (z down).
        r_b: centre of buoyancy (x_b, y_b, z_b) [m]; a bottom-heavy vehicle has z_b < z_g.
        thrusters: the vehicle's :class:`Thruster` s (empty: the generalized force is applied directly,
            the paper's actuator). With thrusters the commanded force is allocated to them and the
            thrust, lagged and limited, is what acts (docs/model.md, thrusters).
    """

    mass: float = 20.0
    inertia: tuple[float, float, float] = (20.0, 30.0, 35.0)
    added_mass_lin: tuple[float, float, float] = (-7.0, -8.0, -6.0)
    added_mass_rot: tuple[float, float, float] = (-20.0, -30.0, -35.0)
    damping_lin: tuple[float, float, float] = (-8.0, -10.0, -9.0)
    damping_rot: tuple[float, float, float] = (-0.2, -0.25, -0.15)
    quad_damping: tuple[float, ...] = field(default=(0.0,) * 6)
    inertia_reading: InertiaReading = "fossen"
    weight: float | None = None
    buoyancy: float | None = None
    r_g: tuple[float, float, float] = (0.0, 0.0, 0.0)
    r_b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thrusters: tuple[Thruster, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "thrusters", _thrusters(self.thrusters))
        if check_real(self.mass, "VehicleParams.mass") <= 0:
            raise ValueError(f"VehicleParams.mass must be positive, got {self.mass}")
        for name in ("inertia", "added_mass_lin", "added_mass_rot", "damping_lin", "damping_rot"):
            object.__setattr__(self, name, _vec3(name, getattr(self, name)))
        if any(i <= 0 for i in self.inertia):
            raise ValueError(f"VehicleParams.inertia must be positive, got {self.inertia}")
        for name in ("added_mass_lin", "added_mass_rot", "damping_lin", "damping_rot"):
            if any(c > 0 for c in getattr(self, name)):
                raise ValueError(
                    f"VehicleParams.{name} must be <= 0 (Fossen's sign convention), got {getattr(self, name)}"
                )
        qd = real_array(self.quad_damping, "VehicleParams.quad_damping", shape=(6,))
        if np.any(qd < 0):
            raise ValueError(f"VehicleParams.quad_damping must be 6 finite values >= 0, got {self.quad_damping}")
        object.__setattr__(self, "quad_damping", tuple(float(x) for x in qd))
        for name in ("weight", "buoyancy"):
            if getattr(self, name) is not None and check_real(getattr(self, name), f"VehicleParams.{name}") < 0:
                raise ValueError(f"VehicleParams.{name} must be >= 0 [N], got {short(getattr(self, name))}")
        for name in ("r_g", "r_b"):
            arr = real_array(getattr(self, name), f"VehicleParams.{name}", shape=(3,), maximum=1e3)
            object.__setattr__(self, name, (float(arr[0]), float(arr[1]), float(arr[2])))
        if not isinstance(self.inertia_reading, str) or self.inertia_reading not in INERTIA_READINGS:
            raise ValueError(
                f"VehicleParams.inertia_reading must be one of {INERTIA_READINGS}, got {short(self.inertia_reading)}"
            )

    @classmethod
    def paper(cls, inertia_reading: InertiaReading = "fossen") -> VehicleParams:
        """The vehicle of the paper's Section IV (all four AUVs identical)."""
        return cls(inertia_reading=inertia_reading)

    @classmethod
    def preset(cls, name: str) -> VehicleParams:
        """A vehicle preset by name: ``"paper"`` or a file of ``auv_formation_env/physics/vehicles/``
        (:data:`VEHICLE_PRESETS`; each file cites the source of every number)."""
        if not isinstance(name, str) or name not in VEHICLE_PRESETS:
            raise ValueError(f"unknown vehicle preset {short(name)}; known presets are {sorted(VEHICLE_PRESETS)}")
        if name == "paper":
            return cls.paper()
        with open(VEHICLE_PRESETS[name], "rb") as f:
            return cls.from_dict(tomllib.load(f))

    @property
    def n_thrusters(self) -> int:
        return len(self.thrusters)

    def allocation_matrix(self) -> np.ndarray:
        """The 6 x m matrix B with tau = B f for the thrust f of the m thrusters (Fossen 2011, §11.2)."""
        return np.stack([t.column for t in self.thrusters], axis=1) if self.thrusters else np.zeros((6, 0))

    def thrust_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) thrust per thruster [N]: (-max_reverse, max_forward)."""
        return (
            -np.array([t.max_reverse for t in self.thrusters]),
            np.array([t.max_forward for t in self.thrusters]),
        )

    # --- derived model matrices (diagonal, returned as 6-vectors) ---------
    @property
    def mass_diag(self) -> np.ndarray:
        """Diagonal of the inertia matrix M used by the dynamics."""
        ma = -np.asarray(self.added_mass_lin)
        rot = np.asarray(self.inertia, dtype=float)
        if self.inertia_reading == "fossen":
            rot = rot - np.asarray(self.added_mass_rot)
        return np.concatenate([self.mass + ma, rot])

    @property
    def damping_diag(self) -> np.ndarray:
        """Diagonal of the linear damping matrix D (positive entries)."""
        return -np.concatenate([self.damping_lin, self.damping_rot])

    @property
    def weight_n(self) -> float:
        """W [N]: ``weight``, or mass x 9.81."""
        return float(self.mass * G if self.weight is None else self.weight)

    @property
    def buoyancy_n(self) -> float:
        """B [N]: ``buoyancy``, or the weight (neutral)."""
        return self.weight_n if self.buoyancy is None else float(self.buoyancy)

    def restoring_coefficients(self) -> np.ndarray:
        """(W - B, x_g W - x_b B, y_g W - y_b B, z_g W - z_b B): g(eta) is linear in these (all zero for
        a neutral vehicle with CG = CB, and the kernels then skip it, so the paper's vehicle is unchanged)."""
        w, b = self.weight_n, self.buoyancy_n
        if self.buoyancy is None and self.weight is None:
            wb = 0.0  # (exactly: neutral by default)
        else:
            wb = w - b
        rg, rb = np.asarray(self.r_g), np.asarray(self.r_b)
        moments = rg * w - rb * b if (np.any(rg) or np.any(rb)) else np.zeros(3)
        return np.array([wb, *moments])

    def packed(self) -> np.ndarray:
        """Parameters in the flat layout the simulator kernels read.

        Layout (31): 1/M (6) | D linear (6) | D quadratic (6) |
        m + Ma (3) | Ma (3) | I + Ia (3) | W - B, (x_g W - x_b B, y_g W - y_b B, z_g W - z_b B).
        The Coriolis terms are ``w x ((m+Ma) v1)`` (force) and ``v1 x (Ma v1) + w x ((I+Ia) w)``
        (moment), the expansion of ``(C_RB + C_A)(v) v`` with Fossen's signs; the last four give the
        restoring forces g(eta) (Fossen 2011, eq. 4.6).
        """
        ma = -np.asarray(self.added_mass_lin)
        ia = -np.asarray(self.added_mass_rot)
        out = np.concatenate(
            [
                1.0 / self.mass_diag,
                self.damping_diag,
                np.asarray(self.quad_damping),
                self.mass + ma,
                ma,
                np.asarray(self.inertia) + ia,
                self.restoring_coefficients(),
            ]
        )
        assert out.shape == (PARAM_SIZE,)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The fields; the restoring ones only where set (a neutral vehicle's dict is the earlier format)."""
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items() if k != "thrusters"}
        if self.thrusters:
            d["thrusters"] = [t.to_dict() for t in self.thrusters]
        for k, default in (("weight", None), ("buoyancy", None), ("r_g", [0.0] * 3), ("r_b", [0.0] * 3)):
            if d[k] == default:
                del d[k]
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> VehicleParams:
        if not isinstance(data, dict):
            raise ValueError(f"VehicleParams: expected a table of fields, got {type(data).__name__}")
        check_keys(data, (*cls.__dataclass_fields__, "preset", "water", "voltage"), "VehicleParams")
        data = dict(data)
        base: dict[str, Any] = {}
        water = data.pop("water", None)
        voltage = data.pop("voltage", None)
        preset = data.get("preset")
        if "preset" in data and not isinstance(preset, str):
            raise ValueError(f"VehicleParams.preset must be a preset name (a string), got {short(preset)}")
        if voltage is not None and preset not in PRESET_T200:
            raise ValueError(
                f"VehicleParams.voltage sets the T200 thrusters' limits of a preset that has them "
                f"({sorted(PRESET_T200)}); give it with one of them as preset, got preset {short(preset)}"
            )
        if water is not None and preset not in PRESET_WATER:
            raise ValueError(
                f"VehicleParams.water rescales a preset identified in known water ({sorted(PRESET_WATER)}); "
                f"give it with one of them as preset, got preset {short(preset)}"
            )
        if "preset" in data:  # a preset's fields, then the table's own
            base = cls.preset(data.pop("preset")).to_dict()
        if water is not None:  # the preset's hydrodynamics in other water, before the table's own fields
            base = cls.from_dict(base).in_water(water_density(water) / PRESET_WATER[preset]).to_dict()
        if voltage is not None:  # every T200's limits at that supply voltage (auv_formation_env.physics.t200)
            fwd, rev = t200_limits(check_voltage(voltage, "VehicleParams.voltage"))
            base["thrusters"] = [t | {"max_forward": fwd, "max_reverse": rev} for t in base["thrusters"]]
        merged = base | data
        thrusters = merged.pop("thrusters", ())  # (tables of Thruster fields, read by the constructor)
        return cls(**{k: tuples(v) for k, v in merged.items()}, thrusters=thrusters)

    def in_water(self, ratio: float) -> VehicleParams:
        """A copy in water ``ratio`` times as dense as the water its parameters were identified in: the
        buoyancy (rho g V), the added mass and the damping scale with the density; mass, inertia, weight
        and thrusters do not. Sea water (1025 kg/m^3) makes the fresh-water BlueROV2 Heavy, 1 N heavy,
        2.3 N buoyant."""
        f = check_real(ratio, "VehicleParams.in_water ratio", minimum=0.5, maximum=2.0)
        return dataclasses.replace(
            self,
            added_mass_lin=tuple(np.asarray(self.added_mass_lin) * f),
            added_mass_rot=tuple(np.asarray(self.added_mass_rot) * f),
            damping_lin=tuple(np.asarray(self.damping_lin) * f),
            damping_rot=tuple(np.asarray(self.damping_rot) * f),
            quad_damping=tuple(np.asarray(self.quad_damping) * f),
            buoyancy=self.buoyancy_n * f if (self.buoyancy is not None or self.weight is not None) else None,
        )

    def scaled(self, factor: float | np.ndarray) -> VehicleParams:
        """A copy with mass, inertia, added mass and damping multiplied by ``factor``.

        ``factor`` is a scalar or 5 values (mass, inertia, added mass lin, added
        mass rot, damping). Used for parametric-uncertainty studies. The vehicle
        stays trimmed: the mass factor scales its weight and its buoyancy together
        (a heavier vehicle displaces more water in proportion; its net buoyancy
        scales with them, 1 N becoming 1.3 N at +30 %, where scaling the weight alone
        made it 40 N), and the damping factor scales the quadratic damping with the
        linear. Net buoyancy is its own condition: the ``buoyancy`` field.
        """
        f = np.broadcast_to(np.asarray(factor, dtype=float), (5,))
        return VehicleParams(
            mass=self.mass * f[0],
            inertia=tuple(np.asarray(self.inertia) * f[1]),
            added_mass_lin=tuple(np.asarray(self.added_mass_lin) * f[2]),
            added_mass_rot=tuple(np.asarray(self.added_mass_rot) * f[3]),
            damping_lin=tuple(np.asarray(self.damping_lin) * f[4]),
            damping_rot=tuple(np.asarray(self.damping_rot) * f[4]),
            quad_damping=tuple(np.asarray(self.quad_damping) * f[4]),
            inertia_reading=self.inertia_reading,
            weight=None if self.weight is None else self.weight * f[0],
            buoyancy=None if self.buoyancy is None else self.buoyancy * f[0],
            r_g=self.r_g,
            r_b=self.r_b,
            thrusters=self.thrusters,
        )


#: named water densities [kg/m^3] (``water = "sea"`` in a vehicle table), and each preset's: the density
#: its hydrodynamic parameters were identified in (the BlueROV2 Heavy's test tank: fresh water)
WATER_DENSITY: dict[str, float] = {"fresh": 1000.0, "sea": 1025.0}
PRESET_WATER: dict[str, float] = {"bluerov2_heavy": 1000.0}
#: the presets whose thrusters are all T200s (``voltage`` applies)
PRESET_T200 = frozenset({"bluerov2_heavy"})


def water_density(value: Any) -> float:
    """``"fresh"``, ``"sea"`` or a density in kg/m^3 (900-1100)."""
    if isinstance(value, str):
        if value not in WATER_DENSITY:
            raise ValueError(
                f"VehicleParams.water must be one of {sorted(WATER_DENSITY)} or a density in kg/m^3, got {short(value)}"
            )
        return WATER_DENSITY[value]
    return check_real(value, "VehicleParams.water (kg/m^3)", minimum=900.0, maximum=1100.0)


_VEHICLE_DIR = Path(__file__).parent / "vehicles"
#: vehicle preset name -> its file ("paper" is the built-in vehicle of the paper's Section IV)
VEHICLE_PRESETS: dict[str, Any] = {"paper": None} | {p.stem: p for p in sorted(_VEHICLE_DIR.glob("*.toml"))}
