"""Rerun recordings and live views of simulation results: the whole twin at a glance.

:func:`record_results` sends one or two finished runs (the MuJoCo twin and, with
``--compare``, the analytic model) to any combination of sinks at once: an ``.rrd`` file
(written atomically), a spawned viewer, and a running viewer (gRPC). All sinks receive the
same data through one :class:`rerun.RecordingStream` with several sinks
(``RecordingStream.set_sinks``), together with a default blueprint (the dashboard layout).

Everything is logged on the duration timeline ``sim_time`` [s], decimated from the control
rate by a whole stride to ``log_rate_hz`` (the last sample is always kept), and batched with
``send_columns``: one call per entity for all samples, so the cost is linear in the run length.
Entity layout and choices: ``docs/recording.md``.

This is the only module of the package that imports ``rerun`` (lazily, inside functions), so
the physics never depends on it.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ddwmr_twin.errors import OutputError, TwinError
from ddwmr_twin.result import SimulationResult

if TYPE_CHECKING:  # pragma: no cover - typing only
    import mujoco
    import rerun as rr
    import rerun.blueprint as rrb

    from ddwmr_twin.params import RobotParams
    from ddwmr_twin.scenario import Scenario

__all__ = ["TIMELINE", "DEFAULT_LOG_RATE_HZ", "APPLICATION_ID", "DEFAULT_VIEWER_URL",
           "ViewerConnectionError", "viewer_url", "decimation_indices", "wheel_angles",
           "tracking_errors", "planar_qpos", "log_results", "build_blueprint", "record_results",
           "plant_path"]

TIMELINE = "sim_time"
"""Name of the duration timeline every temporal entity is logged on (simulated time [s])."""

DEFAULT_LOG_RATE_HZ = 50.0
"""Default logging rate [Hz]."""

APPLICATION_ID = "ddwmr_twin"
"""Rerun application id of every recording."""

DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
"""gRPC URL of a local viewer on Rerun's default port (``--connect`` without a URL)."""

_FLUSH_TIMEOUT_S = 60.0

_PLANT_COLORS: dict[str, tuple[int, int, int]] = {"mujoco": (31, 119, 180),
                                                  "analytic": (255, 127, 14)}
_OTHER_COLORS = ((148, 103, 189), (140, 86, 75), (227, 119, 194))
_REF_COLOR = (44, 160, 44)
_REF_BAND_COLOR = (120, 200, 120)  # the reference path, drawn wider than the travelled path
_GRID_COLOR = (215, 218, 222)
_GRID_SPACING_M = 0.5
_EVENT_COLOR = (214, 39, 40)
_EVENT_MERGE_M = 0.05  # events this close to the previous marker share its label [m]
_EVENT_MARKER_HEIGHT_M = 0.25  # 3D event markers float above the robot's spot [m]
# (right, left) series colours: the first plant's, then lighter shades for the second
_SIDE_COLORS = ((214, 39, 40), (31, 119, 180))
_SIDE_COLORS_LIGHT = ((255, 152, 150), (158, 202, 225))
_ANALYTIC_OPACITY = 0.45
_PATH_LIFT_M = 0.002  # paths are drawn this high above the floor (no z-fighting) [m]
_SIDES = ("right", "left")


class ViewerConnectionError(TwinError):
    """A live Rerun viewer (``--spawn`` / ``--connect``) could not be reached.

    A recording file asked for in the same call has been written completely before this is
    raised.
    """


# ------------------------------------------------------------------------- pure helpers


def plant_path(plant: str) -> str:
    """Entity path under which everything of one plant is logged (``/plants/<plant>``)."""
    return f"/plants/{plant}"


def decimation_indices(n_samples: int, control_rate_hz: float, log_rate_hz: float) -> np.ndarray:
    """Indices of the samples to log: every ``stride``-th sample plus the last one.

    Args:
        n_samples: number of samples N of the result.
        control_rate_hz: sample rate of the result [Hz].
        log_rate_hz: wanted logging rate [Hz]; the stride is ``round(control/log)`` (at least
            1), so the effective rate is ``control_rate_hz / stride``.

    Returns:
        Increasing sample indices, starting at 0 and ending at N − 1.
    """
    if not (math.isfinite(log_rate_hz) and log_rate_hz > 0):
        raise ValueError(f"log_rate_hz must be a finite number > 0, got {log_rate_hz!r}")
    if n_samples < 1:
        raise ValueError("a result needs at least one sample")
    stride = max(1, round(control_rate_hz / log_rate_hz))
    idx = np.arange(0, n_samples, stride)
    if idx[-1] != n_samples - 1:
        idx = np.append(idx, n_samples - 1)
    return idx


def wheel_angles(result: SimulationResult) -> np.ndarray:
    """Wheel angles (right, left) [rad], shape (N, 2): the cumulative trapezoidal integral of
    the wheel speeds over time, zero at the first sample (the result has no angles)."""
    w = result.wheel_speed_rad_s
    dt = np.diff(result.time_s)[:, None]
    out = np.zeros_like(w, dtype=float)
    out[1:] = np.cumsum(0.5 * (w[1:] + w[:-1]) * dt, axis=0)
    return out


def tracking_errors(result: SimulationResult) -> np.ndarray:
    """Tracking errors (e_x [m], e_y [m], e_θ [rad]) = reference − measured, shape (N, 3),
    the sign of the paper's Fig. 7 and 10 (NaN in open loop)."""
    return np.column_stack([result.x_ref_m - result.x_m, result.y_ref_m - result.y_m,
                            result.theta_ref_rad - result.theta_rad])


def _visual_spec(params: RobotParams) -> mujoco.MjSpec:
    """The twin's MjSpec made for drawing: the caster becomes visual-only so the MJCF loader
    draws it (the loader draws collision geoms only for bodies that have no visual geom)."""
    from ddwmr_twin.mujoco_model import build_spec

    spec = build_spec(params)
    caster = spec.geom("caster")
    if caster is not None:
        caster.contype = 0
        caster.conaffinity = 0
    return spec


def planar_qpos(model: mujoco.MjModel, result: SimulationResult,
                idx: np.ndarray) -> np.ndarray:
    """Joint positions of ``model`` at the samples ``idx`` of ``result``, shape (len(idx), nq).

    The 3D pose is the planar pose of the result: the chassis free joint gets (x, y, z0) and
    the heading θ about z, with z0 its rest height (the wheel radius) and no roll or pitch;
    the wheel hinges get :func:`wheel_angles`. Joints are found by name.
    """
    import mujoco

    def qadr(name: str) -> int:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise TwinError(f"the robot model has no joint named {name!r}")
        return int(model.jnt_qposadr[j])

    free = qadr("chassis_free")
    wheels = [qadr(f"{s}_wheel") for s in _SIDES]
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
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


# ---------------------------------------------------------------------------- documents


def format_value(v: Any, digits: int = 4) -> str:
    """A metric for a table: ``digits`` significant digits, ``n/a`` for None or non-finite."""
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if math.isfinite(v) else "n/a"
    return str(v)


_fmt = format_value


def _metrics_markdown(metrics: dict[str, Any] | None, results: Sequence[SimulationResult]) -> str:
    """Markdown of the run's metrics: a short table, then the full JSON."""
    lines = ["# Metrics", ""]
    if not metrics:
        return "\n".join([*lines, "No metrics were given."])
    per_plant = [metrics]
    if isinstance(metrics.get("analytic"), dict):
        per_plant.append(metrics["analytic"])
    head = "| | " + " | ".join(str(m.get("plant", "?")) for m in per_plant) + " |"
    lines += [head, "|---" * (len(per_plant) + 1) + "|"]

    def row(label: str, get) -> None:
        vals = []
        for m in per_plant:
            try:
                vals.append(_fmt(get(m)))
            except (KeyError, TypeError):
                vals.append("n/a")
        lines.append(f"| {label} | " + " | ".join(vals) + " |")

    if "rrmse_percent" in metrics:
        row("RRMSE X [%]", lambda m: m["rrmse_percent"]["x"])
        row("RRMSE Y [%]", lambda m: m["rrmse_percent"]["y"])
        row("RRMSE θ [%]", lambda m: m["rrmse_percent"]["theta"])
        row("RMSE position [m]", lambda m: m["rmse"]["position_m"])
        row("RMSE θ [rad]", lambda m: m["rmse"]["theta_rad"])
        row("steady RMSE position [m]", lambda m: m["steady_rmse"]["position_m"])
        row("settling time (band) [s]", lambda m: m["settling_time_s"])
    if "step_response" in metrics:
        row("step voltage [V]", lambda m: m["step_response"]["step_voltage_v"])
        row("ν peak [m/s per V]", lambda m: m["step_response"]["v_peak"])
        row("ν final [m/s per V]", lambda m: m["step_response"]["v_final"])
        row("ω peak [rad/s per V]", lambda m: m["step_response"]["omega_peak"])
        row("ω final [rad/s per V]", lambda m: m["step_response"]["omega_final"])
    row("max abs u [V]", lambda m: m["max_abs_voltage_v"])
    row("max abs i [A]", lambda m: m["max_abs_current_a"])
    row("electrical energy [J]", lambda m: m["electrical_energy_j"])
    row("wall time [s]", lambda m: m["wall_time_s"])
    if isinstance(metrics.get("agreement"), dict):
        a = metrics["agreement"]
        lines += ["", "**Twin vs analytic:** position RMS "
                  f"{_fmt(a.get('position_rms_m'))} m (max {_fmt(a.get('position_max_m'))} m), "
                  f"heading RMS {_fmt(a.get('theta_rms_rad'))} rad"]
    events = [e for r in results for e in r.events]
    if events:
        lines += ["", "**Events:**"]
        lines += [f"- t = {e.time_s:g} s: {e.kind}: {e.description}" for e in events]
    lines += ["", "## All metrics (JSON)", "", "```json",
              json.dumps(metrics, indent=2, default=str), "```"]
    return "\n".join(lines)


def _scenario_markdown(scenario: Scenario, results: Sequence[SimulationResult],
                       log_stride_hz: float) -> str:
    """Markdown of the scenario: what ran, then its TOML text (or a summary if built in code)."""
    r0 = results[0]
    lines = [f"# Scenario `{scenario.name}`", ""]
    if scenario.description:
        lines += [scenario.description, ""]
    lines += ["| what ran | |", "|---|---|",
              f"| mode | {scenario.mode} |",
              f"| plants | {', '.join(r.plant for r in results)} |",
              f"| simulated time [s] | {r0.time_s[-1]:g} |",
              f"| control rate [Hz] | {r0.control_rate_hz:g} |",
              f"| physics timestep [s] | {_fmt(r0.physics_timestep_s)} |",
              f"| MuJoCo integrator / actuator | {scenario.plant.integrator} / "
              f"{scenario.plant.actuator} |",
              f"| logging rate [Hz] | {log_stride_hz:g} |", ""]
    text = None
    if scenario.source:
        try:
            text = Path(scenario.source).read_text(encoding="utf-8")
        except OSError:
            text = None
    if text is not None:
        lines += [f"Source: `{scenario.source}` (values given on the command line, such as "
                  "the duration, override the file; the table above is what ran).", "",
                  "```toml", text.rstrip("\n"), "```"]
    else:
        p = scenario.initial_pose
        lines += ["Built in code (no file). Summary:", "", "```text",
                  f"duration_s    = {scenario.duration_s:g}",
                  f"initial_pose  = x {p.x_m:g} m, y {p.y_m:g} m, θ {p.theta_rad:g} rad",
                  f"reference     = {json.dumps(scenario.reference_spec, default=str)}",
                  "voltage_profile = "
                  f"{[(v.until_s, v.voltage_v) for v in scenario.voltage_profile]}",
                  f"controller    = {scenario.controller}",
                  f"plant         = {scenario.plant}",
                  "```"]
    return "\n".join(lines)


# ------------------------------------------------------------------------------ logging


def _plant_color(plant: str, k: int) -> tuple[int, int, int]:
    return _PLANT_COLORS.get(plant, _OTHER_COLORS[k % len(_OTHER_COLORS)])


def _side_colors(k: int) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
    """Colours of the right and left series of the k-th plant (dark, then light shades)."""
    return _SIDE_COLORS if k == 0 else _SIDE_COLORS_LIGHT


def _send_series(rec: rr.RecordingStream, path: str, t: np.ndarray, values: np.ndarray,
                 names: Sequence[str], colors: Sequence[tuple[int, int, int]]) -> None:
    """One time-series entity: the columns of ``values`` (n, k) as k named lines."""
    import rerun as rr

    rec.log(path, rr.SeriesLines(names=list(names), colors=list(colors), widths=1.5),
            static=True)
    vals = np.asarray(values, float)
    if vals.ndim == 1:
        vals = vals[:, None]
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=rr.Scalars.columns(scalars=vals))


def _robot_params(result: SimulationResult, scenario: Scenario) -> RobotParams:
    from ddwmr_twin.params import RobotParams

    p = result.info.get("params") if isinstance(result.info, dict) else None
    return p if isinstance(p, RobotParams) else scenario.params


def _grid_lines(center: np.ndarray, half: float) -> list[np.ndarray]:
    """Lines of a square grid of :data:`_GRID_SPACING_M` covering the scene [m]."""
    g = _GRID_SPACING_M
    lo = np.floor((center - 1.3 * half) / g) * g
    hi = np.ceil((center + 1.3 * half) / g) * g
    xs = np.arange(lo[0], hi[0] + 0.5 * g, g)
    ys = np.arange(lo[1], hi[1] + 0.5 * g, g)
    lines = [np.array([[x, ys[0]], [x, ys[-1]]]) for x in xs]
    lines += [np.array([[xs[0], y], [xs[-1], y]]) for y in ys]
    return lines


def _log_world(rec: rr.RecordingStream, scenario: Scenario, results: Sequence[SimulationResult],
               idx: np.ndarray) -> None:
    """Static scene: the floor (from the MJCF), world axes, the top view's grid, the
    reference path, and the moving reference pose (target)."""
    import mujoco
    import rerun as rr
    from rerun_loader_mjcf import MJCFLogger

    from ddwmr_twin.mujoco_model import compile_spec

    model = compile_spec(_visual_spec(_robot_params(results[0], scenario)))
    floor = MJCFLogger(model, entity_path_prefix="/world")
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if gid >= 0:
        floor.log_geom("/world/floor", model.geom(gid), recording=rec)
    axes = 0.3 * np.eye(3)
    rgb = [(220, 50, 50), (50, 170, 50), (50, 90, 220)]
    rec.log("/world/axes", rr.Arrows3D(origins=np.full((3, 3), [0.0, 0.0, 0.003]),
                                       vectors=axes, colors=rgb, radii=0.006,
                                       labels=["x", "y", "z"]), static=True)
    center, half = _scene_center(results)
    rec.log("/top/grid", rr.LineStrips2D(_grid_lines(center, half), colors=[_GRID_COLOR],
                                         radii=0.003, draw_order=0.0), static=True)
    rec.log("/top/axes", rr.Arrows2D(origins=np.zeros((2, 2)), vectors=0.3 * np.eye(2),
                                     colors=rgb[:2], radii=0.008, labels=["x", "y"],
                                     draw_order=1.0), static=True)
    r0 = results[0]
    if r0.mode != "tracking" or not np.all(np.isfinite(r0.x_ref_m)):
        return
    t = r0.time_s[idx]
    ref3 = np.column_stack([r0.x_ref_m, r0.y_ref_m, np.full(r0.n_samples, _PATH_LIFT_M)])
    rec.log("/world/reference/path", rr.LineStrips3D([ref3], colors=[_REF_BAND_COLOR],
                                                     radii=0.013), static=True)
    rec.log("/top/reference/path", rr.LineStrips2D([ref3[:, :2]], colors=[_REF_BAND_COLOR],
                                                   radii=0.016, draw_order=2.0), static=True)
    th = r0.theta_ref_rad[idx]
    pts = ref3[idx] + np.array([0.0, 0.0, 0.01])
    vec = 0.2 * np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])
    times = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.log("/world/reference/target", rr.Points3D.from_fields(colors=[_REF_COLOR], radii=0.02),
            rr.Arrows3D.from_fields(colors=[_REF_COLOR], radii=0.008), static=True)
    rec.send_columns("/world/reference/target", indexes=times,
                     columns=[*rr.Points3D.columns(positions=pts),
                              *rr.Arrows3D.columns(origins=pts, vectors=vec)])
    rec.log("/top/reference/target",
            rr.Points2D.from_fields(colors=[_REF_COLOR], radii=0.025, draw_order=[8.0]),
            rr.Arrows2D.from_fields(colors=[_REF_COLOR], radii=0.01, draw_order=8.0),
            static=True)
    rec.send_columns("/top/reference/target", indexes=times,
                     columns=[*rr.Points2D.columns(positions=pts[:, :2]),
                              *rr.Arrows2D.columns(origins=pts[:, :2], vectors=vec[:, :2])])


def _log_robot(rec: rr.RecordingStream, scenario: Scenario, result: SimulationResult,
               idx: np.ndarray, opacity: float | None) -> None:
    """The MJCF geometry of the robot (static, through rerun-loader-mjcf) and its body poses
    over time (the loader's ``MJCFRecorder``: ``send_columns`` of ``Transform3D`` per body)."""
    model, logger = _log_robot_geometry(rec, scenario, result, opacity)
    _log_robot_poses(rec, model, logger, result, idx)


def _log_robot_geometry(rec: rr.RecordingStream, scenario: Scenario, result: SimulationResult,
                        opacity: float | None) -> tuple[Any, Any]:
    """Static robot geometry and heading arrow; returns (visual model, loader) for the poses."""
    import rerun as rr

    from ddwmr_twin.mujoco_model import compile_spec

    spec = _visual_spec(_robot_params(result, scenario))
    floor = spec.geom("floor")
    if floor is not None:
        spec.delete(floor)  # the floor is drawn once, under /world
    model = compile_spec(spec)
    base = plant_path(result.plant)
    logger = _geometry_logger(model, entity_path_prefix=f"{base}/robot", opacity=opacity)
    rec.set_time(TIMELINE, duration=0.0)  # the loader logs primitive geoms on the timeline
    logger.log_model(recording=rec)
    rec.reset_time()
    # heading arrow, fixed in the chassis frame: it moves with the chassis transform
    color = _plant_color(result.plant, 0)
    rec.log(f"{base}/heading", rr.CoordinateFrame(logger.paths.body_frame("chassis")),
            rr.Arrows3D(origins=[[0.0, 0.0, 0.09]], vectors=[[0.42, 0.0, 0.0]], colors=[color],
                        radii=0.012), static=True)
    return model, logger


def _log_robot_poses(rec: rr.RecordingStream, model: Any, logger: Any,
                     result: SimulationResult, idx: np.ndarray) -> None:
    """Body poses at the samples ``idx`` by MuJoCo's forward kinematics, batched by the
    loader's MJCFRecorder (one send_columns of Transform3D per body)."""
    import mujoco
    from rerun_loader_mjcf import MJCFRecorder

    if idx.size == 0:
        return
    data = mujoco.MjData(model)
    t = result.time_s[idx]
    with MJCFRecorder(logger, timeline_name=TIMELINE, recording=rec) as recorder:
        for i, q in enumerate(planar_qpos(model, result, idx)):
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            recorder.record(data, duration=float(t[i]))


def _geometry_logger(model: mujoco.MjModel, **kwargs: Any) -> Any:
    """An ``MJCFLogger`` whose ``log_model`` logs the geometry only: the body transforms are
    sent afterwards, for all samples at once, with ``send_columns`` (``log_model`` would
    otherwise also log the poses of a default ``MjData`` at the current time)."""
    from rerun_loader_mjcf import MJCFLogger

    class GeometryLogger(MJCFLogger):
        def log_data(self, data: Any, recording: Any = None) -> None:
            del data, recording

    return GeometryLogger(model, **kwargs)


def _log_paths(rec: rr.RecordingStream, result: SimulationResult, idx: np.ndarray,
               k: int) -> None:
    """Travelled path (one segment per logged sample, shown as a growing trail) and the
    robot's position and heading in the top view."""
    import rerun as rr

    base = plant_path(result.plant)
    color = _plant_color(result.plant, k)
    xy = np.column_stack([result.x_m, result.y_m])
    t = result.time_s[idx]
    # segment j joins logged samples j-1 and j through every full-rate sample in between
    seg2 = [xy[a:b + 1] for a, b in itertools.pairwise(idx)]
    if seg2:
        seg_times = [rr.TimeColumn(TIMELINE, duration=t[1:])]
        lift = _PATH_LIFT_M * (2 + k)
        seg3 = [np.column_stack([s, np.full(len(s), lift)]) for s in seg2]
        rec.log(f"{base}/trail", rr.LineStrips3D.from_fields(colors=[color], radii=0.005),
                static=True)
        rec.send_columns(f"{base}/trail", indexes=seg_times,
                         columns=rr.LineStrips3D.columns(strips=seg3))
        rec.log(f"/top/{result.plant}/trail",
                rr.LineStrips2D.from_fields(colors=[color], radii=0.006, draw_order=5.0 + k),
                static=True)
        rec.send_columns(f"/top/{result.plant}/trail", indexes=seg_times,
                         columns=rr.LineStrips2D.columns(strips=seg2))
    th = result.theta_rad[idx]
    pts = xy[idx]
    vec = 0.25 * np.column_stack([np.cos(th), np.sin(th)])
    rec.log(f"/top/{result.plant}/robot",
            rr.Points2D.from_fields(colors=[color], radii=0.035, labels=[result.plant],
                                    show_labels=False, draw_order=[10.0 + k]),
            rr.Arrows2D.from_fields(colors=[color], radii=0.012, draw_order=10.0 + k),
            static=True)
    rec.send_columns(f"/top/{result.plant}/robot", indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=[*rr.Points2D.columns(positions=pts),
                              *rr.Arrows2D.columns(origins=pts, vectors=vec)])


def _log_series(rec: rr.RecordingStream, result: SimulationResult, idx: np.ndarray,
                k: int, multi: bool) -> None:
    """The time-series groups of one plant under ``/plants/<plant>/series/...``."""
    base = f"{plant_path(result.plant)}/series"
    t = result.time_s[idx]
    p = result.plant
    sfx = f" · {p}" if multi else ""
    c = _plant_color(p, k)
    cr, cl = _side_colors(k)
    tracking = result.mode == "tracking"
    for key, arr, label in (("x", result.x_m, "x [m]"), ("y", result.y_m, "y [m]"),
                            ("theta", result.theta_rad, "θ [rad]")):
        _send_series(rec, f"{base}/{key}", t, arr[idx], [label + sfx], [c])
    if tracking:
        e = tracking_errors(result)[idx]
        _send_series(rec, f"{base}/error_position", t, e[:, :2],
                     [f"e_x = x_ref − x [m]{sfx}", f"e_y = y_ref − y [m]{sfx}"], [cr, cl])
        _send_series(rec, f"{base}/error_heading", t, e[:, 2], [f"e_θ = θ_ref − θ [rad]{sfx}"],
                     [c])
    ref_col = tuple(min(255, v + 90) for v in c) if multi else _REF_COLOR
    if tracking and np.all(np.isfinite(result.nu_ref_m_s)):
        _send_series(rec, f"{base}/nu", t, np.column_stack([result.nu_m_s, result.nu_ref_m_s])[idx],
                     [f"ν [m/s]{sfx}", f"ν_ref [m/s]{sfx}"], [c, ref_col])
        _send_series(rec, f"{base}/omega", t,
                     np.column_stack([result.omega_rad_s, result.omega_ref_rad_s])[idx],
                     [f"ω [rad/s]{sfx}", f"ω_ref [rad/s]{sfx}"], [c, ref_col])
    else:
        _send_series(rec, f"{base}/nu", t, result.nu_m_s[idx], [f"ν [m/s]{sfx}"], [c])
        _send_series(rec, f"{base}/omega", t, result.omega_rad_s[idx], [f"ω [rad/s]{sfx}"], [c])
    pairs = (("voltage", result.voltage_v, "u", "V"), ("current", result.current_a, "i", "A"),
             ("wheel_speed", result.wheel_speed_rad_s, "ω_wheel", "rad/s"),
             ("back_emf", result.back_emf_v, "e_b", "V"),
             ("power", result.electrical_power_w, "P = u·i", "W"))
    for key, arr, sym, unit in pairs:
        _send_series(rec, f"{base}/{key}", t, arr[idx],
                     [f"{sym} right [{unit}]{sfx}", f"{sym} left [{unit}]{sfx}"], [cr, cl])


def _log_reference_series(rec: rr.RecordingStream, result: SimulationResult,
                          idx: np.ndarray) -> None:
    """The pose reference (shared by all plants) under ``/reference/series``."""
    if result.mode != "tracking" or not np.all(np.isfinite(result.x_ref_m)):
        return
    t = result.time_s[idx]
    for key, arr, label in (("x", result.x_ref_m, "x_ref [m]"), ("y", result.y_ref_m,
                                                                   "y_ref [m]"),
                            ("theta", result.theta_ref_rad, "θ_ref [rad]")):
        _send_series(rec, f"/reference/series/{key}", t, arr[idx], [label], [_REF_COLOR])


def _log_events(rec: rr.RecordingStream, results: Sequence[SimulationResult]) -> None:
    """Events as text-log entries at their times, and as labelled markers at the robot's
    position in the 3D and top views."""
    import rerun as rr

    for r in results:
        if not r.events:
            continue
        te = np.array([e.time_s for e in r.events], float)
        texts = [f"[{r.plant}] {e.kind}: {e.description} (t = {e.time_s:g} s)" for e in r.events]
        times = [rr.TimeColumn(TIMELINE, duration=te)]
        rec.send_columns("/events", indexes=times,
                         columns=rr.TextLog.columns(text=texts, level=["WARN"] * len(texts)))
        # markers: events closer than _EVENT_MERGE_M to the previous marker share it
        j = np.clip(np.searchsorted(r.time_s, te), 0, r.n_samples - 1)
        spots = np.column_stack([r.x_m[j], r.y_m[j]])
        m_t: list[float] = []
        m_xy: list[np.ndarray] = []
        m_lab: list[str] = []
        for e, xy in zip(r.events, spots, strict=True):
            label = f"{e.kind} ({e.time_s:g} s)"
            if m_xy and float(np.hypot(*(xy - m_xy[-1]))) < _EVENT_MERGE_M:
                m_lab[-1] += f", {label}"
                continue
            m_t.append(e.time_s)
            m_xy.append(xy)
            m_lab.append(label)
        mtimes = [rr.TimeColumn(TIMELINE, duration=np.array(m_t))]
        pos2 = np.array(m_xy)
        rec.log(f"/top/{r.plant}/events", rr.Points2D.from_fields(colors=[_EVENT_COLOR],
                                                                  radii=0.03,
                                                                  show_labels=True,
                                                                  draw_order=[20.0]),
                static=True)
        rec.send_columns(f"/top/{r.plant}/events", indexes=mtimes,
                         columns=rr.Points2D.columns(positions=pos2, labels=m_lab))
        rec.log(f"{plant_path(r.plant)}/events",
                rr.Points3D.from_fields(colors=[_EVENT_COLOR], radii=0.03, show_labels=True),
                static=True)
        pos3 = np.column_stack([pos2, np.full(len(m_t), _EVENT_MARKER_HEIGHT_M)])
        rec.send_columns(f"{plant_path(r.plant)}/events", indexes=mtimes,
                         columns=rr.Points3D.columns(positions=pos3, labels=m_lab))


def log_results(rec: rr.RecordingStream, results: Sequence[SimulationResult], *,
                scenario: Scenario, metrics: dict[str, Any] | None = None,
                log_rate_hz: float = DEFAULT_LOG_RATE_HZ) -> None:
    """Log ``results`` (one or several plants of one scenario) to the stream ``rec``.

    Args:
        rec: an open recording stream (sinks already set).
        results: the runs; all on the same time grid, one per plant.
        scenario: the scenario they ran.
        metrics: the metrics dict (``api.scenario_metrics``; with ``--compare`` it holds the
            analytic one under ``"analytic"``), attached as a text document.
        log_rate_hz: logging rate [Hz].
    """
    import rerun as rr

    if not results:
        raise ValueError("record_results needs at least one result")
    plants = [r.plant for r in results]
    if len(set(plants)) != len(plants):
        raise ValueError(f"one result per plant, got plants {plants}")
    r0 = results[0]
    idx = decimation_indices(r0.n_samples, r0.control_rate_hz, log_rate_hz)
    for r in results[1:]:
        if r.n_samples != r0.n_samples:
            raise ValueError("the results to record must share one time grid")
    effective_hz = r0.control_rate_hz / max(1, round(r0.control_rate_hz / log_rate_hz))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    # the top view: 2D has its y axis pointing down on screen; a static mirror puts y up
    # (the logged values stay the true x, y [m])
    rec.log("/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    _log_world(rec, scenario, results, idx)
    multi = len(results) > 1
    for k, r in enumerate(results):
        _log_robot(rec, scenario, r, idx,
                   opacity=_ANALYTIC_OPACITY if (multi and r.plant == "analytic") else None)
        _log_paths(rec, r, idx, k)
        _log_series(rec, r, idx, k, multi)
    _log_reference_series(rec, r0, idx)
    _log_events(rec, results)
    rec.log("/info/metrics", rr.TextDocument(_metrics_markdown(metrics, results),
                                             media_type=rr.MediaType.MARKDOWN), static=True)
    rec.log("/info/scenario", rr.TextDocument(_scenario_markdown(scenario, results, effective_hz),
                                              media_type=rr.MediaType.MARKDOWN), static=True)


# ---------------------------------------------------------------------------- blueprint


def _scene_center(results: Sequence[SimulationResult]) -> tuple[np.ndarray, float]:
    """Centre [m] and half-extent [m] of everything drawn in the plane."""
    xs = [r.x_m for r in results] + [r.x_ref_m for r in results]
    ys = [r.y_m for r in results] + [r.y_ref_m for r in results]
    x = np.concatenate(xs)
    y = np.concatenate(ys)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    lo = np.array([x.min(), y.min()])
    hi = np.array([x.max(), y.max()])
    half = float(max(0.5 * (hi - lo).max(), 0.4))
    return 0.5 * (lo + hi), half


def build_blueprint(results: Sequence[SimulationResult], *, plots_tab: int = 0,
                    docs_tab: int = 0) -> rrb.Blueprint:
    """The default layout: 3D twin and top view on the left with the metrics and scenario
    documents; on the right, tabs of time-series groups (tracking; speeds; drives).

    Args:
        results: the recorded runs (their plants and extent shape the layout and camera).
        plots_tab: tab of time series shown first (0 tracking, 1 speeds, 2 drives).
        docs_tab: document tab shown first (0 metrics, 1 scenario, 2 events).
    """
    import rerun.blueprint as rrb

    plants = [r.plant for r in results]
    tracking = results[0].mode == "tracking"
    center, half = _scene_center(results)
    cx, cy = float(center[0]), float(center[1])
    d = 1.2 * half + 0.35
    trail_range = rrb.VisibleTimeRanges(rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0)))
    grow3 = {f"{plant_path(p)}/trail": trail_range for p in plants}
    grow3.update({f"{plant_path(p)}/events": trail_range for p in plants})
    view3d = rrb.Spatial3DView(
        name="3D twin (planar pose of the result)", origin="/",
        contents=["+ /world/**", *[f"+ {plant_path(p)}/**" for p in plants],
                  *[f"- {plant_path(p)}/series/**" for p in plants]],
        overrides=grow3,
        eye_controls=rrb.EyeControls3D(position=[cx + 0.35 * d, cy - 1.5 * d, 1.05 * d],
                                       look_target=[cx, cy, 0.0], eye_up=[0.0, 0.0, 1.0]),
        line_grid=rrb.LineGrid3D(visible=False),
        background=rrb.Background(color=[235, 238, 242]),
    )
    grow2 = {f"/top/{p}/trail": trail_range for p in plants}
    grow2.update({f"/top/{p}/events": trail_range for p in plants})
    view2d = rrb.Spatial2DView(
        name=f"Top view x–y (y up, grid {_GRID_SPACING_M:g} m)", origin="/",
        contents=["+ /top/**"], overrides=grow2,
        visual_bounds=rrb.VisualBounds2D(x_range=[cx - 1.15 * half, cx + 1.15 * half],
                                         y_range=[-(cy + 1.15 * half), -(cy - 1.15 * half)]),
        background=rrb.Background(color=[250, 250, 250]),
    )

    def ts(name: str, keys: Sequence[str], ref: str | None = None) -> rrb.TimeSeriesView:
        contents = [f"+ {plant_path(p)}/series/{k}" for p in plants for k in keys]
        if ref is not None and tracking:
            contents.append(f"+ /reference/series/{ref}")
        return rrb.TimeSeriesView(name=name, origin="/", contents=contents,
                                  plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom))

    if tracking:
        track = rrb.Vertical(
            ts("X vs reference [m]", ["x"], "x"), ts("Y vs reference [m]", ["y"], "y"),
            ts("θ vs reference [rad]", ["theta"], "theta"),
            ts("Position errors e_x, e_y [m]", ["error_position"]),
            ts("Heading error e_θ [rad]", ["error_heading"]),
            name="Tracking")
        speeds = rrb.Vertical(ts("Forward speed ν vs inner-loop reference [m/s]", ["nu"]),
                              ts("Yaw rate ω vs inner-loop reference [rad/s]", ["omega"]),
                              ts("Wheel speeds [rad/s]", ["wheel_speed"]), name="Speeds")
    else:
        track = rrb.Vertical(ts("Forward speed ν: step response [m/s]", ["nu"]),
                             ts("Yaw rate ω: step response [rad/s]", ["omega"]),
                             ts("X [m]", ["x"]), ts("Y [m]", ["y"]), ts("θ [rad]", ["theta"]),
                             name="Step response")
        speeds = rrb.Vertical(ts("Wheel speeds [rad/s]", ["wheel_speed"]), name="Speeds")
    drives = rrb.Vertical(ts("Armature voltages u [V]", ["voltage"]),
                          ts("Armature currents i [A]", ["current"]),
                          ts("Back-EMF e_b [V]", ["back_emf"]),
                          ts("Electrical power u·i [W]", ["power"]), name="Drives")
    docs = rrb.Tabs(
        rrb.TextDocumentView(name="Metrics", origin="/info/metrics"),
        rrb.TextDocumentView(name="Scenario", origin="/info/scenario"),
        rrb.TextLogView(name="Events", origin="/events",
                        columns=rrb.TextLogColumns(text_log_columns=["loglevel", "body"])),
        active_tab=docs_tab,
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(view3d, rrb.Horizontal(view2d, docs, column_shares=[1.1, 1.0]),
                         row_shares=[1.25, 1.0]),
            rrb.Tabs(track, speeds, drives, active_tab=plots_tab),
            column_shares=[1.15, 1.0],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
    )


# -------------------------------------------------------------------------------- sinks


_GRPC_SCHEMES = {"rerun": 443, "rerun+http": 80, "rerun+https": 443}


def viewer_url(connect: str) -> str:
    """The gRPC URL of a viewer to stream to, from a ``--connect`` value.

    ``""`` means the local viewer on Rerun's default port; a bare port number ``P`` means
    ``rerun+http://127.0.0.1:P/proxy``; anything else must be a Rerun gRPC URL
    (``rerun+http://HOST:PORT/proxy``, or ``rerun://`` / ``rerun+https://``). No rerun import.

    Raises:
        OutputError: the value is not such a URL (checkable before a run).
    """
    text = connect.strip()
    if not text:
        return DEFAULT_VIEWER_URL
    if text.isdigit():
        port = int(text)
        if not 0 < port < 65536:
            raise OutputError(f"--connect {connect!r}: a port must be in 1..65535")
        return f"rerun+http://127.0.0.1:{port}/proxy"
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError as exc:
        raise OutputError(f"--connect {connect!r} is not a URL: {exc}") from None
    del port
    if parts.scheme not in _GRPC_SCHEMES or not parts.hostname or parts.path != "/proxy":
        raise OutputError(f"--connect {connect!r} is not a Rerun gRPC URL; expected "
                          "rerun+http://HOST:PORT/proxy (or rerun://, rerun+https://) "
                          "or a port number")
    return text


def _reachable(url: str, timeout_s: float = 2.0) -> bool:
    """Whether something accepts TCP connections at the host and port of ``url``."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    port = parts.port or _GRPC_SCHEMES.get(parts.scheme, 80)
    try:
        socket.create_connection((parts.hostname, port), timeout=timeout_s).close()
    except OSError:
        return False
    return True


def viewer_urls(*, spawn: bool, connect: str | None) -> tuple[list[str], list[str]]:
    """Start a viewer (``spawn``) and resolve ``connect`` (see :func:`viewer_url`); returns
    (the viewer URLs that answer, one problem line per URL that does not). Each address is
    probed first: a gRPC sink to nobody would hold the flush until its timeout.

    Raises:
        ViewerConnectionError: ``spawn`` could not start the viewer process.
    """
    import rerun as rr

    urls: list[str] = [viewer_url(connect)] if connect is not None else []
    if spawn:
        try:
            rr.RecordingStream(APPLICATION_ID).spawn(connect=False)
        except Exception as exc:  # the viewer binary may be missing or fail to start
            raise ViewerConnectionError(f"--spawn: could not start the Rerun viewer: {exc}") \
                from None
        if DEFAULT_VIEWER_URL not in urls:
            urls.insert(0, DEFAULT_VIEWER_URL)
    live = [u for u in urls if _reachable(u)]
    return live, [f"no Rerun viewer answers at {u}" for u in urls if u not in live]


def record_results(results: Sequence[SimulationResult], *, scenario: Scenario,
                   metrics: dict[str, Any] | None = None, path: Path | None = None,
                   spawn: bool = False, connect: str | None = None,
                   log_rate_hz: float = DEFAULT_LOG_RATE_HZ) -> Path | None:
    """Send ``results`` to every sink asked for, all at once, with the default blueprint.

    Args:
        results: one result, or ``[twin, analytic]`` (``--compare``): both plants land in
            one recording under ``/plants/<plant>``.
        scenario: the scenario they ran (its TOML text is attached).
        metrics: the metrics dict, attached as a markdown document.
        path: ``.rrd`` file to write (atomically: a temporary file renamed when complete).
        spawn: start a Rerun viewer on the default port and stream to it.
        connect: stream to a running viewer at this gRPC URL (``""``: the local default
            ``rerun+http://127.0.0.1:9876/proxy``); ``None``: no connection.
        log_rate_hz: logging rate [Hz] (the results are decimated by a whole stride).

    Returns:
        The recording path if one was written, else ``None``.

    Raises:
        OutputError: the file cannot be written.
        ViewerConnectionError: a live viewer could not be reached (the file, if any, has
            been written).
    """
    import rerun as rr

    if path is None and not spawn and connect is None:
        return None
    results = list(results)
    blueprint = build_blueprint(results)
    live, problems = viewer_urls(spawn=spawn, connect=connect)

    def stream(tmp: Path | None) -> None:
        rec = rr.RecordingStream(APPLICATION_ID)
        sinks: list[Any] = [rr.GrpcSink(u) for u in live]
        if tmp is not None:
            sinks.append(rr.FileSink(str(tmp)))
        if not sinks:
            return
        rec.set_sinks(*sinks)
        rec.send_blueprint(blueprint, make_active=True, make_default=True)
        log_results(rec, results, scenario=scenario, metrics=metrics, log_rate_hz=log_rate_hz)
        try:
            rec.flush(timeout_sec=_FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            if not live:
                raise OutputError(f"--record {str(path)!r}: {exc}") from None
            problems.append(f"streaming to {', '.join(live)} failed: {exc}")
        finally:
            rec.disconnect()

    if path is not None:
        from ddwmr_twin.outputs import atomic_path

        try:
            with atomic_path(path) as tmp:
                stream(tmp)
                if not tmp.is_file() or tmp.stat().st_size == 0:
                    raise OutputError(f"--record {str(path)!r}: Rerun wrote no data")
                mask = os.umask(0)
                os.umask(mask)
                os.chmod(tmp, 0o666 & ~mask)  # the temporary file was private (mkstemp)
        except OSError as exc:
            if isinstance(exc, OutputError):
                raise
            raise OutputError(f"--record {str(path)!r}: {exc}") from None
    else:
        stream(None)
    if problems:
        done = f"; the recording {str(path)!r} was written" if path is not None else ""
        raise ViewerConnectionError("; ".join(problems) + done)
    return Path(path) if path is not None else None


# ---------------------------------------------------------------------------- live stream


def _preview_result(scenario: Scenario, plant: str, duration_s: float) -> SimulationResult:
    """A result that holds only what is known before a run: the time grid, the reference
    and the start pose (for the static scene and the blueprint of a live stream)."""
    from ddwmr_twin.simulation import reference_series

    ts = scenario.controller.period_s
    n = round(duration_s / ts)
    t = np.arange(n + 1, dtype=float) * ts
    x_ref, y_ref, th_ref = reference_series(scenario, t, scenario.initial_pose.theta_rad)
    pose = scenario.initial_pose
    one = np.ones_like(t)
    two = np.zeros((t.size, 2))
    nan = np.full_like(t, np.nan)
    return SimulationResult(
        scenario=scenario.name, plant=plant, mode=scenario.mode, time_s=t,
        x_m=pose.x_m * one, y_m=pose.y_m * one, theta_rad=pose.theta_rad * one,
        x_ref_m=x_ref, y_ref_m=y_ref, theta_ref_rad=th_ref, nu_m_s=nan, omega_rad_s=nan,
        nu_ref_m_s=nan, omega_ref_rad_s=nan, voltage_v=two, current_a=two,
        wheel_speed_rad_s=two, back_emf_v=two, physics_timestep_s=math.nan,
        control_rate_hz=scenario.controller.rate_hz, wall_time_s=math.nan,
        info={"params": scenario.params})


class LiveStream:
    """Streams runs to live Rerun viewers *while they are simulated* (``--spawn``,
    ``--connect``).

    Give :meth:`observer` to :func:`ddwmr_twin.simulation.run` as its ``observer``: every
    observer period (0.2 s of simulated time by default) the new samples are sent with
    ``send_columns``, so the viewer fills in as the simulation goes; the static scene and
    the blueprint go first, the metrics and events last (:meth:`finish`). Only new samples
    are sent each time: the stream grows linearly with the run.

    Args:
        scenario: the scenario about to run.
        plants: the plants that will run, in order (``["mujoco"]``, or both with compare).
        spawn: start a viewer on the default port and stream to it.
        connect: stream to a running viewer at this URL (see :func:`viewer_url`) or ``None``.
        log_rate_hz: logging rate [Hz].
        duration_s: simulated time of the runs [s] (default: the scenario's).

    Raises:
        ViewerConnectionError: no viewer could be reached (before anything is simulated).
    """

    def __init__(self, scenario: Scenario, *, plants: Sequence[str], spawn: bool = False,
                 connect: str | None = None, log_rate_hz: float = DEFAULT_LOG_RATE_HZ,
                 duration_s: float | None = None) -> None:
        import rerun as rr

        live, problems = viewer_urls(spawn=spawn, connect=connect)
        if not live:
            raise ViewerConnectionError("; ".join(problems) or "no live viewer asked for")
        self.urls = live
        self.scenario = scenario
        self.log_rate_hz = float(log_rate_hz)
        duration = scenario.duration_s if duration_s is None else float(duration_s)
        previews = [_preview_result(scenario, p, duration) for p in plants]
        self._plants = list(plants)
        self._multi = len(previews) > 1
        self._rec = rr.RecordingStream(APPLICATION_ID)
        self._rec.set_sinks(*[rr.GrpcSink(u) for u in live])
        self._rec.send_blueprint(build_blueprint(previews), make_active=True, make_default=True)
        rec = self._rec
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        full_idx = decimation_indices(previews[0].n_samples, previews[0].control_rate_hz,
                                      self.log_rate_hz)
        _log_world(rec, scenario, previews, full_idx)
        _log_reference_series(rec, previews[0], full_idx)
        self._stride = int(full_idx[1] - full_idx[0]) if full_idx.size > 1 else 1
        self._robots: dict[str, tuple[Any, Any]] = {}
        self._last: dict[str, int] = {}

    def observer(self, plant: str):
        """The observer for the run on ``plant``: call it with each growing prefix."""
        k = self._plants.index(plant)

        def observe(prefix: SimulationResult) -> None:
            self._send(prefix, k)

        return observe

    def _send(self, prefix: SimulationResult, k: int) -> None:
        rec = self._rec
        plant = prefix.plant
        if plant not in self._robots:
            opacity = _ANALYTIC_OPACITY if (self._multi and plant == "analytic") else None
            self._robots[plant] = _log_robot_geometry(rec, self.scenario, prefix, opacity)
            self._last[plant] = -1
        last = self._last[plant]
        n = prefix.n_samples
        first = last + self._stride if last >= 0 else 0
        new = np.arange(first, n, self._stride)
        if new.size == 0:
            return
        model, logger = self._robots[plant]
        _log_robot_poses(rec, model, logger, prefix, new)
        # the trail joins the previous logged sample to the new ones
        with_prev = np.concatenate([[last], new]) if last >= 0 else new
        _log_paths(rec, prefix, with_prev, k)
        _log_series(rec, prefix, new, k, self._multi)
        self._last[plant] = int(new[-1])

    def finish(self, results: Sequence[SimulationResult],
               metrics: dict[str, Any] | None = None) -> None:
        """Send what is known at the end (events, metrics, scenario), flush and close."""
        import rerun as rr

        rec = self._rec
        try:
            _log_events(rec, results)
            effective = results[0].control_rate_hz / self._stride if results else math.nan
            rec.log("/info/metrics", rr.TextDocument(_metrics_markdown(metrics, results),
                                                     media_type=rr.MediaType.MARKDOWN),
                    static=True)
            rec.log("/info/scenario",
                    rr.TextDocument(_scenario_markdown(self.scenario, results, effective),
                                    media_type=rr.MediaType.MARKDOWN), static=True)
            rec.flush(timeout_sec=_FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            raise ViewerConnectionError(
                f"streaming to {', '.join(self.urls)} failed: {exc}") from None
        finally:
            rec.disconnect()
