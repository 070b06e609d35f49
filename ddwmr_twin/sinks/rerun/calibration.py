"""Recordings of calibration: a fit (log beside the fitted and the starting model, the
residuals, the parameter table) and a replay (log beside the twin with nominal and fitted
parameters: the robot in 3D, the paths in the top view, every signal and its error).

Everything is on the duration timeline ``sim_time`` (log time from its first sample [s]),
batched with ``send_columns``; series at the log's full rate, the 3D robot at the logging
rate. Written through :func:`ddwmr_twin.sinks.rerun.record.send_to_sinks` (atomic file,
viewers).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ddwmr_twin.calibration.fit import FitResult
from ddwmr_twin.calibration.model import SIGNAL_UNITS, measured_signals, pose_fresh_rows
from ddwmr_twin.calibration.replay import ReplayResult
from ddwmr_twin.calibration.report import fit_status
from ddwmr_twin.io.format import format_number
from ddwmr_twin.sinks.rerun.record import send_to_sinks
from ddwmr_twin.sinks.rerun.series import send_series
from ddwmr_twin.sinks.rerun.style import (
    DEFAULT_LOG_RATE_HZ,
    GRID_SPACING_M,
    TIMELINE,
    decimation_indices,
    plant_color,
    plant_path,
    scene_center,
    stacked_widths,
    time_axis,
)
from ddwmr_twin.sinks.rerun.world import log_paths, log_robot, log_world

__all__ = ["record_fit", "record_replay"]

LOG_COLOR = (40, 40, 40)
FIT_COLOR = (214, 39, 40)
START_COLOR = (160, 160, 160)
_LABELS = {"wheel_speed_right_rad_s": "wheel speed right", "wheel_speed_left_rad_s":
           "wheel speed left", "current_right_a": "current right", "current_left_a":
           "current left", "x_m": "x", "y_m": "y", "theta_rad": "θ",
           "position_m": "position"}


def _md_table(rows: list[list[str]], head: list[str]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _fit_markdown(result: FitResult) -> str:
    from ddwmr_twin.calibration.parameters import UNITS, value_of

    status = fit_status(result)
    lines = [f"# Fit of {result.log.source or 'a log'}", "", result.log.describe(), "",
             "## Parameters (95 % intervals)", ""]
    rows = []
    for n in list(result.free) + list(result.fixed) + list(result.held):
        unit = UNITS.get(n.rpartition(".")[2], "")
        iv = ""
        if n in result.interval_95:
            lo, hi = result.interval_95[n]
            iv = f"[{format_number(lo, 5)}, {format_number(hi, 5)}]"
        st = status[n] if n not in result.held else "held (see below)"
        rows.append([n, format_number(value_of(result.params, n), 5), unit, iv,
                     format_number(result.start_value(n), 5), st])
    lines += _md_table(rows, ["parameter", "value", "unit", "95 % interval", "start",
                              "status"])
    if result.held:
        lines += ["", "## Held, and why", ""]
        lines += [f"- **{n}**: {why}" for n, why in result.held.items()]
    if result.combinations:
        lines += ["", "## What the log determines", ""]
        lines += _md_table([[c["name"], format_number(c["value"], 5),
                             f"[{format_number(c['interval_95'][0], 5)}, "
                             f"{format_number(c['interval_95'][1], 5)}]"]
                            for c in result.combinations], ["combination", "value", "95 %"])
    lines += ["", "## Residual RMS (model − log)", ""]
    lines += _md_table([[s, format_number(v["fit"], 4), format_number(v["start"], 4),
                         SIGNAL_UNITS[s]] for s, v in result.residual_rms.items()],
                       ["signal", "fitted", "start", "unit"])
    lines += ["", f"Wheel speeds averaged over {result.window_s * 1e3:.3f} ms; "
              f"{result.optimizer['evaluations']} model evaluations, "
              f"{result.wall_time_s:.1f} s."]
    return "\n".join(lines)


def _log_fit(rec: rr.RecordingStream, result: FitResult) -> None:
    log = result.log
    t = log.time_s - log.time_s[0]
    meas = measured_signals(log)
    fresh = pose_fresh_rows(log)
    for s, m in meas.items():
        unit = SIGNAL_UNITS[s]
        rows = fresh if s in ("x_m", "y_m", "theta_rad") else slice(None)
        lab = _LABELS[s]
        # the viewer draws fitted, log, start in that (path) order: each one narrower than
        # the one before, so that where they coincide each still shows
        w = stacked_widths(["fitted", "log", "start"], base=1.0, step=1.75)
        send_series(rec, f"/fit/{s}/log", t[rows], m[rows], [f"{lab}: log [{unit}]"],
                    [LOG_COLOR], width=w["log"])
        send_series(rec, f"/fit/{s}/fitted", t, result.prediction[s],
                    [f"{lab}: fitted model [{unit}]"], [FIT_COLOR], width=w["fitted"])
        send_series(rec, f"/fit/{s}/start", t, result.prediction_start[s],
                    [f"{lab}: starting model [{unit}]"], [START_COLOR], width=w["start"])
        send_series(rec, f"/fit/residual/{s}", t[rows], (result.prediction[s] - m)[rows],
                    [f"{lab}: fitted − log [{unit}]"], [FIT_COLOR])
    send_series(rec, "/fit/voltage", t, log.voltage_v, ["u right [V]", "u left [V]"],
                [(214, 39, 40), (31, 119, 180)])
    if log.pose is not None:
        pts = log.pose[fresh, :2]
        rec.log("/top/log", rr.Points2D(pts, colors=[LOG_COLOR],
                                        radii=rr.Radius.ui_points(1.5)), static=True)
        fit_xy = np.column_stack([result.prediction["x_m"], result.prediction["y_m"]])
        rec.log("/top/odometry_fitted", rr.LineStrips2D([fit_xy], colors=[FIT_COLOR],
                                                        radii=rr.Radius.ui_points(1.5)),
                static=True)
    rec.log("/info/fit", rr.TextDocument(_fit_markdown(result),
                                         media_type=rr.MediaType.MARKDOWN), static=True)


def _fit_blueprint(result: FitResult) -> rrb.Blueprint:
    signals = list(result.residual_rms)
    axis = time_axis(float(result.log.duration_s))

    def view(s: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=f"{_LABELS[s]} [{SIGNAL_UNITS[s]}]: log, fitted, start",
                                  origin=f"/fit/{s}", axis_x=axis,
                                  plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom))

    tabs = [rrb.Vertical(*[view(s) for s in signals if s.startswith(kind)], name=name)
            for kind, name in (("wheel", "Wheel speeds"), ("current", "Currents"))
            if any(s.startswith(kind) for s in signals)]
    pose = [s for s in signals if s in ("x_m", "y_m", "theta_rad")]
    if pose:
        tabs.append(rrb.Vertical(*[view(s) for s in pose], name="Pose"))
    tabs.append(rrb.Vertical(*[rrb.TimeSeriesView(name=f"residual {_LABELS[s]} "
                                                  f"[{SIGNAL_UNITS[s]}]",
                                                  origin=f"/fit/residual/{s}", axis_x=axis)
                               for s in signals], name="Residuals"))
    tabs.append(rrb.Vertical(rrb.TimeSeriesView(name="Logged voltages [V]",
                                                origin="/fit/voltage", axis_x=axis),
                             name="Voltages"))
    left = [rrb.TextDocumentView(name="Fit", origin="/info/fit")]
    if pose:
        left.append(rrb.Spatial2DView(name="Top view: logged pose fixes (dark) and the fitted "
                                      "odometry (red)", origin="/top"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left), rrb.Tabs(*tabs), column_shares=[1.0, 1.3]),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE))


def record_fit(result: FitResult, *, path: Path | None = None, spawn: bool = False,
               connect: str | None = None) -> Path | None:
    """Record ``result`` (log, fitted and starting model, residuals, the parameter table)."""
    return send_to_sinks(lambda rec: _log_fit(rec, result), blueprint=_fit_blueprint(result),
                         path=path, spawn=spawn, connect=connect)


# ----------------------------------------------------------------------------------- replay

def _twin_runs(result: ReplayResult) -> list[Any]:
    return [dataclasses.replace(r, plant=f"twin_{label}") for label, r in result.runs.items()]


def _replay_markdown(result: ReplayResult) -> str:
    log = result.log
    labels = list(result.runs)
    lines = [f"# Replay of {log.source or 'a log'}", "", log.describe(), "",
             f"Twin: {result.scenario.plant.type}, open loop on the logged voltages from the "
             "logged initial pose, at rest.", ""]
    if not result.starts_at_rest:
        lines += ["**The log does not start at rest; the twin does.**", ""]
    lines += ["Parameters: " + "; ".join(f"{lb}: {result.params_source[lb]}" for lb in labels),
              ""]
    # one narrow table per parameter set (a wide one is cut in the document's pane)
    units = dict(SIGNAL_UNITS, position_m="m")
    for lb in labels:
        lines += [f"## Twin with the {lb} parameters − log", ""]
        rows = []
        for name, d in result.differences[lb].items():
            pct = f"{d['rms_percent_of_peak']:.2f}" if "rms_percent_of_peak" in d else ""
            rows.append([_LABELS.get(name, name.replace("_m", "")), units.get(name, ""),
                         format_number(d["rms"], 4), pct, format_number(d["max"], 4)])
        lines += _md_table(rows, ["signal", "unit", "RMS", "RMS % of log peak", "max"])
        lines.append("")
    lines += ["Log peaks: " + ", ".join(f"{_LABELS.get(n, n)} {format_number(v, 4)} "
                                       f"{units.get(n, '')}" for n, v in result.peak.items())]
    return "\n".join(lines)


def _log_replay(rec: rr.RecordingStream, result: ReplayResult, log_rate_hz: float) -> None:
    log = result.log
    runs = _twin_runs(result)
    r0 = runs[0]
    idx = decimation_indices(r0.n_samples, r0.control_rate_hz, log_rate_hz)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    log_world(rec, result.scenario, runs, idx)
    colors = {r.plant: plant_color(r.plant, k) for k, r in enumerate(runs)}
    for k, r in enumerate(runs):
        log_robot(rec, result.scenario, r, idx, ghost=k != 0, k=k)
        log_paths(rec, r, idx, k)
    t = log.time_s - log.time_s[0]
    if log.pose is not None:
        xy = log.pose[:, :2]
        rec.log("/top/log/path", rr.LineStrips2D([xy], colors=[LOG_COLOR],
                                                 radii=rr.Radius.ui_points(2.0),
                                                 draw_order=4.0), static=True)
        rec.log("/world/log/path", rr.LineStrips3D(
            [np.column_stack([xy, np.full(len(xy), 0.003)])], colors=[LOG_COLOR],
            radii=0.005), static=True)
    meas = measured_signals(log)
    # drawn in path order (log, twin_fitted, twin_nominal): each narrower than the one before
    widths = stacked_widths(["log", *(r.plant for r in runs)], base=1.0, step=1.75)
    for name, m in meas.items():
        unit = SIGNAL_UNITS[name]
        lab = _LABELS[name]
        send_series(rec, f"/replay/{name}/log", t, m, [f"{lab}: log [{unit}]"], [LOG_COLOR],
                    width=widths["log"])
        for r in runs:
            twin = np.interp(t, r.time_s, _signal(r, name))
            send_series(rec, f"/replay/{name}/{r.plant}", t, twin,
                        [f"{lab}: {r.plant} [{unit}]"], [colors[r.plant]],
                        width=widths[r.plant])
            send_series(rec, f"/replay/error/{name}/{r.plant}", t, twin - m,
                        [f"{lab}: {r.plant} − log [{unit}]"], [colors[r.plant]])
    send_series(rec, "/replay/voltage", t, log.voltage_v, ["u right [V]", "u left [V]"],
                [(214, 39, 40), (31, 119, 180)])
    rec.log("/info/replay", rr.TextDocument(_replay_markdown(result),
                                            media_type=rr.MediaType.MARKDOWN), static=True)


def _signal(r: Any, name: str) -> np.ndarray:
    return {"wheel_speed_right_rad_s": r.wheel_speed_rad_s[:, 0],
            "wheel_speed_left_rad_s": r.wheel_speed_rad_s[:, 1],
            "current_right_a": r.current_a[:, 0], "current_left_a": r.current_a[:, 1],
            "x_m": r.x_m, "y_m": r.y_m, "theta_rad": r.theta_rad}[name]


def _replay_blueprint(result: ReplayResult) -> rrb.Blueprint:
    runs = _twin_runs(result)
    signals = list(measured_signals(result.log))
    center, half = scene_center(runs)
    cx, cy = float(center[0]), float(center[1])
    d = 1.2 * half + 0.35
    axis = time_axis(float(result.log.duration_s))

    def view(s: str, error: bool = False) -> rrb.TimeSeriesView:
        what = "twin − log" if error else "log and twins"
        return rrb.TimeSeriesView(name=f"{_LABELS[s]} [{SIGNAL_UNITS[s]}]: {what}",
                                  origin=f"/replay/error/{s}" if error else f"/replay/{s}",
                                  axis_x=axis,
                                  plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom))

    groups = [("wheel", "Wheel speeds"), ("current", "Currents")]
    tabs = [rrb.Vertical(*[view(s) for s in signals if s.startswith(k)], name=n)
            for k, n in groups if any(s.startswith(k) for s in signals)]
    pose = [s for s in signals if s in ("x_m", "y_m", "theta_rad")]
    if pose:
        tabs.append(rrb.Vertical(*[view(s) for s in pose], name="Pose"))
    tabs.append(rrb.Vertical(*[view(s, error=True) for s in signals], name="Errors"))
    tabs.append(rrb.Vertical(rrb.TimeSeriesView(name="Logged voltages [V]",
                                                origin="/replay/voltage", axis_x=axis),
                             name="Voltages"))
    view3d = rrb.Spatial3DView(
        name="3D · " + " · ".join(
            f"{r.plant} ({'blue' if k == 0 else 'orange ghost'}): drawn at its x, y, θ"
            for k, r in enumerate(runs)) + " · the logged path dark", origin="/",
        contents=["+ /world/**", *[f"+ {plant_path(r.plant)}/**" for r in runs]],
        eye_controls=rrb.EyeControls3D(position=[cx + 0.35 * d, cy - 1.5 * d, 1.05 * d],
                                       look_target=[cx, cy, 0.0], eye_up=[0.0, 0.0, 1.0]),
        background=rrb.Background(color=[235, 238, 242]))
    view2d = rrb.Spatial2DView(
        name=f"Top view (grid {GRID_SPACING_M:g} m): log dark, twins coloured",
        origin="/", contents=["+ /top/**"],
        visual_bounds=rrb.VisualBounds2D(x_range=[cx - 1.15 * half, cx + 1.15 * half],
                                         y_range=[-(cy + 1.15 * half), -(cy - 1.15 * half)]))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(view3d, rrb.Horizontal(view2d, rrb.TextDocumentView(
                name="Differences", origin="/info/replay"), column_shares=[1.0, 1.3])),
            rrb.Tabs(*tabs), column_shares=[1.1, 1.0]),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE))


def record_replay(result: ReplayResult, *, path: Path | None = None, spawn: bool = False,
                  connect: str | None = None,
                  log_rate_hz: float = DEFAULT_LOG_RATE_HZ) -> Path | None:
    """Record the replay: log and twins in one recording."""
    return send_to_sinks(lambda rec: _log_replay(rec, result, log_rate_hz),
                         blueprint=_replay_blueprint(result), path=path, spawn=spawn,
                         connect=connect)
