"""Physical parameters of the robot (paper Table 2) as frozen, validated dataclasses.

One source of truth for the MuJoCo model (:mod:`ddwmr_twin.plants.mujoco.model`), our
DC-motor layer (:mod:`ddwmr_twin.plants.mujoco.actuators`) and the analytic model
(:mod:`ddwmr_twin.model.linear_model`).
All values are SI. Each drive side (right, left) has its own :class:`DriveParams`, so the
paper's independent per-side uncertainty (§4.2) is a plain ``dataclasses.replace``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError

__all__ = ["DriveParams", "ContactParams", "RobotParams", "PAPER_PARAMS"]


def _check(owner: str, name: str, value: Any, *, low: float, high: float = math.inf,
           low_open: bool = True, high_open: bool = False) -> None:
    """Raise ParameterError unless ``low (<|<=) value (<|<=) high`` and finite."""
    validation.number(value, f"{owner}.{name}", low=low, high=high, low_open=low_open,
                      high_open=high_open, error=ParameterError)


@dataclass(frozen=True, kw_only=True)
class DriveParams:
    """One drive side: DC motor, gearbox and wheel (paper Table 2, per side).

    Attributes:
        wheel_radius_m: wheel radius r_W [m].
        gear_ratio: gearbox ratio i_G = motor speed / wheel speed [-].
        gear_efficiency: gearbox efficiency eta_G in (0, 1] [-].
        wheel_mass_kg: wheel mass m_W [kg].
        wheel_inertia_kgm2: wheel moment of inertia about its axle J_W [kg·m²].
        viscous_friction_nms: motor-side viscous coefficient B_m [N·m·s/rad].
        coulomb_friction_nm: motor-side dry (Coulomb) friction τ_c [N·m]: a torque of
            magnitude τ_c against the motor's rotation, and up to τ_c holding it still
            (stiction equal to the sliding level); like B_m it reaches the wheel through the
            gearbox as η_G·i_G·τ_c. 0: none (docs/model.md).
        torque_constant_nm_per_a: motor torque constant K_t [N·m/A].
        back_emf_constant_vs: back-EMF constant K_e [V·s/rad]; ``None`` means equal to K_t
            (the SI identity of an ideal DC machine).
        inductance_h: armature inductance L_a [H].
        resistance_ohm: armature resistance R_a [Ω].
        wheel_damping_nms: viscous friction at the wheel, torque per wheel speed
            [N·m·s/rad] (an MJCF wheel joint's ``damping``; 0 on the paper's robot). It adds
            to the motor-side B_m as B_m + wheel_damping_nms / (η_G i_G²).
    """

    wheel_radius_m: float = 0.0675
    gear_ratio: float = 2.0
    gear_efficiency: float = 0.85
    wheel_mass_kg: float = 0.5
    wheel_inertia_kgm2: float = 0.0002
    viscous_friction_nms: float = 0.0132
    coulomb_friction_nm: float = 0.0
    torque_constant_nm_per_a: float = 0.6303
    back_emf_constant_vs: float | None = None
    inductance_h: float = 0.0172
    resistance_ohm: float = 0.7424
    wheel_damping_nms: float = 0.0

    def __post_init__(self) -> None:
        own = "DriveParams"
        _check(own, "wheel_radius_m", self.wheel_radius_m, low=0.0, high=2.0)
        _check(own, "gear_ratio", self.gear_ratio, low=0.0, high=1e4)
        _check(own, "gear_efficiency", self.gear_efficiency, low=0.0, high=1.0)
        _check(own, "wheel_mass_kg", self.wheel_mass_kg, low=0.0, high=1e4)
        _check(own, "wheel_inertia_kgm2", self.wheel_inertia_kgm2, low=0.0, high=1e3)
        _check(own, "viscous_friction_nms", self.viscous_friction_nms, low=0.0, high=1e3,
               low_open=False)
        _check(own, "coulomb_friction_nm", self.coulomb_friction_nm, low=0.0, high=1e3,
               low_open=False)
        _check(own, "torque_constant_nm_per_a", self.torque_constant_nm_per_a, low=0.0,
               high=1e3)
        if self.back_emf_constant_vs is not None:
            _check(own, "back_emf_constant_vs", self.back_emf_constant_vs, low=0.0, high=1e3)
        _check(own, "inductance_h", self.inductance_h, low=0.0, high=1e3)
        _check(own, "resistance_ohm", self.resistance_ohm, low=0.0, high=1e6)
        _check(own, "wheel_damping_nms", self.wheel_damping_nms, low=0.0, high=1e3,
               low_open=False)

    @property
    def ke_vs(self) -> float:
        """Back-EMF constant in use, K_e [V·s/rad] (K_t unless set)."""
        if self.back_emf_constant_vs is None:
            return float(self.torque_constant_nm_per_a)
        return float(self.back_emf_constant_vs)

    @property
    def wheel_diametral_inertia_kgm2(self) -> float:
        """Wheel inertia about a diameter [kg·m²]: J_W/2, the thin-disc relation."""
        return 0.5 * float(self.wheel_inertia_kgm2)


@dataclass(frozen=True, kw_only=True)
class ContactParams:
    """Wheel–floor contact of the MuJoCo plant (no counterpart in the analytic model).

    Attributes:
        wheel_friction: sliding friction coefficient of the tyres [-] (it must carry the
            launch force, about m/2 · a per wheel).
        wheel_solref_timeconst_s: contact stiffness time constant (MuJoCo solref[0]) [s].
        wheel_solref_dampratio: contact damping ratio (MuJoCo solref[1]) [-].
    """

    wheel_friction: float = 1.5
    wheel_solref_timeconst_s: float = 0.005
    wheel_solref_dampratio: float = 1.0

    def __post_init__(self) -> None:
        _check("ContactParams", "wheel_friction", self.wheel_friction, low=0.0, high=10.0)
        _check("ContactParams", "wheel_solref_timeconst_s", self.wheel_solref_timeconst_s,
               low=0.0, high=1.0)
        _check("ContactParams", "wheel_solref_dampratio", self.wheel_solref_dampratio,
               low=0.0, high=10.0)


@dataclass(frozen=True, kw_only=True)
class RobotParams:
    """The whole robot: chassis, two drive sides, caster, supply and contact.

    Attributes:
        chassis_mass_kg: chassis mass m_B, drive wheels excluded [kg].
        chassis_yaw_inertia_kgm2: chassis moment of inertia J_Z about the vertical axis through
            the axle midpoint, drive wheels excluded [kg·m²].
        half_track_m: half the distance between the wheel contact points, W [m].
        right: right drive side.
        left: left drive side.
        com_offset_m: chassis centre of mass ahead of the axle, toward the caster [m]. The
            caster needs it for static stability, and the caster stays on the floor in a
            launch up to g·com_offset_m/wheel_radius_m; the analytic model assumes 0
            (docs/model.md).
        caster_distance_m: caster contact point ahead of the axle [m].
        caster_radius_m: ball-caster radius [m].
        supply_voltage_v: supply voltage; terminal voltages are clipped to ± this [V].
        current_limit_a: optional armature current limit of the drive [A]; ``None``: none.
        input_delay_s: delay from a commanded (logged) terminal voltage to the motors [s]
            (a driver's or bus's latency): a voltage set at t acts from t + delay; 0: none.
        contact: wheel–floor contact of the MuJoCo plant.
    """

    chassis_mass_kg: float = 15.0
    chassis_yaw_inertia_kgm2: float = 0.35
    half_track_m: float = 0.2
    right: DriveParams = field(default_factory=DriveParams)
    left: DriveParams = field(default_factory=DriveParams)
    com_offset_m: float = 0.05
    caster_distance_m: float = 0.25
    caster_radius_m: float = 0.025
    supply_voltage_v: float = 24.0
    current_limit_a: float | None = None
    input_delay_s: float = 0.0
    contact: ContactParams = field(default_factory=ContactParams)

    def __post_init__(self) -> None:
        own = "RobotParams"
        _check(own, "chassis_mass_kg", self.chassis_mass_kg, low=0.0, high=1e5)
        _check(own, "chassis_yaw_inertia_kgm2", self.chassis_yaw_inertia_kgm2, low=0.0,
               high=1e5)
        _check(own, "half_track_m", self.half_track_m, low=0.0, high=10.0)
        for side in ("right", "left"):
            if not isinstance(getattr(self, side), DriveParams):
                raise ParameterError(
                    f"{own}.{side} must be a DriveParams, got {type(getattr(self, side)).__name__}")
        _check(own, "caster_distance_m", self.caster_distance_m, low=0.0, high=10.0)
        _check(own, "com_offset_m", self.com_offset_m, low=0.0, high=self.caster_distance_m,
               low_open=False, high_open=True)
        _check(own, "caster_radius_m", self.caster_radius_m, low=0.0,
               high=min(self.right.wheel_radius_m, self.left.wheel_radius_m))
        _check(own, "supply_voltage_v", self.supply_voltage_v, low=0.0, high=1e4)
        if self.current_limit_a is not None:
            _check(own, "current_limit_a", self.current_limit_a, low=0.0, high=1e5)
        _check(own, "input_delay_s", self.input_delay_s, low=0.0, high=10.0, low_open=False)
        if not isinstance(self.contact, ContactParams):
            raise ParameterError(
                f"{own}.contact must be a ContactParams, got {type(self.contact).__name__}")
        com_inertia = self.chassis_yaw_inertia_kgm2 - self.chassis_mass_kg * self.com_offset_m**2
        if com_inertia <= 0.0:
            raise ParameterError(
                f"{own}.chassis_yaw_inertia_kgm2 = {self.chassis_yaw_inertia_kgm2:g} must exceed "
                f"chassis_mass_kg·com_offset_m² = "
                f"{self.chassis_mass_kg * self.com_offset_m**2:g} (inertia about the axle)")

    def side(self, name: str) -> DriveParams:
        """The drive side called ``name`` ("right" or "left")."""
        if name not in ("right", "left"):
            raise ParameterError(f"drive side must be 'right' or 'left', got {name!r}")
        return self.right if name == "right" else self.left

    @property
    def total_mass_kg(self) -> float:
        """Mass of the whole robot m = m_B + m_WR + m_WL [kg]."""
        return self.chassis_mass_kg + self.right.wheel_mass_kg + self.left.wheel_mass_kg

    @property
    def total_yaw_inertia_kgm2(self) -> float:
        """Yaw inertia of the whole robot about the axle midpoint [kg·m²].

        J = J_Z + sum over wheels of (m_W·W² + J_W/2): each wheel as a point mass at ±W plus
        its own inertia about a vertical diameter.
        """
        w2 = self.half_track_m**2
        wheels = sum(d.wheel_mass_kg * w2 + d.wheel_diametral_inertia_kgm2
                     for d in (self.right, self.left))
        return self.chassis_yaw_inertia_kgm2 + wheels

    def with_overrides(self, overrides: dict[str, Any]) -> RobotParams:
        """A copy with fields replaced by a (possibly nested) mapping.

        Keys are field names; ``right``/``left``/``contact`` take mappings of their own fields,
        and ``drive`` a mapping applied to both sides; a side's own value wins over
        ``drive``'s. Unknown names raise ParameterError.
        """
        if not isinstance(overrides, dict):
            raise ParameterError(f"parameter overrides must be a table, got {overrides!r}")
        top = {f.name for f in dataclasses.fields(self)}
        for key in overrides:
            if key != "drive" and key not in top:
                raise ParameterError(
                    f"unknown parameter {key!r}; accepted: drive, {', '.join(sorted(top))}")
        changes: dict[str, Any] = {}
        both = overrides.get("drive")
        if both is not None:
            if not isinstance(both, dict):
                raise ParameterError(f"parameter 'drive' must be a table, got {both!r}")
            for side in ("right", "left"):
                changes[side] = _replace(getattr(self, side), both, "drive")
        for key, value in overrides.items():
            if key == "drive":
                continue
            if key in ("right", "left", "contact"):
                if not isinstance(value, dict):
                    raise ParameterError(f"parameter {key!r} must be a table, got {value!r}")
                # a side's own values win over the ones given to both sides in ``drive``
                changes[key] = _replace(changes.get(key, getattr(self, key)), value, key)
            else:
                changes[key] = value
        return dataclasses.replace(self, **changes)


def _replace(obj: Any, values: dict[str, Any], where: str) -> Any:
    names = {f.name for f in dataclasses.fields(obj)}
    for key in values:
        if key not in names:
            raise ParameterError(
                f"unknown parameter {where}.{key}; accepted: {', '.join(sorted(names))}")
    return dataclasses.replace(obj, **values)


PAPER_PARAMS = RobotParams()
"""Nominal parameters of paper Table 2 (plus the caster and contact of the twin)."""
