"""The MuJoCo plant of a user's robot: its own MJCF file, through MjSpec, with the twin's
motors, sensors and parameters written in.

From the file (read again, checked unchanged since it was derived) the builder

- takes away what drove the wheels (:func:`~.source.strip_drives`) and puts our DC motor on
  each wheel hinge: the ``ddwmr.dcmotor`` actuator plugin, or a torque motor for the Python
  and native motor layers; floor, lights, cameras and everything else stay;
- negates a wheel axis that points right (:attr:`~.records.WheelFrame.flipped`), so a positive
  wheel speed drives forward on both sides;
- moves the chassis body's frame to the robot frame (REP-105 ``base_link``: axle midpoint at
  wheel-centre height, x forward, z up) without moving anything on it: its children go into a
  frame that holds the old placement, so the pose the plant reads and sets (the free joint)
  is the axle midpoint's whatever the file's frame; the robot starts at the origin on the
  floor, heading +x;
- writes the parameters: every body's mass properties explicitly (the chassis' so that
  the robot's total mass, centre of mass ahead of the axle and yaw inertia about the axle are
  the parameters'; the wheels' mass and axis inertia, the joint's armature kept; the other
  bodies as compiled), the half-track (the wheels moved along the axle), the wheel radii (the
  wheel's geoms scaled about the axis, the chassis lowered so that its casters stay on the
  floor), the wheel joints' damping and dry friction (``frictionloss`` η_G·i_G·τ_c with the
  paper robot's solref and solimp) and, where it differs from the file's, the wheel–floor
  contact (the wheel geoms then take priority over the floor). The caster's place and size
  are the file's: a different ``caster_distance_m`` or ``caster_radius_m`` is refused;
- adds a site at the robot frame and at each wheel centre and the sensors the plant reads
  (:data:`~ddwmr_twin.plants.mujoco.model.SENSOR_KEYS`, names prefixed ``ddwmr_``).

With the parameters as derived, the compiled plant has the file's masses, inertias and
geometry (to rounding: tests compare them to 1e-9).
"""

from __future__ import annotations

import hashlib

import mujoco
import numpy as np

from ddwmr_twin.errors import ParameterError, RobotFileError
from ddwmr_twin.model.names import SIDES
from ddwmr_twin.model.params import DriveParams, RobotParams
from ddwmr_twin.plants.mujoco.model import (
    DRY_FRICTION_SOLIMP,
    INTEGRATORS,
    SENSOR_KEYS,
    RobotNames,
)
from ddwmr_twin.plants.mujoco.plugin.config import PLUGIN_NAME, motor_config
from ddwmr_twin.plants.mujoco.robot.records import RobotModel, WheelFrame
from ddwmr_twin.plants.mujoco.robot.scaling import scale_wheel, write_inertial
from ddwmr_twin.plants.mujoco.robot.source import (
    compile_named,
    load_spec,
    prepare,
    strip_drives,
)

__all__ = ["PREFIX", "names_of", "build_robot_spec", "FIXED_KEYS", "check_fixed"]

PREFIX = "ddwmr_"
"""Prefix of the sites, sensors, actuators and plugin instances the twin adds."""

FIXED_KEYS = ("caster_distance_m", "caster_radius_m")
"""Parameters that are the file's geometry: a plant with other values is refused."""

_QUAT = mujoco.mjtOrientation.mjORIENTATION_QUAT


def names_of(robot: RobotModel) -> RobotNames:
    """The names the plant of ``robot`` relies on."""
    right, left = robot.wheels
    contacts = [("right_wheel", right.geoms), ("left_wheel", left.geoms)]
    contacts += [("caster" if k == 0 else f"caster_{k + 1}", (g,))
                 for k, g in enumerate(robot.casters)]
    return RobotNames(chassis=robot.source.chassis or "", wheel_joints=(right.joint, left.joint),
                      wheel_bodies=(right.body, left.body),
                      actuators=tuple(f"{PREFIX}{s}_wheel_motor" for s in SIDES),
                      sensor_prefix=PREFIX, contacts=tuple(contacts), floor=robot.floor)


def _mat(q: tuple[float, ...]) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)


def _quat(rot: np.ndarray) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, float).ravel())
    return q.tolist()


def check_fixed(robot: RobotModel, params: RobotParams) -> None:
    """ParameterError if ``params`` move or resize the caster (:data:`FIXED_KEYS`)."""
    for key in FIXED_KEYS:
        have, want = getattr(robot.params, key), getattr(params, key)
        if want != have:
            raise ParameterError(
                f"{key} = {want:g} m, but {robot.name}'s caster gives {have:g} m: the caster's "
                "place and size are the file's geometry; edit the MJCF to change them (the "
                "design model may differ: [controller_model])")


def _load(robot: RobotModel) -> mujoco.MjSpec:
    path = robot.source.path
    try:
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as exc:
        raise RobotFileError(f"cannot read robot model {str(path)!r}: {exc}") from None
    if digest != robot.file_sha256:
        raise RobotFileError(f"{robot.name} changed since its design model was derived; "
                             "load the scenario again")
    spec = load_spec(path)
    prepare(spec)
    return spec


def _reframe(spec: mujoco.MjSpec, robot: RobotModel, drop_m: float, z_m: float) -> None:
    """The chassis body's frame moved to the robot frame (module docstring); its content
    lowered by ``drop_m`` [m] in it; the body placed at height ``z_m`` [m]."""
    chassis = spec.body(robot.source.chassis)
    r_b = _mat(robot.base_quat)
    p_b = np.array(robot.base_pos_m)
    frames = list(chassis.frames)          # the file's, before the holder joins them
    holder = chassis.add_frame()
    holder.pos = (-r_b.T @ p_b + np.array([0.0, 0.0, -drop_m])).tolist()
    holder.quat = _quat(r_b.T)
    wheel_bodies = {w.body for w in robot.wheels}
    for items in (chassis.geoms, chassis.sites, chassis.cameras, chassis.lights,
                  chassis.bodies):
        for el in items:
            if el.frame is None and el.name not in wheel_bodies:
                el.set_frame(holder)
    for fr in frames:
        if fr.frame is None:
            fr.set_frame(holder)
    chassis.pos = [0.0, 0.0, z_m]
    chassis.alt.type = _QUAT
    chassis.quat = [1.0, 0.0, 0.0, 0.0]
    if not robot.free_joint:
        chassis.add_freejoint()


def _place_wheel(spec: mujoco.MjSpec, wf: WheelFrame, shift: np.ndarray) -> None:
    """Wheel body ``wf`` (a child of the chassis, whose frame is now the robot frame) at its
    robot-frame pose moved by ``shift`` [m], outside any frame of the file."""
    body = spec.body(wf.body)
    holder = body.parent.add_frame()
    body.set_frame(holder)
    body.pos = (np.array(wf.body_pos_m) + shift).tolist()
    body.alt.type = _QUAT
    body.quat = list(wf.body_quat)
    if wf.flipped:
        joint = spec.joint(wf.joint)
        joint.axis = (-np.asarray(joint.axis, float)).tolist()


def _valid_tensor(t: np.ndarray) -> bool:
    vals = np.linalg.eigvalsh(0.5 * (t + t.T))
    return bool(vals[0] > 0.0 and vals[0] + vals[1] >= vals[2] * (1.0 - 1e-9))


def build_robot_spec(robot: RobotModel, params: RobotParams, *, timestep_s: float,
                     integrator: str, wheel_actuators: str) -> tuple[mujoco.MjSpec, RobotNames]:
    """The plant's MjSpec of ``robot`` with ``params`` written in (module docstring), and the
    names the plant relies on in it.

    Raises:
        RobotFileError: the file changed or no longer reads. ParameterError: parameters the
            file's geometry cannot take (a caster elsewhere, a mesh wheel of another radius,
            an inertia no mass distribution has).
        PluginUnavailable: ``wheel_actuators == "plugin"`` and the plugin cannot be loaded.
    """
    check_fixed(robot, params)
    if wheel_actuators == "plugin":
        from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin

        ensure_plugin()
    spec = _load(robot)
    model, _ = compile_named(spec, robot.source.path)
    ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, w.joint)
                for w in robot.wheels)
    strip_drives(spec, model, ids, robot.name)
    spec.option.timestep = float(timestep_s)
    spec.option.integrator = INTEGRATORS[integrator]
    spec.compiler.settotalmass = -1.0       # the masses are written explicitly
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO
    base = robot.params
    d_r = [params.side(s).wheel_radius_m - base.side(s).wheel_radius_m for s in SIDES]
    drop = 0.5 * (d_r[0] + d_r[1])
    r_mean = 0.5 * (params.right.wheel_radius_m + params.left.wheel_radius_m)
    _reframe(spec, robot, drop, robot.floor_z_m + r_mean)
    d_w = params.half_track_m - base.half_track_m
    wheel_masses = []
    for k, (side, wf, sign) in enumerate(zip(SIDES, robot.wheels, (-1.0, 1.0), strict=True)):
        shift = np.array([0.0, sign * d_w, d_r[k] - drop])
        _place_wheel(spec, wf, shift)
        wheel_masses += scale_wheel(spec, wf, params.side(side), base.side(side), shift)
    _chassis_inertial(spec, robot, params, drop, wheel_masses)
    _others_inertial(spec, model, robot)
    _contact(spec, robot, params)
    for side, wf in zip(SIDES, robot.wheels, strict=True):
        joint = spec.joint(wf.joint)
        joint.damping = [params.side(side).wheel_damping_nms, *list(joint.damping)[1:]]
        _dry_friction(joint, params.side(side), timestep_s)
    names = names_of(robot)
    _sensors(spec, robot, names)
    _actuators(spec, params, names, wheel_actuators)
    return spec, names


def _dry_friction(joint: mujoco.MjsJoint, drive: DriveParams, timestep_s: float) -> None:
    """The motor's dry friction on the wheel hinge as :func:`~ddwmr_twin.plants.mujoco.model.
    build_spec` writes it: ``frictionloss`` η_G·i_G·τ_c [N·m at the wheel] (0: none, whatever
    the file had), ``solref`` (2·timestep, 1), :data:`DRY_FRICTION_SOLIMP`."""
    joint.frictionloss = drive.gear_efficiency * drive.gear_ratio * drive.coulomb_friction_nm
    if joint.frictionloss > 0.0:
        joint.solref_friction = [2.0 * float(timestep_s), 1.0]
        joint.solimp_friction = list(DRY_FRICTION_SOLIMP)


def _chassis_inertial(spec: mujoco.MjSpec, robot: RobotModel, params: RobotParams,
                      drop: float, wheel_masses: list[tuple[float, np.ndarray, np.ndarray]]
                      ) -> None:
    """The chassis body's mass, centre of mass and inertia (robot frame) such that the robot
    has ``params``' total mass, centre of mass ahead of the axle and yaw inertia."""
    own, others = robot.chassis_body, robot.chassis_others
    m_others = sum(b.mass_kg for b in others)
    m0 = params.chassis_mass_kg - m_others
    if not m0 > 0.0:
        raise ParameterError(f"chassis_mass_kg = {params.chassis_mass_kg:g} kg is not more "
                             f"than the chassis' other bodies in {robot.name} "
                             f"({m_others:g} kg)")
    x = (params.chassis_mass_kg * params.com_offset_m
         - sum(b.mass_kg * b.com_m[0] for b in others)) / m0
    com = np.array([x, own.com_m[1], own.com_m[2] - drop])
    j_rest = sum(b.yaw_about_origin() for b in others)
    for m, c, t in wheel_masses:
        j_rest += float(t[2, 2] + m * (c[0] ** 2 + c[1] ** 2))
    izz = params.total_yaw_inertia_kgm2 - j_rest - m0 * (com[0] ** 2 + com[1] ** 2)
    t0 = own.tensor() * (m0 / own.mass_kg) if own.mass_kg > 0.0 else np.zeros((3, 3))
    tensor = t0 + (izz - t0[2, 2]) * np.diag([0.5, 0.5, 1.0])
    if not _valid_tensor(tensor):
        raise ParameterError(
            f"chassis_yaw_inertia_kgm2 = {params.chassis_yaw_inertia_kgm2:g} kg·m² with "
            f"chassis_mass_kg = {params.chassis_mass_kg:g} kg and com_offset_m = "
            f"{params.com_offset_m:g} m leaves the chassis of {robot.name} a yaw inertia about "
            f"its centre of mass of {izz:g} kg·m², which no mass distribution has")
    write_inertial(spec.body(robot.source.chassis), m0, com, tensor)


def _others_inertial(spec: mujoco.MjSpec, model: mujoco.MjModel, robot: RobotModel) -> None:
    """The other chassis bodies' inertials as compiled (body frame), explicitly."""
    for bm in robot.chassis_others:
        if bm.mass_kg <= 0.0:
            continue
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, bm.name)
        rot = _mat(tuple(model.body_iquat[b]))
        write_inertial(spec.body(bm.name), float(model.body_mass[b]), model.body_ipos[b],
                       rot @ np.diag(model.body_inertia[b]) @ rot.T)


def _contact(spec: mujoco.MjSpec, robot: RobotModel, params: RobotParams) -> None:
    """The wheel–floor contact of ``params``, where it differs from the file's: on the wheels'
    collision geoms, which then take priority over the floor."""
    want, have = params.contact, robot.params.contact
    if want == have:
        return
    floor = spec.geom(robot.floor)
    for wf in robot.wheels:
        for name in wf.geoms:
            g = spec.geom(name)
            g.friction = [want.wheel_friction, g.friction[1], g.friction[2]]
            g.solref = [want.wheel_solref_timeconst_s, want.wheel_solref_dampratio]
            g.priority = max(g.priority, floor.priority + 1)
            g.condim = max(int(g.condim), 3)


def _unique(spec: mujoco.MjSpec, find, name: str, robot: RobotModel) -> str:
    if find(name) is not None:
        raise RobotFileError(f"{robot.name} already has an element named {name!r}; the twin "
                             f"adds its own under the prefix {PREFIX!r}: rename yours")
    return name


def _sensors(spec: mujoco.MjSpec, robot: RobotModel, names: RobotNames) -> None:
    """The robot-frame and wheel-centre sites and the sensors the plant reads."""
    chassis = spec.body(robot.source.chassis)
    base = _unique(spec, spec.site, f"{PREFIX}base_link", robot)
    chassis.add_site(name=base, pos=[0.0, 0.0, 0.0], size=[0.01, 0.0, 0.0], group=5)
    site = mujoco.mjtObj.mjOBJ_SITE
    s = mujoco.mjtSensor
    for key, kind in (("chassis_pos", s.mjSENS_FRAMEPOS), ("chassis_quat", s.mjSENS_FRAMEQUAT),
                      ("chassis_linvel", s.mjSENS_FRAMELINVEL),
                      ("chassis_angvel", s.mjSENS_FRAMEANGVEL)):
        spec.add_sensor(name=_unique(spec, spec.sensor, names.sensor(key), robot), type=kind,
                        objtype=site, objname=base)
    centres = []
    for side, wf in zip(SIDES, robot.wheels, strict=True):
        body = spec.body(wf.body)
        rot = _mat(wf.body_quat)
        local = rot.T @ (np.array(wf.centre_m) - np.array(wf.body_pos_m))
        name = _unique(spec, spec.site, f"{PREFIX}{side}_wheel_centre", robot)
        body.add_site(name=name, pos=local.tolist(), size=[0.005, 0.0, 0.0], group=5)
        centres.append(name)
    for side, wf in zip(SIDES, robot.wheels, strict=True):
        spec.add_sensor(name=_unique(spec, spec.sensor, names.sensor(f"{side}_wheel_speed"),
                                     robot), type=s.mjSENS_JOINTVEL,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=wf.joint)
    for side, centre in zip(SIDES, centres, strict=True):
        for key, kind in (("angvel", s.mjSENS_FRAMEANGVEL), ("linvel", s.mjSENS_FRAMELINVEL)):
            spec.add_sensor(name=_unique(spec, spec.sensor, names.sensor(f"{side}_wheel_{key}"),
                                         robot), type=kind, objtype=site, objname=centre)
    assert len(SENSOR_KEYS) == 10


def _actuators(spec: mujoco.MjSpec, params: RobotParams, names: RobotNames, kind: str) -> None:
    """Our motor on each wheel hinge: the plugin (its config from ``params``) or a torque
    motor (gear 1, the Python and native layers')."""
    if kind == "plugin":
        spec.activate_plugin(PLUGIN_NAME)
    for side, joint, act_name in zip(SIDES, names.wheel_joints, names.actuators, strict=True):
        act = spec.add_actuator(name=act_name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                target=joint)
        act.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        if kind != "plugin":
            continue
        inst = spec.add_plugin(name=f"{act_name}_dcmotor", plugin_name=PLUGIN_NAME,
                               active=True)
        inst.config = motor_config(params, side)
        act.plugin.name = inst.name
        act.plugin.plugin_name = PLUGIN_NAME
        act.plugin.active = True
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-params.supply_voltage_v, params.supply_voltage_v]
