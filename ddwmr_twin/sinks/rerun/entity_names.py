"""MJCF names as Rerun entity-path parts.

rerun-loader-mjcf builds entity paths from body and geom names; a name with a space or a
slash (MuJoCo's example car has ``left wheel``) makes Rerun print a warning per entity and
read it escaped. The drawing model gets escaped names instead (:func:`escape_names`), and
the body poses of a run (named as the plant names them) are sent to the same escaped paths
(:func:`mapped_paths`). Names that need no escaping, as all of the paper robot's, are left
alone.
"""

from __future__ import annotations

from typing import Any

import mujoco
import rerun as rr
from rerun_loader_mjcf import MJCFLogPaths

__all__ = ["escape_names", "mapped_paths"]


def escape_names(spec: mujoco.MjSpec) -> dict[str, str]:
    """Rename, in the drawing spec ``spec``, every body and geom whose name is not a plain
    entity-path part to its escaped form; returns {name: escaped name} of the bodies and geoms
    renamed. References by name that a drawing does not need (sensors, tendons and their
    actuators, contact pairs and excludes, equalities) are deleted first, and camera and
    light targets renamed, so the spec still compiles."""
    bodies = {b.name: rr.escape_entity_path_part(b.name) for b in spec.bodies if b.name}
    geoms = {g.name: rr.escape_entity_path_part(g.name) for g in spec.geoms if g.name}
    bodies = {k: v for k, v in bodies.items() if k != v}
    geoms = {k: v for k, v in geoms.items() if k != v}
    if not bodies and not geoms:
        return {}
    tendon_acts = [a for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_TENDON]
    for group in (spec.sensors, tendon_acts, spec.tendons, spec.pairs, spec.excludes,
                  spec.equalities):
        for el in list(group):
            spec.delete(el)
    for kind in (spec.cameras, spec.lights):
        for el in kind:
            if getattr(el, "targetbody", "") in bodies:
                el.targetbody = bodies[el.targetbody]
    for b in spec.bodies:
        if b.name in bodies:
            b.name = bodies[b.name]
    for g in spec.geoms:
        if g.name in geoms:
            g.name = geoms[g.name]
    return {**geoms, **bodies}


def mapped_paths(paths: MJCFLogPaths, names: dict[str, str]) -> Any:
    """``paths`` whose ``body_path`` takes a body's name as the plant has it (``names``: the
    escaped names of :func:`escape_names`)."""
    if not names:
        return paths

    class Mapped(MJCFLogPaths):
        def body_path(self, body_name: str) -> str:
            return super().body_path(names.get(body_name, body_name))

    return Mapped(paths.root)
