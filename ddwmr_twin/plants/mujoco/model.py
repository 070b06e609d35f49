"""The MuJoCo model of the robot: ``models/ddwmr.xml`` rebuilt through ``mujoco.MjSpec``.

Everything is found by name; an element the twin relies on that is missing is a ModelError.
:func:`build_model` writes every mass property, length, contact setting and motor constant of
:class:`~ddwmr_twin.model.params.RobotParams` into the spec, so the compiled model always equals
the parameters (the XML holds the nominal values and is loadable on its own, with the plugin).

The XML's wheel actuators are instances of the DC-motor actuator plugin ``ddwmr.dcmotor``
(:mod:`ddwmr_twin.plants.mujoco.plugin`). ``wheel_actuators="plugin"`` keeps them (the plugin
library is built and loaded first) and writes the motor constants into their config;
``"torque"`` reads the XML with both replaced by plain torque motors (gear 1, unlimited), the
actuators the Python and native motor layers drive; that needs no plugin library.

A motor's dry friction (``coulomb_friction_nm``) is the wheel hinge's ``frictionloss``
(η_G·i_G·τ_c at the wheel), a constraint MuJoCo's solver holds exactly up to that torque: the
same for every motor layer (plugin, Python, native), none of which models it itself.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco

from ddwmr_twin.errors import ModelError, ParameterError
from ddwmr_twin.io.resources import model_path
from ddwmr_twin.model.names import DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S, INTEGRATOR_NAMES, SIDES
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.mujoco.plugin.config import PLUGIN_NAME, motor_config, plugin_message
from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin

__all__ = ["SIDES", "CHASSIS_INERTIA_RATIO", "DRY_FRICTION_SOLIMP", "INTEGRATORS",
           "WHEEL_ACTUATORS", "build_spec", "compile_spec", "build_model", "torque_motor_xml",
           "RobotHandles", "RobotNames", "PAPER_NAMES", "SENSOR_KEYS", "yaw_of"]

WHEEL_ACTUATORS = ("plugin", "torque")
"""What drives the wheel hinges in :func:`build_spec`: the XML's ``ddwmr.dcmotor`` plugin
instances, or plain torque motors in their place."""

DRY_FRICTION_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
"""Impedance of the wheel hinges' dry friction (MuJoCo ``frictionloss``, with ``solref``
(2·timestep, 1)): nearly hard, so a stuck wheel stays still (measured on Table 2's robot
with 0.05 N·m at the motor: 7e-6 rad/s of creep under 70 % of the break-away torque, against
0.03 rad/s, nearly the free speed, with MuJoCo's default impedance)."""

CHASSIS_INERTIA_RATIO = 0.6
"""Roll and pitch inertia of the chassis as a fraction of its yaw inertia about its centre of
mass (a flat box); they do not enter the planar dynamics."""

INTEGRATORS = {name: getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}")
               for name in INTEGRATOR_NAMES}
"""MuJoCo integrator enums by name (:data:`ddwmr_twin.model.names.INTEGRATOR_NAMES`)."""

_BODIES = ("chassis", "right_wheel", "left_wheel")
_JOINTS = ("chassis_free", "right_wheel", "left_wheel")
_GEOMS = ("floor", "caster", "right_wheel_contact", "left_wheel_contact", "right_wheel_tyre",
          "left_wheel_tyre", "right_wheel_spoke", "left_wheel_spoke")
_ACTUATORS = ("right_wheel_torque", "left_wheel_torque")
SENSOR_KEYS = ("chassis_pos", "chassis_quat", "chassis_linvel", "chassis_angvel",
               "right_wheel_speed", "left_wheel_speed", "right_wheel_angvel",
               "right_wheel_linvel", "left_wheel_angvel", "left_wheel_linvel")
"""The sensors the plant reads (``sensor_prefix`` + key): the robot frame's position,
orientation, linear and angular velocity (world frame), the wheel hinges' speeds, each wheel
centre's angular and linear velocity (world frame)."""
_SENSORS = SENSOR_KEYS


@dataclass(frozen=True)
class RobotNames:
    """The names of what the plant relies on in a compiled robot model.

    The defaults are ``models/ddwmr.xml``'s; a user's robot built from its own MJCF
    (:mod:`ddwmr_twin.plants.mujoco.robot.build`) has its own chassis, wheels and contact
    geoms and the twin's actuators and sensors under a prefix.

    Attributes:
        chassis: the chassis body (its frame is the robot frame: axle midpoint, x forward,
            z up; its free joint is the plant's pose).
        wheel_joints, wheel_bodies: the (right, left) wheel hinges and their bodies.
        actuators: the (right, left) wheel actuators.
        sensor_prefix: prefix of the :data:`SENSOR_KEYS` sensors.
        contacts: the contact geoms the trace watches: (name in the trace, geom names), the
            wheels first (right, left), then the casters.
        floor: the floor plane geom.
    """

    chassis: str = "chassis"
    wheel_joints: tuple[str, str] = ("right_wheel", "left_wheel")
    wheel_bodies: tuple[str, str] = ("right_wheel", "left_wheel")
    actuators: tuple[str, str] = _ACTUATORS
    sensor_prefix: str = ""
    contacts: tuple[tuple[str, tuple[str, ...]], ...] = (
        ("right_wheel", ("right_wheel_contact",)), ("left_wheel", ("left_wheel_contact",)),
        ("caster", ("caster",)))
    floor: str = "floor"

    def sensor(self, key: str) -> str:
        """The name of sensor ``key`` (one of :data:`SENSOR_KEYS`)."""
        return self.sensor_prefix + key


PAPER_NAMES = RobotNames()
"""The names of ``models/ddwmr.xml``."""


def _need(found, kind: str, name: str):
    if found is None:
        raise ModelError(f"MJCF model {model_path().name} has no {kind} named {name!r}")
    return found


@functools.lru_cache(maxsize=4)
def _torque_xml(path: str, mtime_ns: int) -> str:
    root = ET.parse(path).getroot()
    for ext in root.findall("extension"):
        for el in ext.findall("plugin"):
            if el.get("plugin") == PLUGIN_NAME:
                ext.remove(el)
        if len(ext) == 0:
            root.remove(ext)
    for act in root.findall("actuator"):
        for i, el in enumerate(list(act)):
            if el.tag == "plugin" and el.get("plugin") == PLUGIN_NAME:
                keep = {k: v for k, v in el.attrib.items()
                        if k not in ("plugin", "instance", "actdim", "ctrlrange", "ctrllimited")}
                motor = ET.Element("motor", keep)
                motor.tail = el.tail
                act.remove(el)
                act.insert(i, motor)
    return ET.tostring(root, encoding="unicode")


def torque_motor_xml(path: str | Path | None = None) -> str:
    """The MJCF text of ``path`` (default: ``models/ddwmr.xml``) with every ``ddwmr.dcmotor``
    actuator replaced by a torque motor of the same name and transmission (no control range)
    and the plugin's declaration dropped: loadable without the plugin library."""
    p = Path(path) if path is not None else model_path()
    return _torque_xml(str(p), p.stat().st_mtime_ns)


def build_spec(params: RobotParams, *, timestep_s: float = DEFAULT_TIMESTEP_S,
               integrator: str = DEFAULT_INTEGRATOR,
               wheel_actuators: str = "plugin") -> mujoco.MjSpec:
    """The robot's MjSpec with ``params`` written in (not compiled).

    Args:
        params: robot parameters.
        timestep_s: physics timestep [s], in (0, 0.01].
        integrator: one of ``euler``, ``implicit``, ``implicitfast``, ``rk4``.
        wheel_actuators: ``"plugin"`` (the XML's ``ddwmr.dcmotor`` instances, configured from
            ``params``) or ``"torque"`` (plain torque motors instead; no plugin library needed).

    Raises:
        PluginUnavailable: ``"plugin"``, and the plugin cannot be built or loaded here.
    """
    if not (isinstance(timestep_s, (int, float)) and math.isfinite(timestep_s)
            and 0.0 < timestep_s <= 0.01):
        raise ParameterError(f"timestep_s must be in (0, 0.01] s, got {timestep_s!r}")
    if integrator not in INTEGRATORS:
        raise ParameterError(
            f"integrator {integrator!r} is unknown; accepted: {', '.join(INTEGRATORS)}")
    if wheel_actuators not in WHEEL_ACTUATORS:
        raise ParameterError(f"wheel_actuators {wheel_actuators!r} is unknown; accepted: "
                             f"{', '.join(WHEEL_ACTUATORS)}")
    path = model_path()
    if wheel_actuators == "plugin":
        ensure_plugin()
        spec = mujoco.MjSpec.from_file(str(path))
    else:
        spec = mujoco.MjSpec.from_string(torque_motor_xml(path))
        spec.modelfiledir = str(path.parent)
    spec.option.timestep = float(timestep_s)
    spec.option.integrator = INTEGRATORS[integrator]
    for name in _JOINTS:
        _need(spec.joint(name), "joint", name)
    for name in _ACTUATORS:
        _need(spec.actuator(name), "actuator", name)
    for name in _SENSORS:
        _need(spec.sensor(name), "sensor", name)

    r_mean = 0.5 * (params.right.wheel_radius_m + params.left.wheel_radius_m)
    chassis = _need(spec.body("chassis"), "body", "chassis")
    chassis.pos = [0.0, 0.0, r_mean]
    chassis.mass = params.chassis_mass_kg
    chassis.ipos = [params.com_offset_m, 0.0, 0.0]
    chassis.iquat = [1.0, 0.0, 0.0, 0.0]
    izz = params.chassis_yaw_inertia_kgm2 - params.chassis_mass_kg * params.com_offset_m**2
    chassis.inertia = [CHASSIS_INERTIA_RATIO * izz, CHASSIS_INERTIA_RATIO * izz, izz]
    chassis.explicitinertial = True

    caster = _need(spec.geom("caster"), "geom", "caster")
    caster.size = [params.caster_radius_m, 0.0, 0.0]
    caster.pos = [params.caster_distance_m, 0.0, params.caster_radius_m - r_mean]

    contact = params.contact
    for side, y_sign in (("right", -1.0), ("left", 1.0)):
        drive = params.side(side)
        body = _need(spec.body(f"{side}_wheel"), "body", f"{side}_wheel")
        body.pos = [0.0, y_sign * params.half_track_m, drive.wheel_radius_m - r_mean]
        body.mass = drive.wheel_mass_kg
        body.ipos = [0.0, 0.0, 0.0]
        jd = drive.wheel_diametral_inertia_kgm2
        body.inertia = [jd, drive.wheel_inertia_kgm2, jd]
        body.explicitinertial = True
        hinge = _need(spec.joint(f"{side}_wheel"), "joint", f"{side}_wheel")
        hinge.damping = [drive.wheel_damping_nms, *hinge.damping[1:]]
        wheel = _need(spec.geom(f"{side}_wheel_contact"), "geom", f"{side}_wheel_contact")
        wheel.size = [drive.wheel_radius_m, 0.0, 0.0]
        wheel.friction = [contact.wheel_friction, wheel.friction[1], wheel.friction[2]]
        wheel.solref = [contact.wheel_solref_timeconst_s, contact.wheel_solref_dampratio]
        tyre = _need(spec.geom(f"{side}_wheel_tyre"), "geom", f"{side}_wheel_tyre")
        tyre.size = [drive.wheel_radius_m, tyre.size[1], 0.0]
        spoke = _need(spec.geom(f"{side}_wheel_spoke"), "geom", f"{side}_wheel_spoke")
        spoke.size = [0.8 * drive.wheel_radius_m, spoke.size[1], spoke.size[2]]
        if drive.coulomb_friction_nm > 0.0:   # the motor's dry friction, through the gearbox
            hinge = spec.joint(f"{side}_wheel")
            hinge.frictionloss = (drive.gear_efficiency * drive.gear_ratio
                                  * drive.coulomb_friction_nm)
            hinge.solref_friction = [2.0 * float(timestep_s), 1.0]
            hinge.solimp_friction = list(DRY_FRICTION_SOLIMP)
        if wheel_actuators == "plugin":
            _configure_motor(spec, params, side)
    return spec


def _configure_motor(spec: mujoco.MjSpec, params: RobotParams, side: str) -> None:
    """Write the ``side`` motor's constants into its plugin instance (and the supply into its
    control range, the range of MuJoCo's viewer sliders)."""
    name = f"{side}_wheel_torque"
    act = _need(spec.actuator(name), "actuator", name)
    if act.plugin.plugin_name != PLUGIN_NAME or not act.plugin.active:
        raise ModelError(f"MJCF actuator {name!r} is not an instance of the {PLUGIN_NAME} "
                         "plugin")
    act.plugin.config = motor_config(params, side)
    act.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = [-params.supply_voltage_v, params.supply_voltage_v]


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile ``spec``; a compiler error becomes a one-line ModelError."""
    try:
        return spec.compile()
    except ValueError as exc:  # mujoco reports compile errors as ValueError
        text = plugin_message(str(exc)) or str(exc)     # the plugin's line alone, if it refused
        raise ModelError(
            f"MuJoCo could not compile the robot model: {text}".replace("\n", " ")) from None


def build_model(params: RobotParams, *, timestep_s: float = DEFAULT_TIMESTEP_S,
                integrator: str = DEFAULT_INTEGRATOR,
                wheel_actuators: str = "plugin") -> mujoco.MjModel:
    """Compiled MjModel for ``params`` (see :func:`build_spec`)."""
    return compile_spec(build_spec(params, timestep_s=timestep_s, integrator=integrator,
                                   wheel_actuators=wheel_actuators))


@dataclass(frozen=True)
class RobotHandles:
    """Indices of the named elements in a compiled model, resolved once by name.

    Attributes:
        free_qpos: qpos address of the chassis free joint (7 values: pos, quat).
        free_dof: dof address of the chassis free joint (6 values).
        wheel_dof: dof address of the (right, left) wheel hinges.
        wheel_qpos: qpos address of the (right, left) wheel hinges.
        actuator: actuator ids of the (right, left) wheel drives.
        pos_adr, quat_adr, linvel_adr, angvel_adr: sensordata addresses of the chassis sensors.
        wheel_speed_adr: sensordata addresses of the (right, left) wheel-speed sensors.
        wheel_angvel_adr, wheel_linvel_adr: sensordata addresses of the (right, left) wheel
            bodies' angular and linear velocity sensors (at the wheel centre, world frame).
        chassis_body: body id of the chassis.
    """

    free_qpos: int
    free_dof: int
    wheel_dof: tuple[int, int]
    wheel_qpos: tuple[int, int]
    actuator: tuple[int, int]
    pos_adr: int
    quat_adr: int
    linvel_adr: int
    angvel_adr: int
    wheel_speed_adr: tuple[int, int]
    wheel_angvel_adr: tuple[int, int]
    wheel_linvel_adr: tuple[int, int]
    chassis_body: int

    @classmethod
    def resolve(cls, model: mujoco.MjModel, names: RobotNames = PAPER_NAMES) -> RobotHandles:
        """Look every element of ``names`` up in ``model``; ModelError if one is missing. The
        chassis' free joint is the chassis body's joint."""

        def ident(kind: mujoco.mjtObj, name: str) -> int:
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise ModelError(f"compiled model has no {kind.name[6:].lower()} named {name!r}")
            return i

        def joint(name: str) -> int:
            return ident(mujoco.mjtObj.mjOBJ_JOINT, name)

        def sensor(key: str) -> int:
            return int(model.sensor_adr[ident(mujoco.mjtObj.mjOBJ_SENSOR, names.sensor(key))])

        chassis = ident(mujoco.mjtObj.mjOBJ_BODY, names.chassis)
        free = int(model.body_jntadr[chassis])
        if free < 0 or int(model.jnt_type[free]) != mujoco.mjtJoint.mjJNT_FREE:
            raise ModelError(f"compiled model: body {names.chassis!r} has no free joint")
        wheels = tuple(joint(n) for n in names.wheel_joints)
        return cls(
            free_qpos=int(model.jnt_qposadr[free]),
            free_dof=int(model.jnt_dofadr[free]),
            wheel_dof=tuple(int(model.jnt_dofadr[j]) for j in wheels),
            wheel_qpos=tuple(int(model.jnt_qposadr[j]) for j in wheels),
            actuator=tuple(ident(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names.actuators),
            pos_adr=sensor("chassis_pos"),
            quat_adr=sensor("chassis_quat"),
            linvel_adr=sensor("chassis_linvel"),
            angvel_adr=sensor("chassis_angvel"),
            wheel_speed_adr=tuple(sensor(f"{s}_wheel_speed") for s in SIDES),
            wheel_angvel_adr=tuple(sensor(f"{s}_wheel_angvel") for s in SIDES),
            wheel_linvel_adr=tuple(sensor(f"{s}_wheel_linvel") for s in SIDES),
            chassis_body=chassis,
        )


def yaw_of(w: float, x: float, y: float, z: float) -> float:
    """Heading (rotation about world z) of the unit quaternion (w, x, y, z), in (-π, π] [rad]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
