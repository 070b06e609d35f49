"""The figures of the design model, computed from a compiled file at its initial pose
(``mj_forward``), with the file's element each one comes from (the rules:
:mod:`ddwmr_twin.plants.mujoco.robot.derive`)."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from ddwmr_twin.errors import ParameterError, RobotFileError
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams
from ddwmr_twin.plants.mujoco.robot import geometry as geo
from ddwmr_twin.plants.mujoco.robot.records import (
    Derived,
    RobotFrame,
    RobotModel,
    WheelFrame,
    quat_of,
)
from ddwmr_twin.plants.mujoco.robot.source import AXIS_TOLERANCE, RobotSource, Structure, subtree

__all__ = ["design", "CASTER_TOLERANCE_M", "MOTOR_KEYS", "motor_friction_nm"]

CASTER_TOLERANCE_M = 1e-3
"""A chassis geom whose lowest point is within this of the wheels' lowest point (or 2 % of
the wheel radius, the larger) touches the floor: a caster [m]."""

MOTOR_KEYS = ("gear_ratio", "gear_efficiency", "viscous_friction_nms",
              "torque_constant_nm_per_a", "back_emf_constant_vs", "inductance_h",
              "resistance_ohm")
"""Drive keys an MJCF file does not hold (Table 2's until ``[parameters]`` gives them)."""

_O = mujoco.mjtObj
_UP = np.array([0.0, 0.0, 1.0])


def motor_friction_nm(frictionloss_nm: float, drive: Any) -> float:
    """The motor's dry friction ``coulomb_friction_nm`` [N·m at the motor shaft] of a wheel
    joint's ``frictionloss_nm`` [N·m at the wheel] through ``drive``'s gearbox: τ_c =
    frictionloss / (η_G·i_G), the inverse of what the plant writes (η_G·i_G·τ_c at the
    wheel)."""
    return float(frictionloss_nm) / (drive.gear_efficiency * drive.gear_ratio)


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, kind, i) or ""


def _bad(file: str, text: str) -> RobotFileError:
    return RobotFileError(f"{file}: {text}")


def _centre(model: mujoco.MjModel, data: mujoco.MjData, j: int, gs: list[int]
            ) -> tuple[np.ndarray, np.ndarray]:
    """(centre on the axis at the collision geoms' mid-plane, unit axis), world frame."""
    a = np.array(data.xaxis[j], float)
    a /= np.linalg.norm(a)
    anchor = np.array(data.xanchor[j], float)
    hi = max(geo.support(model, data, g, a) for g in gs)
    lo = -max(geo.support(model, data, g, -a) for g in gs)
    return anchor + (0.5 * (hi + lo) - float(anchor @ a)) * a, a


def _horizontal(v: np.ndarray) -> np.ndarray:
    return np.array([v[0], v[1], 0.0])


def _joint_checks(model: mujoco.MjModel, file: str, j: int) -> None:
    n = _name(model, _O.mjOBJ_JOINT, j)
    dof = int(model.jnt_dofadr[j])
    if float(model.jnt_stiffness[j]) != 0.0 or np.any(model.jnt_stiffnesspoly[j]):
        raise _bad(file, f"wheel joint {n!r} has a spring (stiffness); a drive wheel turns "
                   "freely: remove it")
    if np.any(model.dof_dampingpoly[dof]):
        raise _bad(file, f"wheel joint {n!r} has non-linear damping; the design model takes "
                   "linear damping only")
    if bool(model.jnt_limited[j]):
        raise _bad(file, f"wheel joint {n!r} has a range (limited); a drive wheel turns "
                   "freely: remove it")


def _contact(model: mujoco.MjModel, data: mujoco.MjData, file: str, gs: list[int],
             floor: int, joint: str) -> tuple[dict, int]:
    g = min(gs, key=lambda k: float(geo.lowest_point(model, data, k)[2]))
    c = geo.contact_of(model, g, floor)
    if c is None:
        raise _bad(file, f"MuJoCo makes no contact between wheel {joint!r} and the floor")
    if c["condim"] < 3 or not c["friction"] > 0.0:
        raise _bad(file, f"wheel {joint!r} meets the floor without friction (condim "
                   f"{c['condim']}, friction {c['friction']:g}); a drive wheel needs condim "
                   ">= 3 and friction > 0")
    if not (c["solref_timeconst_s"] > 0.0 and c["solref_dampratio"] > 0.0):
        raise _bad(file, f"wheel {joint!r}'s contact solref {c['solref_timeconst_s']:g} "
                   f"{c['solref_dampratio']:g} is in the direct (stiffness, damping) form; "
                   "give it as time constant and damping ratio")
    return c, g


def design(source: RobotSource, digest: str, model: mujoco.MjModel, data: mujoco.MjData,
           st: Structure, geoms: list[list[int]], trees: list[list[int]], floor: int,
           removed: list[str]) -> RobotModel:
    """The :class:`RobotModel` of a checked file (the module docstring of ``derive``)."""
    file = source.path.name
    wheels, bodies = list(st.wheels), list(st.wheel_bodies)
    cent = [_centre(model, data, j, gs) for j, gs in zip(wheels, geoms, strict=True)]
    wheel_set = {b for tree in trees for b in tree}
    group = [b for b in subtree(model, st.chassis) if b not in wheel_set]
    mass = sum(float(model.body_mass[b]) for b in group)
    if mass < 1e-9:
        raise _bad(file, f"the chassis {_name(model, _O.mjOBJ_BODY, st.chassis)!r} has no "
                   "mass (its bodies and geoms weigh 0 kg); give it an <inertial> or geoms "
                   "with mass")
    com_w = sum(float(model.body_mass[b]) * np.array(data.xipos[b]) for b in group) / mass
    if "wheels" in st.by_shape:      # order them so that the centre of mass is ahead
        left = _horizontal(cent[1][0] - cent[0][0])
        if float(np.cross(left, _UP) @ (com_w - 0.5 * (cent[0][0] + cent[1][0]))) < 0.0:
            wheels.reverse()
            bodies.reverse()
            geoms = geoms[::-1]
            cent.reverse()
    jn = [_name(model, _O.mjOBJ_JOINT, j) for j in wheels]
    sep = _horizontal(cent[1][0] - cent[0][0])
    w2 = float(np.linalg.norm(sep))
    if w2 < 1e-6:
        raise _bad(file, f"wheels {jn[0]!r} and {jn[1]!r} are at the same place; the drive "
                   "wheels sit at the two ends of the axle")
    left = sep / w2
    if np.linalg.norm(np.cross(left, _horizontal(cent[0][1]))) > AXIS_TOLERANCE * 10:
        raise _bad(file, f"wheels {jn[0]!r} and {jn[1]!r} are not on one axle: their centres "
                   f"are {abs(float(np.cross(left, _UP) @ sep)):.3g} m apart along the direction "
                   "of travel")
    frame = RobotFrame(0.5 * (cent[0][0] + cent[1][0]), left)
    half_track = 0.5 * w2
    com = frame.point(com_w)
    if not abs(float(com[1])) < half_track:
        side = "left" if com[1] > 0 else "right"
        raise _bad(file, f"wheels {jn[0]!r} and {jn[1]!r} are on the same side of the "
                   f"chassis' centre of mass (it is {abs(float(com[1])) - half_track:.3g} m "
                   f"beyond the {side} wheel); the drive wheels straddle it")
    radii, spreads = [], []
    for j, gs, (c, a) in zip(wheels, geoms, cent, strict=True):
        r, spread = geo.rolling_radius(model, data, gs, c, a)
        if spread > geo.ROUNDNESS_TOLERANCE:
            raise _bad(file, f"wheel {_name(model, _O.mjOBJ_JOINT, j)!r} is not round about "
                       f"its axis: its collision geoms' extent varies by {100 * spread:.1f} % "
                       f"(at most {100 * geo.ROUNDNESS_TOLERANCE:g} %)")
        radii.append(r)
        spreads.append(spread)
    r_mean = 0.5 * (radii[0] + radii[1])
    chassis_masses = [frame.body(model, data, b) for b in group]
    wheel_frames, wheel_rows, contacts = [], [], []
    for side, j, b, gs, (c, a), r in zip(("right", "left"), wheels, bodies, geoms, cent,
                                         radii, strict=True):
        _joint_checks(model, file, j)
        tree = subtree(model, b)
        masses = tuple(frame.body(model, data, k) for k in tree)
        centre = frame.point(c)
        dof = int(model.jnt_dofadr[j])
        armature = float(model.dof_armature[dof])
        j_axis = armature
        for bm in masses:                  # about the axis (robot frame y) through centre
            dx, dz = bm.com_m[0] - centre[0], bm.com_m[2] - centre[2]
            j_axis += bm.tensor()[1, 1] + bm.mass_kg * (dx * dx + dz * dz)
        rot = frame.r.T @ np.array(data.xmat[b], float).reshape(3, 3)
        wheel_frames.append(WheelFrame(
            joint=jn[len(wheel_frames)], body=_name(model, _O.mjOBJ_BODY, b),
            flipped=bool(float(a @ left) < 0.0),
            body_pos_m=tuple(float(v) for v in frame.point(data.xpos[b])),
            body_quat=quat_of(rot), centre_m=tuple(float(v) for v in centre),
            masses=masses, armature_kgm2=armature,
            geoms=tuple(_name(model, _O.mjOBJ_GEOM, g) for g in gs), radius_m=r,
            frictionloss_nm=float(model.dof_frictionloss[dof])))
        contact, touching = _contact(model, data, file, gs, floor, jn[len(contacts)])
        contacts.append((contact, touching))
        wheel_rows.append((side, j, b, gs, r, sum(bm.mass_kg for bm in masses), j_axis,
                           float(model.dof_damping[dof]), armature))
    (c_r, g_r), (c_l, _) = contacts
    for key in ("friction", "solref_timeconst_s", "solref_dampratio"):
        if not math.isclose(c_r[key], c_l[key], rel_tol=1e-12):
            raise _bad(file, f"the wheels meet the floor with different {key} ({c_r[key]:g}, "
                       f"{c_l[key]:g}); the twin's contact model has one value for both")
    casters, notes = _casters(model, data, frame, group, floor, wheel_frames, r_mean)
    com_offset = float(com[0])
    front = [(n, x, rc) for n, x, rc in casters if x > 0.0]
    if com_offset < 0.0:
        raise _bad(file, f"the chassis' centre of mass is {-com_offset:.3g} m behind the axle "
                   f"with right = {jn[0]!r}, left = {jn[1]!r}; the design model needs it ahead, "
                   "toward the caster (are the wheels swapped?)")
    if not front:
        raise _bad(file, "no caster ahead of the axle: no chassis geom that can touch the "
                   "floor reaches it where the wheels do; add a caster (a frictionless "
                   "sphere, condim=\"1\")")
    c_name, c_dist, c_rad = min(front, key=lambda c: c[1])
    j_total = sum(bm.yaw_about_origin() for bm in chassis_masses) + \
        sum(bm.yaw_about_origin() for wf in wheel_frames for bm in wf.masses)
    thin = sum(row[5] * half_track**2 + 0.5 * row[6] for row in wheel_rows)
    j_chassis_own = sum(bm.yaw_about_origin() for bm in chassis_masses)
    overrides = {
        "chassis_mass_kg": mass, "chassis_yaw_inertia_kgm2": j_total - thin,
        "half_track_m": half_track, "com_offset_m": com_offset,
        "caster_distance_m": c_dist, "caster_radius_m": c_rad,
        "contact": {"wheel_friction": c_r["friction"],
                    "wheel_solref_timeconst_s": c_r["solref_timeconst_s"],
                    "wheel_solref_dampratio": c_r["solref_dampratio"]},
    }
    for side, _, _, _, r, m_w, j_w, damping, _ in wheel_rows:
        overrides[side] = {"wheel_radius_m": r, "wheel_mass_kg": m_w, "wheel_inertia_kgm2": j_w,
                           "wheel_damping_nms": damping}
    for side, wf in zip(("right", "left"), wheel_frames, strict=True):
        overrides[side]["coulomb_friction_nm"] = motor_friction_nm(
            wf.frictionloss_nm, PAPER_PARAMS.side(side))
    try:
        params = PAPER_PARAMS.with_overrides(overrides)
    except ParameterError as exc:
        raise _bad(file, f"the derived design model is not valid: {exc}") from None
    if abs(float(com[1])) > 1e-6:
        notes.append(f"the centre of mass is {abs(float(com[1])):.3g} m to the "
                     f"{'left' if com[1] > 0 else 'right'} of the centre line (the design "
                     "model assumes it on the line)")
    rc = np.array(data.xmat[st.chassis], float).reshape(3, 3)
    xc = np.array(data.xpos[st.chassis], float)
    names = {"chassis": _name(model, _O.mjOBJ_BODY, st.chassis), "floor":
             _name(model, _O.mjOBJ_GEOM, floor), "group": [bm.name for bm in chassis_masses]}
    rows = _rows(names, params, wheel_frames, wheel_rows, c_name,
                 _name(model, _O.mjOBJ_GEOM, g_r), j_total - thin -
                 j_chassis_own, spreads)
    return RobotModel(
        source=RobotSource(source.path, names["chassis"], (jn[0], jn[1])), file_sha256=digest,
        by_shape=st.by_shape,
        base_pos_m=tuple(float(v) for v in rc.T @ (frame.o - xc)),
        base_quat=quat_of(rc.T @ frame.r), free_joint=st.free, floor=names["floor"],
        floor_z_m=float(data.geom_xpos[floor][2]),
        wheels=(wheel_frames[0], wheel_frames[1]), chassis_body=chassis_masses[0],
        chassis_others=tuple(chassis_masses[1:]), casters=tuple(c[0] for c in casters),
        caster_forward_m=tuple(c[1] for c in casters), removed=tuple(removed),
        params=params, derived=rows, notes=tuple(notes),
        file_timestep_s=float(model.opt.timestep),
        file_integrator=mujoco.mjtIntegrator(int(model.opt.integrator)).name[6:].lower())


def _casters(model: mujoco.MjModel, data: mujoco.MjData, frame: RobotFrame,
             group: list[int], floor: int, wheels: list[WheelFrame], r_mean: float
             ) -> tuple[list[tuple[str, float, float]], list[str]]:
    """The chassis' geoms touching the floor where the wheels do: (name, forward distance
    of the lowest point [m], its depth below the geom's centre [m]); notes on rear ones."""
    bottom = min(wf.centre_m[2] - wf.radius_m for wf in wheels)
    tol = max(CASTER_TOLERANCE_M, 0.02 * r_mean)
    out, notes = [], []
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) not in group or not geo.can_collide(model, g, floor):
            continue
        if int(model.geom_type[g]) not in geo.SUPPORTED_WHEEL_GEOMS:
            continue
        low = frame.point(geo.lowest_point(model, data, g))
        if low[2] > bottom + tol:
            continue
        depth = float(frame.point(data.geom_xpos[g])[2] - low[2])
        out.append((_name(model, _O.mjOBJ_GEOM, g), float(low[0]), depth))
    rear = [n for n, x, _ in out if x <= 0.0]
    if rear:
        notes.append(f"caster geoms behind the axle also touch the floor ({', '.join(rear)}); "
                     "the design model's load bounds count the nearest one ahead")
    return out, notes


def _rows(names: dict, params: RobotParams, wheels: list[WheelFrame], rows: list[tuple],
          caster: str, contact_geom: str, fold: float, spreads: list[float]
          ) -> tuple[Derived, ...]:
    p = params
    group = ", ".join(names["group"])
    anchors = f"wheel joints {wheels[0].joint}, {wheels[1].joint}: anchors (xanchor) moved " \
              "along their axes (xaxis) to the collision geoms' mid-planes"
    out = [
        Derived("chassis_mass_kg", p.chassis_mass_kg, "kg", f"body_mass of {group}"),
        Derived("com_offset_m", p.com_offset_m, "m", f"xipos of {group}, ahead of the axle "
                "midpoint"),
        Derived("chassis_yaw_inertia_kgm2", p.chassis_yaw_inertia_kgm2, "kg·m²",
                f"body_inertia of {group} rotated into the world (ximat) plus parallel axis, "
                f"about the axle midpoint; with the wheels' deviation from m_W·W² + J_W/2 "
                f"({fold:+.4g})"),
        Derived("half_track_m", p.half_track_m, "m", anchors),
        Derived("caster_distance_m", p.caster_distance_m, "m", f"geom {caster}: lowest point "
                "ahead of the axle"),
        Derived("caster_radius_m", p.caster_radius_m, "m", f"geom {caster}: depth of its "
                "lowest point below its centre"),
    ]
    for (side, _, _, _, _, _, _, _, armature), wf, spread in zip(rows, wheels, spreads,
                                                                 strict=True):
        d = p.side(side)
        flip = ", axis flipped to point left" if wf.flipped else ""
        out += [
            Derived(f"{side}.wheel_radius_m", d.wheel_radius_m, "m",
                    f"geoms {', '.join(wf.geoms)}: mean extent about the axis (spread "
                    f"{100 * spread:.2g} %){flip}"),
            Derived(f"{side}.wheel_mass_kg", d.wheel_mass_kg, "kg",
                    f"body_mass of {', '.join(bm.name for bm in wf.masses)}"),
            Derived(f"{side}.wheel_inertia_kgm2", d.wheel_inertia_kgm2, "kg·m²",
                    f"body_inertia of {wf.body} about the axis + armature of joint "
                    f"{wf.joint} ({armature:g})"),
            Derived(f"{side}.wheel_damping_nms", d.wheel_damping_nms, "N·m·s/rad",
                    f"damping of joint {wf.joint}"),
            Derived(f"{side}.coulomb_friction_nm", d.coulomb_friction_nm, "N·m",
                    f"frictionloss of joint {wf.joint} ({wf.frictionloss_nm:g} N·m at the "
                    "wheel) / (gear_efficiency · gear_ratio)"),
        ]
    c = p.contact
    where = f"wheel geom {contact_geom} on floor {names['floor']} (as MuJoCo combines them)"
    out += [
        Derived("contact.wheel_friction", c.wheel_friction, "-", where),
        Derived("contact.wheel_solref_timeconst_s", c.wheel_solref_timeconst_s, "s", where),
        Derived("contact.wheel_solref_dampratio", c.wheel_solref_dampratio, "-", where),
    ]
    table2 = "Table 2 (not in an MJCF file; give it in [parameters])"
    for side in ("right", "left"):
        d = p.side(side)
        for key in MOTOR_KEYS:
            out.append(Derived(f"{side}.{key}", float(getattr(d, key) if key !=
                                                       "back_emf_constant_vs" else d.ke_vs),
                               "", table2))
    out.append(Derived("supply_voltage_v", p.supply_voltage_v, "V", table2))
    return tuple(out)
