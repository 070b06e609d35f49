"""The controller's design model derived from a user's MJCF file, not typed by hand.

:func:`derive` compiles the file, runs ``mj_forward`` at its initial pose and reads what
MuJoCo computed: body masses, centres of mass (``xipos``), inertias (``body_inertia``
rotated by ``ximat`` into the world), joint anchors (``xanchor``) and axes (``xaxis``), geom
sizes and frames, joint damping and armature, the wheel–floor contact. From them, in the
robot frame (REP-105 ``base_link``: origin at the axle midpoint at wheel-centre height, x
forward, y left, z up):

- **forward**: the wheel axes are oriented to point left (from the right wheel to the
  left one); forward = left × up is where the chassis goes when both wheels turn positively
  about their oriented axes. A wheel whose file axis points right is *flipped* (the twin
  negates its axis, so a left axis written −y or +y is the same robot). Found by shape, the
  wheels are ordered so that the centre of mass is ahead of the axle.
- **wheel centre, radius**: each wheel's collision geoms' mid-plane on its axis, and their
  mean extent about the axis (:func:`~.geometry.rolling_radius`); **half-track** W: half the
  horizontal distance of the two centres (the joint anchors, moved along their axes to the
  mid-planes when they are off them).
- **chassis**: every body of the robot but the wheels (the chassis body and what hangs on
  it, casters included): mass m_B, centre of mass ahead of the axle (``com_offset_m``) and
  yaw inertia about the vertical through the axle midpoint (inertias rotated into the world
  plus the parallel-axis terms). The design model counts each wheel's own yaw inertia as the
  thin disc's J_W/2 at ±W; ``chassis_yaw_inertia_kgm2`` also carries the wheels' deviation
  from that, so the model's total yaw inertia is the file's exactly.
- **wheels**: mass m_W and inertia about the axis J_W (bodies' inertia about the axis line
  plus the joint's ``armature``); joint ``damping`` becomes ``wheel_damping_nms`` (viscous
  friction at the wheel); ``frictionloss`` becomes the motor's dry friction
  ``coulomb_friction_nm`` = frictionloss / (η_G·i_G) (the gearbox's, Table 2's until
  ``[parameters]`` gives it; the plant writes η_G·i_G·τ_c back, so the wheel's dry friction is
  the file's); a spring, a joint range or non-linear damping are refused (the wheels turn
  freely).
- **casters**: the chassis' collision geoms that touch the floor where the wheels do;
  ``caster_distance_m`` is the nearest one ahead of the axle.
- **contact**: the wheel–floor friction and solref as MuJoCo combines them (pair,
  priority, max, solmix).

The motors, gearbox and supply are not in an MJCF file: they are Table 2's until the
scenario's ``[parameters]`` gives them.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import mujoco
import numpy as np

from ddwmr_twin.errors import RobotFileError
from ddwmr_twin.plants.mujoco.robot import geometry as geo
from ddwmr_twin.plants.mujoco.robot.figures import design
from ddwmr_twin.plants.mujoco.robot.records import RobotModel
from ddwmr_twin.plants.mujoco.robot.source import (
    RobotSource,
    compile_named,
    find_structure,
    load_spec,
    prepare,
    strip_drives,
    subtree,
)

__all__ = ["derive"]

_O = mujoco.mjtObj


def _wheel_geoms(model: mujoco.MjModel, bodies: list[int], floor_planes: list[int]
                 ) -> list[int]:
    return [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in bodies
            and any(geo.can_collide(model, g, f) for f in floor_planes)]


def _floor_planes(model: mujoco.MjModel, data: mujoco.MjData) -> list[int]:
    out = []
    for g in range(model.ngeom):
        if (int(model.geom_bodyid[g]) == 0
                and int(model.geom_type[g]) == mujoco.mjtGeom.mjGEOM_PLANE):
            normal = np.array(data.geom_xmat[g], float).reshape(3, 3)[:, 2]
            if normal[2] > 1.0 - 1e-9:
                out.append(g)
    return out


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, kind, i) or ""


def _bad(file: str, text: str) -> RobotFileError:
    return RobotFileError(f"{file}: {text}")


def derive(source: RobotSource) -> RobotModel:
    """The design model of the robot in ``source`` (module docstring); RobotFileError, one
    line, for a file the twin cannot take. Cached per file (path, modification time, size)
    and names."""
    p = Path(source.path).expanduser().resolve()
    try:
        st = p.stat()
    except OSError:
        raise RobotFileError(f"robot model {str(source.path)!r} does not exist") from None
    return _derive(RobotSource(p, source.chassis, source.wheels), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=16)
def _derive(source: RobotSource, mtime_ns: int, size: int) -> RobotModel:
    del mtime_ns, size                      # the cache key only
    file = source.path.name
    digest = hashlib.sha256(source.path.read_bytes()).hexdigest()
    spec = load_spec(source.path)
    prepare(spec)
    model, data = compile_named(spec, source.path)
    st = find_structure(model, data, source)
    removed = strip_drives(spec.copy(), model, st.wheels, file)
    planes = _floor_planes(model, data)
    wheel_trees = []
    for j, b in zip(st.wheels, st.wheel_bodies, strict=True):
        tree = subtree(model, b)
        moving = [c for c in tree[1:] if model.body_jntnum[c] > 0]
        if moving:
            raise _bad(file, f"wheel {_name(model, _O.mjOBJ_JOINT, j)!r} carries bodies with "
                       f"joints ({_name(model, _O.mjOBJ_BODY, moving[0])!r}); a wheel is rigid")
        wheel_trees.append(tree)
    geoms = [_wheel_geoms(model, tree, planes) for tree in wheel_trees]
    if not planes or not all(geoms):
        anywhere = any(_wheel_geoms(model, tree, _all_geoms(model)) for tree in wheel_trees)
        if not planes:
            raise _bad(file, "there is no floor: add a plane to the worldbody, e.g. <geom "
                       "name=\"floor\" type=\"plane\" size=\"5 5 0.1\"/>")
        j = st.wheels[0 if not geoms[0] else 1]
        what = "no floor plane its collision geoms can touch (contype/conaffinity)" \
            if anywhere else "no collision geom (contype/conaffinity 0 everywhere)"
        raise _bad(file, f"wheel {_name(model, _O.mjOBJ_JOINT, j)!r} has {what}")
    for gs in geoms:
        for g in gs:
            if int(model.geom_type[g]) not in geo.SUPPORTED_WHEEL_GEOMS:
                kind = mujoco.mjtGeom(int(model.geom_type[g])).name[7:].lower()
                raise _bad(file, f"wheel geom {_name(model, _O.mjOBJ_GEOM, g)!r} is a {kind}; "
                           "a wheel is a sphere, capsule, ellipsoid, cylinder, box or mesh")
    floor = max(planes, key=lambda g: float(data.geom_xpos[g][2]))
    return design(source, digest, model, data, st, geoms, wheel_trees, floor, removed)


def _all_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) == 0]
