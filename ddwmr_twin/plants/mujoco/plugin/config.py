"""The plugin's name and its config attributes from :class:`~ddwmr_twin.model.params.RobotParams`.

Each wheel actuator of ``models/ddwmr.xml`` is an instance of the actuator plugin
``ddwmr.dcmotor`` (``dcmotor.c``) with these attributes (SI); the loader
(:func:`ddwmr_twin.plants.mujoco.model.build_spec`) writes them from the parameters. Values are
written with ``repr``, which the plugin's ``strtod`` reads back to the same double.
"""

from __future__ import annotations

from ddwmr_twin.model.params import RobotParams

__all__ = ["PLUGIN_NAME", "PLUGIN_VERSION", "ATTRIBUTES", "NSTATE", "motor_config",
           "plugin_message"]

PLUGIN_NAME = "ddwmr.dcmotor"
"""The registered name of the actuator plugin (the MJCF ``plugin`` attribute)."""

PLUGIN_VERSION = 1
"""The interface version of ``dcmotor.c`` this Python side expects: its
``DDWMR_PLUGIN_VERSION``, compiled into the library's version string and compared before a
library is loaded (:mod:`.library`). It changes with anything the Python side relies on: the
attributes, the state layout, the exported functions, the arithmetic."""

ATTRIBUTES = ("resistance_ohm", "inductance_h", "torque_constant_nm_per_a",
              "back_emf_constant_vs", "gear_ratio", "gear_efficiency", "viscous_friction_nms",
              "supply_voltage_v", "current_limit_a")
"""Config attributes of one instance, in the plugin's order."""

NSTATE = 7
"""Plugin state per instance: the current [A] (index 0), the current and torque of the step
under way, the time the current holds at, the motor speed at the start of the last step and
of the step under way [rad/s], and the timestep of the former (see ``dcmotor.c``)."""


def motor_config(params: RobotParams, side: str) -> dict[str, str]:
    """Config attributes of the ``side`` ("right" or "left") motor for ``params``."""
    d = params.side(side)
    ilim = params.current_limit_a
    values = {
        "resistance_ohm": d.resistance_ohm,
        "inductance_h": d.inductance_h,
        "torque_constant_nm_per_a": d.torque_constant_nm_per_a,
        "back_emf_constant_vs": d.ke_vs,
        "gear_ratio": d.gear_ratio,
        "gear_efficiency": d.gear_efficiency,
        "viscous_friction_nms": d.viscous_friction_nms,
        "supply_voltage_v": params.supply_voltage_v,
    }
    out = {k: repr(float(v)) for k, v in values.items()}
    out["current_limit_a"] = "none" if ilim is None else repr(float(ilim))
    return out


def plugin_message(error_text: str) -> str | None:
    """The plugin's own line in a MuJoCo compile error (``dcmotor.c``'s init refused an
    instance: a bad config attribute, a transmission other than a hinge with gear 1), or
    ``None``. MuJoCo wraps it in "plugin->init failed for plugin id N" and repeats it."""
    for line in str(error_text).splitlines():
        at = line.find(f"{PLUGIN_NAME}: ")
        if at >= 0:
            return line[at:].strip()
    return None
