"""The spatial part of a recording: the floor and the reference in 3D and in the top view,
the robot's MJCF geometry (through rerun-loader-mjcf) and body poses, trails, event markers.

Body poses come from the result's :class:`~ddwmr_twin.sim.result.PlantTrace` when it has one
(MuJoCo's own ``xpos`` / ``xquat``: :mod:`ddwmr_twin.sinks.rerun.physics`); without one (the
analytic plant, which has no other pose) they are rebuilt from the planar pose
(:func:`planar_qpos`)."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
import rerun as rr
from rerun_loader_mjcf import MJCFLogger

from ddwmr_twin.errors import TwinError
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams
from ddwmr_twin.plants.mujoco.model import PAPER_NAMES, RobotNames, build_spec, compile_spec
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.sinks.rerun.entity_names import escape_names, mapped_paths
from ddwmr_twin.sinks.rerun.physics import log_contacts, log_trace_poses, trace_rows
from ddwmr_twin.sinks.rerun.style import (
    EVENT_COLOR,
    EVENT_MARKER_HEIGHT_M,
    EVENT_MERGE_M,
    GHOST_RGBA,
    GRID_COLOR,
    GRID_SPACING_M,
    PATH_LIFT_M,
    REF_BAND_COLOR,
    REF_COLOR,
    REF_PIN_HEIGHT_M,
    REF_RING_RADIUS_M,
    TIMELINE,
    TRAIL_RADII_M,
    TRAIL_RADIUS_M,
    plant_color,
    plant_path,
    scene_center,
)

__all__ = ["wheel_angles", "planar_qpos", "pose_source", "log_world", "log_robot",
           "log_robot_geometry", "log_robot_poses", "log_paths", "log_events", "view_of"]


def pose_source(result: SimulationResult) -> str:
    """How the 3D robot of ``result`` is placed, for the view's title."""
    if result.trace is not None:
        rate = ""
        if result.trace.n_samples > 1:
            dt = float(np.median(np.diff(result.trace.time_s)))
            rate = f" at {1.0 / dt:.3g} Hz" if dt > 0 else ""
        return f"{result.plant}: MuJoCo's own body poses and contacts{rate}"
    if result.plant == "analytic":
        return "analytic: drawn at its x, y, θ (the model has no height, roll or pitch)"
    return f"{result.plant}: drawn at its x, y, θ (no MuJoCo trace was captured)"


def wheel_angles(result: SimulationResult) -> np.ndarray:
    """Wheel angles (right, left) [rad], shape (N, 2): the cumulative trapezoidal integral of
    the wheel speeds over time, zero at the first sample (the result has no angles)."""
    w = result.wheel_speed_rad_s
    dt = np.diff(result.time_s)[:, None]
    out = np.zeros_like(w, dtype=float)
    out[1:] = np.cumsum(0.5 * (w[1:] + w[:-1]) * dt, axis=0)
    return out

def _visual_spec(params: RobotParams, *, ghost: bool = False, robot: Any = None,
                 timestep_s: float | None = None,
                 tint: tuple[int, int, int] | None = None
                 ) -> tuple[mujoco.MjSpec, RobotNames, dict[str, str]]:
    """The twin's MjSpec made for drawing, built as the plant builds it (the paper's robot,
    or the user's ``robot`` from its own MJCF file, with ``params``), its names and the
    plant's names escaped in it (:func:`~.entity_names.escape_names`): the
    casters become visual-only so the MJCF loader draws them (the loader draws collision
    geoms only for bodies that have no visual geom). ``ghost``: every part in
    :data:`GHOST_RGBA` (the analytic robot beside the twin); ``tint``: the chassis body in
    this colour (one robot per run beside others; the paper's ``chassis_body`` geom, or a
    user robot's visual geoms of its chassis body)."""
    if robot is None:
        spec, names = build_spec(params, wheel_actuators="torque"), PAPER_NAMES
    else:
        from ddwmr_twin.plants.mujoco.robot.build import build_robot_spec

        spec, names = build_robot_spec(robot, params, timestep_s=timestep_s,
                                       integrator="implicitfast", wheel_actuators="torque")
    for _, geoms in names.contacts[2:]:
        for name in geoms:
            caster = spec.geom(name)
            # only where its body has visual geoms: a body with none (MuJoCo's car) has all
            # its collision geoms drawn, and one visual geom would hide them
            if caster is not None and any(_is_visual(g) for g in caster.parent.geoms):
                caster.contype = 0
                caster.conaffinity = 0
    if tint is not None:
        _tint_chassis(spec, names, tint)
    if ghost:
        for geom in spec.geoms:
            if geom.name == names.floor:
                continue
            geom.material = ""
            geom.rgba = list(GHOST_RGBA)
    escaped = escape_names(spec)
    if escaped:
        names = dataclasses.replace(names, floor=escaped.get(names.floor, names.floor),
                                    chassis=escaped.get(names.chassis, names.chassis))
    return spec, names, escaped


def _tint_chassis(spec: mujoco.MjSpec, names: RobotNames, tint: tuple[int, int, int]) -> None:
    """Paint the chassis in ``tint`` (0-255 RGB): the paper's ``chassis_body`` geom, or, on a
    user's robot, the geoms of its chassis body the viewer draws (its visual geoms, or all of
    them where it has none)."""
    rgba = [c / 255.0 for c in tint] + [1.0]
    body = spec.geom("chassis_body")
    if body is not None:
        geoms = [body]
    else:
        chassis = spec.body(names.chassis)
        own = list(chassis.geoms) if chassis is not None else []
        geoms = [g for g in own if _is_visual(g)] or own
    for geom in geoms:
        geom.material = ""
        geom.rgba = rgba


def _is_visual(geom: mujoco.MjsGeom) -> bool:
    """Whether rerun-loader-mjcf takes ``geom`` for a visual geom (no collision, not group 3)."""
    return int(geom.contype) == 0 and int(geom.conaffinity) == 0 and int(geom.group) != 3


def view_of(scenario: Scenario) -> dict[str, Any]:
    """How the 3D view meets ``scenario``'s robot: its chassis body's entity-path name (the
    camera follows it) and its size relative to the paper's robot (the camera's distance)."""
    if scenario.robot is None:
        return {"chassis": PAPER_NAMES.chassis, "scale": 1.0}
    size = scenario.robot.params.caster_distance_m / PAPER_PARAMS.caster_distance_m
    return {"chassis": rr.escape_entity_path_part(scenario.robot.source.chassis),
            "scale": min(3.0, max(0.3, size))}

def planar_qpos(model: mujoco.MjModel, result: SimulationResult,
                idx: np.ndarray, names: RobotNames = PAPER_NAMES) -> np.ndarray:
    """Joint positions of ``model`` at the samples ``idx`` of ``result``, shape (len(idx), nq).

    The 3D pose is the planar pose of the result: the chassis free joint (the robot frame)
    gets (x, y, z0) and the heading θ about z, with z0 its rest height (the wheel radius above
    the floor) and no roll or pitch; the wheel hinges get :func:`wheel_angles`. Joints and
    the chassis are found by name (``names``).
    """

    def qadr(name: str) -> int:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise TwinError(f"the robot model has no joint named {name!r}")
        return int(model.jnt_qposadr[j])

    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.chassis)
    if chassis < 0 or int(model.body_jntadr[chassis]) < 0:
        raise TwinError(f"the robot model has no free body named {names.chassis!r}")
    free = int(model.jnt_qposadr[int(model.body_jntadr[chassis])])
    wheels = [qadr(n) for n in names.wheel_joints]
    z0 = float(model.body_pos[chassis][2])
    phi = wheel_angles(result)[idx]
    half = 0.5 * result.theta_rad[idx]
    qpos = np.tile(model.qpos0, (idx.size, 1))
    qpos[:, free] = result.x_m[idx]
    qpos[:, free + 1] = result.y_m[idx]
    qpos[:, free + 2] = z0
    qpos[:, free + 3] = np.cos(half)
    qpos[:, free + 4:free + 6] = 0.0
    qpos[:, free + 6] = np.sin(half)
    for k, adr in enumerate(wheels):
        qpos[:, adr] = phi[:, k]
    return qpos

def _robot_params(result: SimulationResult, scenario: Scenario) -> RobotParams:

    p = result.info.get("params") if isinstance(result.info, dict) else None
    return p if isinstance(p, RobotParams) else scenario.params

def _grid_lines(center: np.ndarray, half: float) -> list[np.ndarray]:
    """Lines of a square grid of :data:`GRID_SPACING_M` covering the scene [m]."""
    g = GRID_SPACING_M
    lo = np.floor((center - 1.3 * half) / g) * g
    hi = np.ceil((center + 1.3 * half) / g) * g
    xs = np.arange(lo[0], hi[0] + 0.5 * g, g)
    ys = np.arange(lo[1], hi[1] + 0.5 * g, g)
    lines = [np.array([[x, ys[0]], [x, ys[-1]]]) for x in xs]
    lines += [np.array([[xs[0], y], [xs[-1], y]]) for y in ys]
    return lines

def log_world(rec: rr.RecordingStream, scenario: Scenario, results: Sequence[SimulationResult],
               idx: np.ndarray) -> None:
    """Static scene: the floor (from the MJCF), world axes, the top view's grid, the
    reference path, and the moving reference pose (target)."""
    import rerun as rr


    spec, names, _ = _visual_spec(_robot_params(results[0], scenario), robot=scenario.robot,
                                  timestep_s=scenario.plant.timestep_s)
    model = compile_spec(spec)
    floor = MJCFLogger(model, entity_path_prefix="/world")
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.floor)
    if gid >= 0:
        floor.log_geom("/world/floor", model.geom(gid), recording=rec)
    axes = 0.3 * np.eye(3)
    rgb = [(220, 50, 50), (50, 170, 50), (50, 90, 220)]
    rec.log("/world/axes", rr.Arrows3D(origins=np.full((3, 3), [0.0, 0.0, 0.003]),
                                       vectors=axes, colors=rgb, radii=0.006,
                                       labels=["x", "y", "z"]), static=True)
    center, half = scene_center(results)
    rec.log("/top/grid", rr.LineStrips2D(_grid_lines(center, half), colors=[GRID_COLOR],
                                         radii=0.003, draw_order=0.0), static=True)
    rec.log("/top/axes", rr.Arrows2D(origins=np.zeros((2, 2)), vectors=0.3 * np.eye(2),
                                     colors=rgb[:2], radii=0.008, labels=["x", "y"],
                                     draw_order=1.0), static=True)
    r0 = results[0]
    if r0.mode != "tracking" or not np.all(np.isfinite(r0.x_ref_m)):
        return
    t = r0.time_s[idx]
    ref3 = np.column_stack([r0.x_ref_m, r0.y_ref_m, np.full(r0.n_samples, PATH_LIFT_M)])
    rec.log("/world/reference/path", rr.LineStrips3D([ref3], colors=[REF_BAND_COLOR],
                                                     radii=0.013), static=True)
    rec.log("/top/reference/path", rr.LineStrips2D([ref3[:, :2]], colors=[REF_BAND_COLOR],
                                                   radii=0.016, draw_order=2.0), static=True)
    th = r0.theta_ref_rad[idx]
    # the reference pose in 3D: a marker above the chassis on a thin pin from the floor, its
    # heading an arrow at the top, so a robot standing exactly on it does not hide it
    top = ref3[idx] + np.array([0.0, 0.0, REF_PIN_HEIGHT_M])
    vec = 0.2 * np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])
    times = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.log("/world/reference/target", rr.Points3D.from_fields(colors=[REF_COLOR], radii=0.02),
            rr.Arrows3D.from_fields(colors=[REF_COLOR], radii=0.008), static=True)
    rec.send_columns("/world/reference/target", indexes=times,
                     columns=[*rr.Points3D.columns(positions=top),
                              *rr.Arrows3D.columns(origins=top, vectors=vec)])
    pins = np.stack([ref3[idx], top], axis=1)               # (n, 2, 3): floor to marker
    rec.log("/world/reference/pin", rr.LineStrips3D.from_fields(colors=[REF_COLOR],
                                                                radii=0.003), static=True)
    rec.send_columns("/world/reference/pin", indexes=times,
                     columns=rr.LineStrips3D.columns(strips=list(pins)))
    # the top view: a ring around the reference position (the robot's dot shows inside it)
    # and its heading arrow, drawn over the robot
    ang = np.linspace(0.0, 2.0 * np.pi, 33)
    ring = REF_RING_RADIUS_M * np.column_stack([np.cos(ang), np.sin(ang)])
    rec.log("/top/reference/target",
            rr.LineStrips2D.from_fields(colors=[REF_COLOR], radii=0.006, draw_order=12.0),
            rr.Arrows2D.from_fields(colors=[REF_COLOR], radii=0.008, draw_order=12.0),
            static=True)
    rec.send_columns("/top/reference/target", indexes=times,
                     columns=[*rr.LineStrips2D.columns(strips=[ring + p for p in
                                                               ref3[idx, :2]]),
                              *rr.Arrows2D.columns(origins=ref3[idx, :2],
                                                   vectors=vec[:, :2])])

def log_robot(rec: rr.RecordingStream, scenario: Scenario, result: SimulationResult,
              idx: np.ndarray, *, ghost: bool = False, k: int = 0,
              tint: tuple[int, int, int] | None = None) -> None:
    """The MJCF geometry of the robot (static, through rerun-loader-mjcf), its body poses over
    time (``send_columns`` of ``Transform3D`` per body) and, with a trace, its contacts. The
    k-th run beside others: ``tint`` its chassis, its heading arrow in its colour."""
    model, logger = log_robot_geometry(rec, scenario, result, ghost=ghost, k=k, tint=tint)
    log_robot_poses(rec, model, logger, result, idx)

def log_robot_geometry(rec: rr.RecordingStream, scenario: Scenario, result: SimulationResult,
                       *, ghost: bool = False, k: int = 0,
                       tint: tuple[int, int, int] | None = None) -> tuple[Any, Any]:
    """Static robot geometry and heading arrow; returns (visual model, loader) for the poses.
    ``ghost``: drawn in one translucent colour (:data:`GHOST_RGBA`); ``tint``: the chassis in
    that colour."""

    spec, names, escaped = _visual_spec(_robot_params(result, scenario), ghost=ghost,
                                        robot=scenario.robot,
                                        timestep_s=scenario.plant.timestep_s, tint=tint)
    floor = spec.geom(names.floor)
    if floor is not None:
        spec.delete(floor)  # the floor is drawn once, under /world
    model = compile_spec(spec)
    base = plant_path(result.plant)
    logger = _geometry_logger(model, entity_path_prefix=f"{base}/robot",
                              opacity=GHOST_RGBA[3] if ghost else None)
    logger.paths = mapped_paths(logger.paths, escaped)
    logger.twin_names = names
    rec.set_time(TIMELINE, duration=0.0)  # the loader logs primitive geoms on the timeline
    logger.log_model(recording=rec)
    rec.reset_time()
    # heading arrow, fixed in the chassis frame (it moves with the chassis transform): out of
    # the nose at mid-height, clear of the contact-force arrows rising through the chassis
    color = plant_color(result.plant, k)
    origin, vector, radius = [0.29, 0.0, 0.035], [0.25, 0.0, 0.0], 0.012
    if scenario.robot is not None:    # the same proportions on a robot of its own size
        s = scenario.robot.params.caster_distance_m / 0.25
        origin, vector, radius = [0.29 * s, 0.0, 0.035 * s], [0.25 * s, 0.0, 0.0], 0.012 * s
    rec.log(f"{base}/heading", rr.CoordinateFrame(logger.paths.body_frame(names.chassis)),
            rr.Arrows3D(origins=[origin], vectors=[vector], colors=[color], radii=radius),
            static=True)
    return model, logger

def log_robot_poses(rec: rr.RecordingStream, model: Any, logger: Any,
                    result: SimulationResult, idx: np.ndarray, *, since: int = -1) -> None:
    """Body poses up to the samples ``idx``.

    With a trace: MuJoCo's captured poses of every row after sample ``since`` up to the last
    of ``idx``, and the contact arrows (:mod:`ddwmr_twin.sinks.rerun.physics`). Without one:
    the planar pose at the samples ``idx`` through MuJoCo's forward kinematics, batched by
    the loader's MJCFRecorder (one send_columns of Transform3D per body).
    """
    from rerun_loader_mjcf import MJCFRecorder

    if idx.size == 0:
        return
    if result.trace is not None:
        rows = trace_rows(result.trace, idx, since)
        log_trace_poses(rec, logger, result.trace, rows)
        log_contacts(rec, plant_path(result.plant), result.trace, rows,
                     static_style=since < 0)
        return
    data = mujoco.MjData(model)
    t = result.time_s[idx]
    with MJCFRecorder(logger, timeline_name=TIMELINE, recording=rec) as recorder:
        names = getattr(logger, "twin_names", PAPER_NAMES)
        for i, q in enumerate(planar_qpos(model, result, idx, names)):
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            recorder.record(data, duration=float(t[i]))

def _geometry_logger(model: mujoco.MjModel, **kwargs: Any) -> Any:
    """An ``MJCFLogger`` whose ``log_model`` logs the geometry only: the body transforms are
    sent afterwards, for all samples at once, with ``send_columns`` (``log_model`` would
    otherwise also log the poses of a default ``MjData`` at the current time)."""

    class GeometryLogger(MJCFLogger):
        def log_data(self, data: Any, recording: Any = None) -> None:
            del data, recording

    return GeometryLogger(model, **kwargs)

def log_paths(rec: rr.RecordingStream, result: SimulationResult, idx: np.ndarray,
              k: int, *, multi: bool = False) -> None:
    """Travelled path (one segment per logged sample, shown as a growing trail) and the
    robot's position and heading in the top view; ``multi``: beside another plant's
    (:data:`TRAIL_RADII_M`)."""

    base = plant_path(result.plant)
    color = plant_color(result.plant, k)
    if not multi:
        r3, r2 = TRAIL_RADIUS_M
    elif result.plant in TRAIL_RADII_M:
        r3, r2 = TRAIL_RADII_M[result.plant]
    else:   # the k-th of several runs: narrower than the one before, drawn over it
        r3, r2 = max(0.0035, 0.011 - 0.0025 * k), max(0.004, 0.012 - 0.003 * k)
    # a later run's dot sits inside the earlier ones'
    marker = max(0.015, 0.035 - 0.01 * k) if multi else 0.035
    xy = np.column_stack([result.x_m, result.y_m])
    t = result.time_s[idx]
    # segment j joins logged samples j-1 and j through every full-rate sample in between
    # (views of one array: Rerun converts contiguous views twice as fast as fresh arrays)
    seg2 = [xy[a:b + 1] for a, b in itertools.pairwise(idx)]
    if seg2:
        seg_times = [rr.TimeColumn(TIMELINE, duration=t[1:])]
        xyz = np.column_stack([xy, np.full(len(xy), PATH_LIFT_M * (2 + k))])
        seg3 = [xyz[a:b + 1] for a, b in itertools.pairwise(idx)]
        rec.log(f"{base}/trail", rr.LineStrips3D.from_fields(colors=[color], radii=r3),
                static=True)
        rec.send_columns(f"{base}/trail", indexes=seg_times,
                         columns=rr.LineStrips3D.columns(strips=seg3))
        rec.log(f"/top/{result.plant}/trail",
                rr.LineStrips2D.from_fields(colors=[color], radii=r2, draw_order=5.0 + k),
                static=True)
        rec.send_columns(f"/top/{result.plant}/trail", indexes=seg_times,
                         columns=rr.LineStrips2D.columns(strips=seg2))
    th = result.theta_rad[idx]
    pts = xy[idx]
    vec = 0.25 * np.column_stack([np.cos(th), np.sin(th)])
    rec.log(f"/top/{result.plant}/robot",
            rr.Points2D.from_fields(colors=[color], radii=marker, labels=[result.plant],
                                    show_labels=False, draw_order=[10.0 + k]),
            rr.Arrows2D.from_fields(colors=[color], radii=0.35 * marker, draw_order=10.0 + k),
            static=True)
    rec.send_columns(f"/top/{result.plant}/robot", indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=[*rr.Points2D.columns(positions=pts),
                              *rr.Arrows2D.columns(origins=pts, vectors=vec)])

def log_events(rec: rr.RecordingStream, results: Sequence[SimulationResult]) -> None:
    """Events as text-log entries at their times, and as labelled markers at the robot's
    position in the 3D and top views."""

    for r in results:
        if not r.events:
            continue
        te = np.array([e.time_s for e in r.events], float)
        texts = [f"[{r.plant}] {e.kind}: {e.description} (t = {e.time_s:g} s)" for e in r.events]
        times = [rr.TimeColumn(TIMELINE, duration=te)]
        rec.send_columns("/events", indexes=times,
                         columns=rr.TextLog.columns(text=texts, level=["WARN"] * len(texts)))
        # markers: events closer than EVENT_MERGE_M to the previous marker share it
        j = np.clip(np.searchsorted(r.time_s, te), 0, r.n_samples - 1)
        spots = np.column_stack([r.x_m[j], r.y_m[j]])
        m_t: list[float] = []
        m_xy: list[np.ndarray] = []
        m_lab: list[str] = []
        m_kind: list[str] = []
        for e, xy in zip(r.events, spots, strict=True):
            label = f"{e.kind} {e.time_s:g} s"
            if m_xy and float(np.hypot(*(xy - m_xy[-1]))) < EVENT_MERGE_M:
                if e.kind == f"{m_kind[-1]}_end":   # a fault and its end: "push 10–10.1 s"
                    m_lab[-1] = m_lab[-1][:-2] + f"–{e.time_s:g} s"
                else:
                    m_lab[-1] += f", {label}"
                continue
            m_kind.append(e.kind)
            m_t.append(e.time_s)
            m_xy.append(xy)
            m_lab.append(label)
        mtimes = [rr.TimeColumn(TIMELINE, duration=np.array(m_t))]
        pos2 = np.array(m_xy)
        rec.log(f"/top/{r.plant}/events", rr.Points2D.from_fields(colors=[EVENT_COLOR],
                                                                  radii=0.03,
                                                                  show_labels=True,
                                                                  draw_order=[20.0]),
                static=True)
        rec.send_columns(f"/top/{r.plant}/events", indexes=mtimes,
                         columns=rr.Points2D.columns(positions=pos2, labels=m_lab))
        rec.log(f"{plant_path(r.plant)}/events",
                rr.Points3D.from_fields(colors=[EVENT_COLOR], radii=0.03, show_labels=True),
                static=True)
        pos3 = np.column_stack([pos2, np.full(len(m_t), EVENT_MARKER_HEIGHT_M)])
        rec.send_columns(f"{plant_path(r.plant)}/events", indexes=mtimes,
                         columns=rr.Points3D.columns(positions=pos3, labels=m_lab))
