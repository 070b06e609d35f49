"""A drive wheel of a user's robot with other parameters: its mass properties written
explicitly, and, for another radius, its geoms and sites scaled about its axis.

Mass: the wheel body takes the parameters' m_W less what welded child bodies weigh; inertia:
its own tensor scaled so that its inertia about the axis line plus the children's and the
joint's armature is J_W (the shape of the mass distribution kept). Radius r_W' = k·r_W: every
geom and site of the wheel body moves radially away from the axis by k and its radial sizes
grow by k (a sphere's radius, a cylinder's or capsule's radius when it lies along the axle, an
ellipsoid's or a box's sizes across the axle); a collision geom that cannot be scaled so (a
mesh, a cylinder across the axle) is refused, a decorative one keeps its size.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.params import DriveParams
from ddwmr_twin.plants.mujoco.robot.records import WheelFrame

__all__ = ["scale_wheel", "write_inertial"]

_G = mujoco.mjtGeom
_ALIGNED = 1.0 - 1e-9


def _mat(q) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)


def write_inertial(body: mujoco.MjsBody, mass: float, com_local: np.ndarray,
                   tensor_local: np.ndarray) -> None:
    """Give ``body`` an explicit inertial: ``mass`` [kg] at ``com_local`` [m] with the inertia
    tensor ``tensor_local`` [kg·m²] about it, both in the body's frame."""
    t = 0.5 * (tensor_local + tensor_local.T)
    body.mass = float(mass)
    body.ipos = np.asarray(com_local, float).tolist()
    body.fullinertia = [t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]]
    body.inertia = [0.0, 0.0, 0.0]          # the full tensor replaces the diagonal
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.explicitinertial = True


def scale_wheel(spec: mujoco.MjSpec, wf: WheelFrame, new: DriveParams, old: DriveParams,
                shift: np.ndarray) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Write wheel ``wf``'s inertial for ``new`` (``old``: the file's derived values) and
    scale its geoms for ``new``'s radius; its bodies' (mass [kg], centre of mass [m],
    inertia tensor [kg·m²]) in the robot frame afterwards (moved by ``shift`` [m])."""
    own, rest = wf.masses[0], wf.masses[1:]
    centre = np.array(wf.centre_m)

    def axis_part(mass: float, com: tuple[float, ...], t: np.ndarray) -> float:
        dx, dz = com[0] - centre[0], com[2] - centre[2]
        return float(t[1, 1] + mass * (dx * dx + dz * dz))

    m_own = new.wheel_mass_kg - sum(b.mass_kg for b in rest)
    if not m_own > 0.0:
        raise ParameterError(f"{wf.joint}: wheel_mass_kg = {new.wheel_mass_kg:g} kg is not more "
                             "than what the wheel's welded child bodies weigh")
    t_own = own.tensor()
    dx, dz = own.com_m[0] - centre[0], own.com_m[2] - centre[2]
    target = (new.wheel_inertia_kgm2 - wf.armature_kgm2
              - sum(axis_part(b.mass_kg, b.com_m, b.tensor()) for b in rest)
              - m_own * (dx * dx + dz * dz))
    if not (t_own[1, 1] > 0.0 and target > 0.0):
        raise ParameterError(
            f"{wf.joint}: wheel_inertia_kgm2 = {new.wheel_inertia_kgm2:g} kg·m² leaves the wheel "
            f"body no inertia of its own about the axis (armature {wf.armature_kgm2:g}, mass "
            f"{m_own:g} kg off the axis)")
    tensor = t_own * (target / t_own[1, 1])
    rot = _mat(wf.body_quat)
    body = spec.body(wf.body)
    local = rot.T @ (np.array(own.com_m) - np.array(wf.body_pos_m))
    write_inertial(body, m_own, local, rot.T @ tensor @ rot)
    if new.wheel_radius_m != old.wheel_radius_m:
        _scale(spec, body, wf, rot, new.wheel_radius_m / old.wheel_radius_m)
    out = [(float(m_own), np.array(own.com_m) + shift, tensor)]
    out += [(b.mass_kg, np.array(b.com_m) + shift, b.tensor()) for b in rest]
    return out


def _scale(spec: mujoco.MjSpec, body: mujoco.MjsBody, wf: WheelFrame, rot: np.ndarray,
           k: float) -> None:
    axis = rot.T @ np.array([0.0, 1.0, 0.0])             # the axle in the body's frame
    c = rot.T @ (np.array(wf.centre_m) - np.array(wf.body_pos_m))
    degree = spec.compiler.degree
    seq = spec.compiler.eulerseq
    collision = set(wf.geoms)

    def radial(p: np.ndarray) -> np.ndarray:
        v = np.asarray(p, float) - c
        along = float(v @ axis) * axis
        return c + along + k * (v - along)

    def refuse(name: str, why: str) -> ParameterError:
        return ParameterError(f"{wf.joint}: wheel_radius_m = {wf.radius_m * k:g} m differs "
                              f"from the file's {wf.radius_m:g} m, but the wheel's collision "
                              f"geom {name!r} {why}; keep the file's radius (e.g. leave r_W "
                              "out of [uncertainty] parameters)")

    for el in [*body.geoms, *body.sites]:
        is_geom = isinstance(el, mujoco.MjsGeom)
        name = el.name or "(unnamed)"
        is_contact = is_geom and el.name in collision
        if el.frame is not None:
            if is_contact:
                raise refuse(name, "sits in a <frame>")
            continue
        kind = int(el.type)
        size = np.array(el.size, float)
        if is_geom and not np.isnan(el.fromto[0]):
            ends = np.array(el.fromto, float).reshape(2, 3)
            el.fromto = np.concatenate([radial(ends[0]), radial(ends[1])]).tolist()
            size[0] *= k
            el.size = size.tolist()
            continue
        if el.alt.type != mujoco.mjtOrientation.mjORIENTATION_QUAT:
            el.quat = spec.resolve_orientation(degree, seq, el.alt)
            el.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        r_el = _mat(el.quat)
        dots = np.abs(r_el.T @ axis)
        aligned = int(np.argmax(dots)) if dots.max() > _ALIGNED else -1
        el.pos = radial(el.pos).tolist()
        if kind == _G.mjGEOM_SPHERE:
            size[0] *= k
        elif kind in (_G.mjGEOM_CYLINDER, _G.mjGEOM_CAPSULE) and aligned == 2:
            size[0] *= k
        elif kind in (_G.mjGEOM_ELLIPSOID, _G.mjGEOM_BOX) and aligned >= 0:
            for j in range(3):
                if j != aligned:
                    size[j] *= k
        elif is_contact:
            what = "is a mesh" if kind == _G.mjGEOM_MESH else "does not lie along the axle"
            raise refuse(name, what)
        el.size = size.tolist()
