"""Geometry of a compiled MJCF model after ``mj_forward``: how far a geom reaches in a
direction, its lowest point, a wheel's rolling radius, which geoms can touch which, and the
contact a wheel makes with the floor under MuJoCo's mixing rules.

All positions and directions are in the world frame [m]; a geom is read from the model and
data of the robot's file at its initial pose (``geom_xpos``, ``geom_xmat``, ``geom_size``,
mesh vertices in the geom's frame).
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

__all__ = ["SUPPORTED_WHEEL_GEOMS", "support", "lowest_point", "rolling_radius",
           "can_collide", "is_collision_geom", "contact_of", "RADIUS_DIRECTIONS",
           "ROUNDNESS_TOLERANCE"]

_G = mujoco.mjtGeom
SUPPORTED_WHEEL_GEOMS = (_G.mjGEOM_SPHERE, _G.mjGEOM_CAPSULE, _G.mjGEOM_ELLIPSOID,
                         _G.mjGEOM_CYLINDER, _G.mjGEOM_BOX, _G.mjGEOM_MESH)
"""Geom types whose extent the twin can measure (planes, height fields and SDFs cannot be
wheels or casters)."""

RADIUS_DIRECTIONS = 256
"""Directions about a wheel's axis over which its extent is measured."""

ROUNDNESS_TOLERANCE = 0.02
"""Largest relative spread (max − min)/mean of a wheel's extent about its axis: a wheel less
round than this (e.g. a polygon of fewer than about 16 sides) is refused."""


def _frame(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> tuple[np.ndarray, np.ndarray]:
    return np.array(data.geom_xpos[g], float), np.array(data.geom_xmat[g], float).reshape(3, 3)


def _mesh_vertices(model: mujoco.MjModel, g: int) -> np.ndarray:
    mesh = int(model.geom_dataid[g])
    start, n = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    return np.array(model.mesh_vert[start:start + n], float)


def support(model: mujoco.MjModel, data: mujoco.MjData, g: int, d: np.ndarray) -> float:
    """max over the points p of geom ``g`` of p·d [m] (``d`` a unit vector, world frame)."""
    c, rot = _frame(model, data, g)
    s = np.array(model.geom_size[g], float)
    kind = int(model.geom_type[g])
    local = rot.T @ d                      # the direction in the geom's frame
    base = float(c @ d)
    if kind == _G.mjGEOM_SPHERE:
        return base + s[0]
    if kind == _G.mjGEOM_CAPSULE:
        return base + s[1] * abs(local[2]) + s[0]
    if kind == _G.mjGEOM_CYLINDER:
        return base + s[0] * math.sqrt(max(0.0, 1.0 - local[2] ** 2)) + s[1] * abs(local[2])
    if kind == _G.mjGEOM_ELLIPSOID:
        return base + float(np.linalg.norm(s * local))
    if kind == _G.mjGEOM_BOX:
        return base + float(np.abs(s * local).sum())
    if kind == _G.mjGEOM_MESH:
        return base + float((_mesh_vertices(model, g) @ local).max())
    raise ValueError(f"geom type {_G(kind).name} has no support function here")


def lowest_point(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> np.ndarray:
    """The lowest point of geom ``g`` (world frame) [m]: the point of a sphere, capsule,
    ellipsoid or cylinder rim below its centre, the centre of the lowest face of a box, the
    mean of a mesh's lowest vertices."""
    c, rot = _frame(model, data, g)
    s = np.array(model.geom_size[g], float)
    kind = int(model.geom_type[g])
    down = rot.T @ np.array([0.0, 0.0, -1.0])
    # the end of a capsule or cylinder axis that points down; none when the axis lies level
    # (to rounding: the whole line under it is lowest, and its middle is under the centre)
    end = float(np.sign(down[2])) if abs(down[2]) > 1e-12 else 0.0
    if kind == _G.mjGEOM_SPHERE:
        local = s[0] * down
    elif kind == _G.mjGEOM_CAPSULE:
        local = np.array([0.0, 0.0, s[1] * end]) + s[0] * down
    elif kind == _G.mjGEOM_ELLIPSOID:
        local = s[:3] ** 2 * down / float(np.linalg.norm(s[:3] * down))
    elif kind == _G.mjGEOM_CYLINDER:
        radial = np.array([down[0], down[1], 0.0])
        n = float(np.linalg.norm(radial))
        local = (s[0] * radial / n if n > 1e-12 else np.zeros(3)) + \
            np.array([0.0, 0.0, s[1] * end])
    elif kind == _G.mjGEOM_BOX:
        local = np.where(np.abs(down) > 1e-12, np.sign(down), 0.0) * s[:3]
    elif kind == _G.mjGEOM_MESH:
        v = _mesh_vertices(model, g)
        h = v @ down
        local = v[h >= h.max() - 1e-9].mean(axis=0)
    else:
        raise ValueError(f"geom type {_G(kind).name} has no lowest point here")
    return c + rot @ local


def rolling_radius(model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int],
                   centre: np.ndarray, axis: np.ndarray) -> tuple[float, float]:
    """The rolling radius of the wheel made of ``geoms`` about the axis through ``centre``
    along the unit ``axis`` [m], and the relative spread (max − min)/mean of its extent over
    :data:`RADIUS_DIRECTIONS` directions about the axis.

    The radius is the mean extent: the distance a convex wheel rolls per turn is its
    perimeter, and the mean of its support function over the directions of a plane is the
    perimeter over 2π (Cauchy), so the mean is the rolling radius of a polygonal mesh too; a
    round wheel has the same extent in every direction.
    """
    u = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(u) < 1e-9:
        u = np.cross(axis, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    k = np.arange(RADIUS_DIRECTIONS) * (2.0 * math.pi / RADIUS_DIRECTIONS)
    ext = np.empty(RADIUS_DIRECTIONS)
    for i, (ck, sk) in enumerate(zip(np.cos(k), np.sin(k), strict=True)):
        d = ck * u + sk * v
        ext[i] = max(support(model, data, g, d) for g in geoms) - float(centre @ d)
    mean = float(ext.mean())
    return mean, float((ext.max() - ext.min()) / mean) if mean > 0 else math.inf


def can_collide(model: mujoco.MjModel, a: int, b: int) -> bool:
    """Whether MuJoCo's contype/conaffinity filter lets geoms ``a`` and ``b`` touch (an
    explicit ``<pair>`` between them counts too)."""
    ta, ca = int(model.geom_contype[a]), int(model.geom_conaffinity[a])
    tb, cb = int(model.geom_contype[b]), int(model.geom_conaffinity[b])
    if (ta & cb) or (tb & ca):
        return True
    pairs = {tuple(sorted(map(int, p))) for p in zip(model.pair_geom1, model.pair_geom2,
                                                      strict=True)}
    return tuple(sorted((a, b))) in pairs


def is_collision_geom(model: mujoco.MjModel, g: int) -> bool:
    """Whether geom ``g`` takes part in contacts at all (contype or conaffinity set, or named
    in a ``<pair>``)."""
    return bool(model.geom_contype[g] or model.geom_conaffinity[g]
                or g in set(map(int, model.pair_geom1)) | set(map(int, model.pair_geom2)))


def contact_of(model: mujoco.MjModel, a: int, b: int) -> dict[str, float | int] | None:
    """The contact parameters MuJoCo gives geoms ``a`` and ``b`` when they touch (its own
    mixing of the two geoms' friction, solref and condim, or an explicit ``<pair>``'s): read
    from a contact MuJoCo generates between them in a copy of ``model`` whose margins make
    them touch at the initial pose. ``None`` if MuJoCo generates none (they cannot collide).

    Returns ``{"friction", "solref_timeconst_s", "solref_dampratio", "condim"}`` (sliding
    friction [-], solref [s] and [-], contact dimension)."""
    m = copy.copy(model)
    m.geom_margin[[a, b]] = 1e3
    for p in range(m.npair):
        if {int(m.pair_geom1[p]), int(m.pair_geom2[p])} == {a, b}:
            m.pair_margin[p] = 1e3
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for i in range(d.ncon):
        c = d.contact[i]
        if {int(c.geom[0]), int(c.geom[1])} == {a, b}:
            return {"friction": float(c.friction[0]), "solref_timeconst_s": float(c.solref[0]),
                    "solref_dampratio": float(c.solref[1]), "condim": int(c.dim)}
    return None
