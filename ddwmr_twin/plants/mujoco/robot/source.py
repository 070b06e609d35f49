"""A user's MJCF robot file: reading it, naming what the twin relies on, finding its chassis
and drive wheels (by name or by shape), and taking away what drove the wheels.

Everything the twin relies on is found by name: the chassis body and the two wheel joints
the user names (``[robot] chassis``, ``wheels``), or, when not named, the one free body and
the two horizontal, parallel hinges found by their shape (an unnamed one is refused: the
user must name it). Geoms and bodies of the file that have no name get one here
(:func:`name_unnamed`, deterministic: ``<body>_geom<k>``), so the wheels' and casters' geoms
can be found by name in every model built from the file. Every problem is one line naming
the file, the element and what is accepted (:class:`~ddwmr_twin.errors.RobotFileError`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ddwmr_twin.errors import RobotFileError
from ddwmr_twin.plants.mujoco.plugin.config import plugin_message

__all__ = ["RobotSource", "load_spec", "name_unnamed", "prepare", "compile_named", "Structure",
           "find_structure", "strip_drives", "subtree", "AXIS_TOLERANCE"]

AXIS_TOLERANCE = 1e-3
"""Largest sine of the angle between the two wheel axes, and of a wheel axis' angle to the
horizontal [-]: wheel axes within it are parallel and horizontal."""

_J = mujoco.mjtJoint
_OBJ = mujoco.mjtObj


@dataclass(frozen=True)
class RobotSource:
    """Where a robot comes from: its MJCF file and the elements the user named.

    Attributes:
        path: the MJCF file (absolute).
        chassis: name of the body that carries the robot (a free joint or none); ``None``:
            found by shape (the one free body).
        wheels: names of the (right, left) drive-wheel hinge joints; ``None``: found by shape
            (the two horizontal, parallel hinges).
    """

    path: Path
    chassis: str | None = None
    wheels: tuple[str, str] | None = None


def _short(message: str, limit: int = 240) -> str:
    text = " ".join(str(message).split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


def load_spec(path: Path) -> mujoco.MjSpec:
    """The file's MjSpec; a file MuJoCo cannot read is one RobotFileError with MuJoCo's
    message, shortened. A file using our DC-motor plugin gets the plugin loaded first."""
    if not path.is_file():
        raise RobotFileError(f"robot model {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise RobotFileError(f"cannot read robot model {str(path)!r}: {exc}") from None
    if "ddwmr.dcmotor" in text:
        from ddwmr_twin.errors import PluginUnavailable
        from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin

        try:
            ensure_plugin()
        except PluginUnavailable:
            pass                        # MuJoCo's own message then names the plugin
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise RobotFileError(f"MuJoCo cannot read {path.name}: {_short(exc)}") from None


def name_unnamed(spec: mujoco.MjSpec) -> None:
    """Give every unnamed body ``<parent>_body<k>`` and every unnamed geom
    ``<body>_geom<k>`` (k: its place among its parent's, from 0), unique in the file."""
    used_b = {b.name for b in spec.bodies if b.name}
    used_g = {g.name for g in spec.geoms if g.name}

    def fresh(stem: str, used: set[str]) -> str:
        name, n = stem, 1
        while name in used:
            n += 1
            name = f"{stem}_{n}"
        used.add(name)
        return name

    def visit(body: mujoco.MjsBody, label: str) -> None:
        for k, g in enumerate(body.geoms):
            if not g.name:
                g.name = fresh(f"{label}_geom{k}", used_g)
        for k, child in enumerate(body.bodies):
            if not child.name:
                child.name = fresh(f"{label}_body{k}", used_b)
            visit(child, child.name)

    visit(spec.worldbody, "world")


def prepare(spec: mujoco.MjSpec) -> None:
    """Ready a file's spec for the twin: :func:`name_unnamed`, and no compiler option that
    moves a body's frame or merges bodies (``fusestatic``, ``alignfree``: the twin places
    the chassis frame itself and writes each body's mass properties by name)."""
    name_unnamed(spec)
    spec.compiler.fusestatic = False
    spec.compiler.alignfree = False


def compile_named(spec: mujoco.MjSpec, path: Path) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The spec compiled and ``mj_forward`` at its initial pose."""
    try:
        model = spec.compile()
    except ValueError as exc:
        text = str(exc)
        if "mass and inertia of moving bodies" in text:
            where = text.split("Element name", 1)[-1].split(",")[0].strip(" '") \
                if "Element name" in text else "a body"
            raise RobotFileError(
                f"{path.name}: body {where!r} has no mass (MuJoCo: the mass and inertia of a "
                "moving body must be positive); give it an <inertial> or geoms with mass") \
                from None
        mine = plugin_message(text)       # our DC-motor plugin refused one of its instances
        if mine is not None:
            raise RobotFileError(f"{path.name}: {mine}") from None
        raise RobotFileError(f"MuJoCo cannot compile {path.name}: {_short(exc)}") from None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def subtree(model: mujoco.MjModel, root: int) -> list[int]:
    """Body ``root`` and all its descendants, in MuJoCo's order."""
    out = [root]
    for b in range(root + 1, model.nbody):
        if int(model.body_parentid[b]) in out:
            out.append(b)
    return out


@dataclass(frozen=True)
class Structure:
    """The chassis and the drive wheels in a compiled model (ids), and how they were found.

    Attributes:
        chassis: body id of the chassis; ``free``: whether it has a free joint.
        wheels: joint ids of the (right, left) wheel hinges; ``wheel_bodies`` their bodies.
        by_shape: what was found by shape (``"chassis"``, ``"wheels"``).
    """

    chassis: int
    free: bool
    wheels: tuple[int, int]
    wheel_bodies: tuple[int, int]
    by_shape: tuple[str, ...]


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, kind, i) or ""


def _listing(names: list[str], limit: int = 12) -> str:
    shown = [repr(n) for n in names[:limit]]
    more = f" and {len(names) - limit} more" if len(names) > limit else ""
    return ", ".join(shown) + more if shown else "none"


def _find_chassis(model: mujoco.MjModel, file: str, name: str | None) -> tuple[int, bool]:
    bodies = [_name(model, _OBJ.mjOBJ_BODY, b) for b in range(1, model.nbody)]
    if name is not None:
        b = mujoco.mj_name2id(model, _OBJ.mjOBJ_BODY, name)
        if b <= 0:
            raise RobotFileError(f"{file}: robot.chassis {name!r} is not a body of the file; "
                                 f"bodies: {_listing([n for n in bodies if n])}")
    else:
        free = [b for b in range(1, model.nbody) if int(model.body_parentid[b]) == 0
                and any(int(model.jnt_type[j]) == _J.mjJNT_FREE for j in _joints(model, b))]
        if len(free) != 1:
            raise RobotFileError(
                f"{file}: cannot find the chassis by shape: "
                + (f"{len(free)} free bodies ({_listing([bodies[b - 1] for b in free])}); "
                   if free else "no body has a free joint; ")
                + "name it in [robot] chassis = \"BODY\"")
        b = free[0]
        if not _name(model, _OBJ.mjOBJ_BODY, b):
            raise RobotFileError(f"{file}: the free body found by shape has no name; name "
                                 "it and give it as [robot] chassis")
    if int(model.body_parentid[b]) != 0:
        parent = _name(model, _OBJ.mjOBJ_BODY, int(model.body_parentid[b]))
        raise RobotFileError(f"{file}: chassis {bodies[b - 1]!r} must be a child of the "
                             f"worldbody (it is inside {parent!r}); move it out")
    kinds = [int(model.jnt_type[j]) for j in _joints(model, b)]
    if kinds not in ([], [_J.mjJNT_FREE]):
        names = [_J(k).name[6:].lower() for k in kinds]
        raise RobotFileError(f"{file}: chassis {bodies[b - 1]!r} has joints {names}; it needs "
                             "a free joint or none (the twin adds one)")
    return b, bool(kinds)


def _joints(model: mujoco.MjModel, body: int) -> range:
    start = int(model.body_jntadr[body])
    return range(start, start + int(model.body_jntnum[body])) if start >= 0 else range(0)


def _horizontal(axis: np.ndarray) -> bool:
    return abs(float(axis[2])) <= AXIS_TOLERANCE


def _find_wheels(model: mujoco.MjModel, data: mujoco.MjData, file: str, chassis: int,
                 names: tuple[str, str] | None) -> tuple[int, int]:
    tree = set(subtree(model, chassis))
    hinges = [j for j in range(model.njnt) if int(model.jnt_type[j]) == _J.mjJNT_HINGE]
    hinge_names = [_name(model, _OBJ.mjOBJ_JOINT, j) for j in hinges]
    if names is not None:
        ids = []
        for side, n in zip(("right", "left"), names, strict=True):
            j = mujoco.mj_name2id(model, _OBJ.mjOBJ_JOINT, n)
            if j < 0:
                named = _listing([h for h in hinge_names if h])
                raise RobotFileError(f"{file}: robot.wheels {side} {n!r} is not a joint of the "
                                     f"file; hinge joints: {named}")
            if int(model.jnt_type[j]) != _J.mjJNT_HINGE:
                kind = _J(int(model.jnt_type[j])).name[6:].lower()
                raise RobotFileError(f"{file}: wheel joint {n!r} is a {kind} joint; a drive "
                                     "wheel turns on a hinge")
            ids.append(j)
        if ids[0] == ids[1]:
            raise RobotFileError(f"{file}: robot.wheels names joint {names[0]!r} twice")
        return ids[0], ids[1]
    cands = [j for j in hinges if int(model.jnt_bodyid[j]) in tree
             and int(model.body_parentid[int(model.jnt_bodyid[j])]) == chassis
             and _horizontal(np.array(data.xaxis[j]))]
    pairs = [(a, b) for i, a in enumerate(cands) for b in cands[i + 1:]
             if np.linalg.norm(np.cross(data.xaxis[a], data.xaxis[b])) <= AXIS_TOLERANCE]
    if len(pairs) != 1:
        found = _listing([_name(model, _OBJ.mjOBJ_JOINT, j) or f"joint {j}" for j in cands])
        raise RobotFileError(
            f"{file}: cannot find the two drive wheels by shape ({len(cands)} horizontal "
            f"hinges on the chassis: {found}); name them in [robot] wheels = "
            "[\"RIGHT_JOINT\", \"LEFT_JOINT\"]")
    for j in pairs[0]:
        if not _name(model, _OBJ.mjOBJ_JOINT, j):
            raise RobotFileError(f"{file}: a wheel hinge found by shape has no name; name "
                                 "both and give them as [robot] wheels")
    return pairs[0]


def find_structure(model: mujoco.MjModel, data: mujoco.MjData, source: RobotSource
                   ) -> Structure:
    """The chassis and the wheel hinges of ``source`` in the compiled ``model`` (with
    ``data`` after ``mj_forward``), checked: the chassis a free body of the worldbody (or
    one without joints), each wheel a hinge on its own body attached rigidly to the chassis,
    the axes horizontal and parallel. Found by shape, the wheels are not yet ordered (the
    caller decides which is right from the robot's forward direction)."""
    file = source.path.name
    chassis, free = _find_chassis(model, file, source.chassis)
    wheels = _find_wheels(model, data, file, chassis, source.wheels)
    cname = _name(model, _OBJ.mjOBJ_BODY, chassis)
    bodies = []
    for j in wheels:
        n = _name(model, _OBJ.mjOBJ_JOINT, j)
        b = int(model.jnt_bodyid[j])
        if b == chassis or int(model.body_parentid[b]) != chassis:
            where = _name(model, _OBJ.mjOBJ_BODY, int(model.body_parentid[b])) \
                if b != chassis else cname
            raise RobotFileError(f"{file}: wheel joint {n!r} must be the joint of a body that "
                                 f"is a child of the chassis {cname!r} (its body is "
                                 f"{'the chassis' if b == chassis else 'inside ' + repr(where)})")
        if int(model.body_jntnum[b]) != 1:
            raise RobotFileError(f"{file}: the body of wheel joint {n!r} has "
                                 f"{int(model.body_jntnum[b])} joints; a wheel has one hinge")
        bodies.append(b)
    if bodies[1] in subtree(model, bodies[0]) or bodies[0] in subtree(model, bodies[1]):
        raise RobotFileError(f"{file}: one wheel is mounted on the other; each wheel needs "
                             "its own body on the chassis")
    axes = [np.array(data.xaxis[j]) for j in wheels]
    names = [_name(model, _OBJ.mjOBJ_JOINT, j) for j in wheels]
    for n, a in zip(names, axes, strict=True):
        if not _horizontal(a):
            raise RobotFileError(f"{file}: wheel axis of {n!r} is not horizontal (its z "
                                 f"component is {a[2]:.3g}); a drive wheel's axis is level")
    if np.linalg.norm(np.cross(axes[0], axes[1])) > AXIS_TOLERANCE:
        raise RobotFileError(f"{file}: the wheel axes of {names[0]!r} and {names[1]!r} are "
                             f"not parallel ({np.round(axes[0], 3).tolist()} and "
                             f"{np.round(axes[1], 3).tolist()}); the drive wheels share one axle")
    by_shape = tuple(k for k, given in (("chassis", source.chassis), ("wheels", source.wheels))
                     if given is None)
    return Structure(chassis=chassis, free=free, wheels=(wheels[0], wheels[1]),
                     wheel_bodies=(bodies[0], bodies[1]), by_shape=by_shape)


def _wheel_tendons(model: mujoco.MjModel, wheels: set[int]) -> set[int]:
    out = set()
    for t in range(model.ntendon):
        adr, num = int(model.tendon_adr[t]), int(model.tendon_num[t])
        for w in range(adr, adr + num):
            if (int(model.wrap_type[w]) == mujoco.mjtWrap.mjWRAP_JOINT
                    and int(model.wrap_objid[w]) in wheels):
                out.add(t)
    return out


def strip_drives(spec: mujoco.MjSpec, model: mujoco.MjModel, wheels: tuple[int, int],
                 file: str) -> list[str]:
    """Delete from ``spec`` (``model``: it compiled) what drove the wheel joints: the
    actuators on them or on tendons over them, those tendons, the sensors of the removed
    actuators and tendons, and the joints' actuator force range (our motors give the torque).
    Returns what was removed, in words. An equality constraint on a wheel or on such a tendon
    is refused (the wheels must turn freely under their motors)."""
    wheel_set = set(wheels)
    tendons = _wheel_tendons(model, wheel_set)
    for e in range(model.neq):
        kind = int(model.eq_type[e])
        objs = {int(model.eq_obj1id[e]), int(model.eq_obj2id[e])}
        if ((kind == mujoco.mjtEq.mjEQ_JOINT and objs & wheel_set)
                or (kind == mujoco.mjtEq.mjEQ_TENDON and objs & tendons)):
            name = _name(model, _OBJ.mjOBJ_EQUALITY, e) or f"equality {e}"
            raise RobotFileError(f"{file}: equality constraint {name!r} ties a wheel joint; "
                                 "remove it (the twin's motors drive each wheel freely)")
    acts = {a for a in range(model.nu)
            if (int(model.actuator_trntype[a]) in (mujoco.mjtTrn.mjTRN_JOINT,
                                                   mujoco.mjtTrn.mjTRN_JOINTINPARENT)
                and int(model.actuator_trnid[a, 0]) in wheel_set)
            or (int(model.actuator_trntype[a]) == mujoco.mjtTrn.mjTRN_TENDON
                and int(model.actuator_trnid[a, 0]) in tendons)}
    gone_obj = {(int(_OBJ.mjOBJ_ACTUATOR), a) for a in acts} | \
        {(int(_OBJ.mjOBJ_TENDON), t) for t in tendons}
    sensors = [s for s in range(model.nsensor)
               if (int(model.sensor_objtype[s]), int(model.sensor_objid[s])) in gone_obj]
    said: list[str] = []
    for kind, word, ids, items in ((_OBJ.mjOBJ_SENSOR, "sensors", sensors, spec.sensors),
                                   (_OBJ.mjOBJ_ACTUATOR, "actuators", sorted(acts),
                                    spec.actuators),
                                   (_OBJ.mjOBJ_TENDON, "tendons", sorted(tendons),
                                    spec.tendons)):
        elements = list(items)
        if ids:
            names = [_name(model, kind, i) or f"#{i}" for i in ids]
            said.append(f"{word} {', '.join(names)}")
        for i in sorted(ids, reverse=True):
            spec.delete(elements[i])
    limited = []
    for j in wheels:
        joint = spec.joint(_name(model, _OBJ.mjOBJ_JOINT, j))
        if bool(model.jnt_actfrclimited[j]):
            limited.append(joint.name)
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
    if limited:
        said.append(f"the actuator force range of joints {', '.join(limited)}")
    return said
