"""The parameters a fit may change, their names, and the scenario ``[parameters]`` layout.

Names are those of a scenario's ``[parameters]`` table: a chassis key (``half_track_m``), or
a side key prefixed by its side (``right.resistance_ohm``). On the command line a side key
without a side (``resistance_ohm``, or ``drive.resistance_ohm``) means both sides.

Fitted per side (:data:`SIDE_FIT`): R_a, L_a, K_e, K_t (standing for K_t·η_G: η_G is held and
only the product enters), B_m (standing for η_G·B_m), the dry friction τ_c (standing for
η_G·τ_c), r_W; and for the robot (:data:`CHASSIS_FIT`): the half-track W, the chassis mass m_B
and yaw inertia J_Z, and the drive's input delay. Everything else (gear ratio, efficiency,
wheel masses and inertias, supply, caster, contact) is held.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.names import SIDES
from ddwmr_twin.model.params import ContactParams, DriveParams, RobotParams

__all__ = ["SIDE_FIT", "CHASSIS_FIT", "FIT_NAMES", "UNITS", "NATURAL_ZERO", "value_of",
           "with_values", "parameters_table", "parse_fix", "side_keys", "top_keys", "fit_internal"]

SIDE_FIT = ("resistance_ohm", "inductance_h", "back_emf_constant_vs",
            "torque_constant_nm_per_a", "viscous_friction_nms", "coulomb_friction_nm",
            "wheel_radius_m")
CHASSIS_FIT = ("half_track_m", "chassis_mass_kg", "chassis_yaw_inertia_kgm2", "input_delay_s")
FIT_NAMES = tuple(f"{s}.{k}" for s in SIDES for k in SIDE_FIT) + CHASSIS_FIT
"""Every parameter a fit may change, in the order of the fit vector."""
UNITS = {"resistance_ohm": "Ω", "inductance_h": "H", "back_emf_constant_vs": "V·s/rad",
         "torque_constant_nm_per_a": "N·m/A", "viscous_friction_nms": "N·m·s/rad",
         "wheel_radius_m": "m", "half_track_m": "m", "chassis_mass_kg": "kg",
         "chassis_yaw_inertia_kgm2": "kg·m²", "gear_efficiency": "-",
         "coulomb_friction_nm": "N·m", "input_delay_s": "s"}
NATURAL_ZERO = ("viscous_friction_nms", "coulomb_friction_nm", "input_delay_s")
"""Parameters whose value may be 0 (no friction, no delay): 0 is their lower bound and an
estimate there is reported *at its bound*, not as a relative interval."""


def side_keys() -> tuple[str, ...]:
    """Keys of a drive side (``DriveParams`` fields)."""
    return tuple(f.name for f in dataclasses.fields(DriveParams))


def top_keys() -> tuple[str, ...]:
    """Chassis-level keys of ``[parameters]`` (``RobotParams`` fields but the tables)."""
    return tuple(f.name for f in dataclasses.fields(RobotParams)
                 if f.name not in ("right", "left", "contact"))


def _split(name: str) -> tuple[str | None, str]:
    side, _, key = name.rpartition(".")
    return (side or None), key


def value_of(params: RobotParams, name: str) -> float:
    """The value of parameter ``name`` (``right.resistance_ohm``, ``half_track_m``); K_e is
    the one in use (K_t when unset)."""
    side, key = _split(name)
    if side is None:
        return float(getattr(params, key))
    d = params.side(side)
    return d.ke_vs if key == "back_emf_constant_vs" else float(getattr(d, key))


def with_values(params: RobotParams, values: dict[str, float]) -> RobotParams:
    """A copy of ``params`` with the named values replaced (ParameterError if invalid)."""
    top: dict[str, Any] = {}
    sides: dict[str, dict[str, float]] = {"right": {}, "left": {}}
    for name, v in values.items():
        side, key = _split(name)
        if side is None:
            top[key] = float(v)
        else:
            sides[side][key] = float(v)
    for side, changes in sides.items():
        if changes:
            top[side] = dataclasses.replace(params.side(side), **changes)
    return dataclasses.replace(params, **top) if top else params


def fit_internal(params: RobotParams) -> RobotParams:
    """The parameters the fit's model works with: the analytic model has no caster, centre
    of mass offset or current limit, so they are set to values that constrain nothing
    (the output keeps the user's)."""
    return dataclasses.replace(params, com_offset_m=0.0, caster_radius_m=1e-9,
                               current_limit_a=None)


def parameters_table(params: RobotParams) -> dict[str, Any]:
    """``params`` in the layout of a scenario's ``[parameters]`` table, every key present
    (``back_emf_constant_vs`` explicit, ``current_limit_a`` ``None`` when unset)."""
    out: dict[str, Any] = {k: getattr(params, k) for k in top_keys()}
    for side in SIDES:
        d = params.side(side)
        row = {k: getattr(d, k) for k in side_keys()}
        row["back_emf_constant_vs"] = d.ke_vs
        out[side] = row
    out["contact"] = {f.name: getattr(params.contact, f.name)
                      for f in dataclasses.fields(ContactParams)}
    return out


def _accepted() -> str:
    return (", ".join(top_keys()) + "; per side (right./left./drive. or none for both): "
            + ", ".join(side_keys()))


def parse_fix(items: list[str], start: RobotParams) -> tuple[RobotParams, set[str]]:
    """The ``--fix NAME[=VALUE]`` items: the start parameters with the given values set, and
    the names of the fit list held.

    ``NAME`` holds a parameter at its starting value, ``NAME=VALUE`` sets it (SI) and holds
    it; a parameter outside the fit list (e.g. ``gear_ratio``) is always held, so giving it
    only makes sense with a value. Raises ParameterError naming an unknown name or a bad
    value, with the accepted names.
    """
    values: dict[str, float] = {}
    held: set[str] = set()
    for item in items:
        name, eq, text = item.partition("=")
        name = name.strip()
        side, key = _split(name)
        if side in (None, "drive") and key in side_keys():
            names = [f"{s}.{key}" for s in SIDES]
        elif side in SIDES and key in side_keys():
            names = [name]
        elif side is None and key in top_keys():
            names = [key]
        else:
            raise ParameterError(f"--fix {item!r}: unknown parameter {name!r}; accepted: "
                                 f"{_accepted()}")
        if eq:
            try:
                v = float(text)
            except ValueError:
                raise ParameterError(f"--fix {item!r}: {text.strip()!r} is not a number") \
                    from None
            if not math.isfinite(v):
                raise ParameterError(f"--fix {item!r}: the value must be finite")
            for n in names:
                values[n] = v
        held.update(n for n in names if n in FIT_NAMES)
    try:
        params = with_values(start, values) if values else start
    except ParameterError as exc:
        raise ParameterError(f"--fix: {exc}") from None
    return params, held
