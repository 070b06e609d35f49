"""The default dashboard of a run's recording (a Rerun blueprint)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb

from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sinks.rerun.compare import COMPARE_ROOT, pair
from ddwmr_twin.sinks.rerun.style import (
    GRID_SPACING_M,
    TIMELINE,
    plant_color,
    plant_path,
    scene_center,
    time_axis,
)
from ddwmr_twin.sinks.rerun.world import pose_source

__all__ = ["build_blueprint"]


_COLOUR_NAMES = {(31, 119, 180): "blue", (255, 127, 14): "orange", (148, 103, 189): "purple",
                 (140, 86, 75): "brown", (227, 119, 194): "pink", (127, 127, 127): "grey",
                 (188, 189, 34): "olive", (23, 190, 207): "cyan"}
"""The names of :data:`~ddwmr_twin.sinks.rerun.style.RUN_COLORS`, for titles."""


def view3d_name(results: Sequence[SimulationResult]) -> str:
    """Title of the 3D view: what places each robot (MuJoCo's own state, or the planar pose
    x, y, θ of a plant that has no other)."""
    both = pair(results)
    r0 = results[0]
    ref = (" · reference: green pin" if r0.mode == "tracking"
           and bool(np.all(np.isfinite(r0.x_ref_m))) else "")
    if both is not None:
        twin = both[0]
        rate = ""
        if twin.trace is not None and twin.trace.n_samples > 1:
            dt = float(np.median(np.diff(twin.trace.time_s)))
            rate = f" at {1.0 / dt:.3g} Hz" if dt > 0 else ""
        placed = f"MuJoCo's own state{rate}" if twin.trace is not None else "its x, y, θ"
        return f"3D · twin: {placed} · analytic: orange ghost at its x, y, θ{ref}"
    if len(results) > 1:       # runs beside each other (a controller comparison): one line
        names = ", ".join(f"{r.plant} ({_COLOUR_NAMES.get(plant_color(r.plant, k), 'tinted')})"
                          for k, r in enumerate(results))
        how = {pose_source(r).partition(": ")[2] for r in results}
        return f"3D · {names}: {' / '.join(sorted(how))}{ref}"
    return "3D · " + pose_source(r0) + ref


def build_blueprint(results: Sequence[SimulationResult], *, plots_tab: int | None = None,
                    docs_tab: int = 0, chassis: str = "chassis", scale: float = 1.0,
                    extra_tabs: Sequence[rrb.Container] = ()) -> rrb.Blueprint:
    """The default layout: 3D robot(s) and top view on the left with the metrics and scenario
    documents; on the right, tabs of time-series groups.

    Tabs: *Twin vs analytic* (with both plants: position and heading differences, X and Y of
    both), *Tracking* (or *Step response*), *Speeds*, *Drives*, and *Chassis & contacts* when
    a run carries MuJoCo's trace (chassis height, roll and pitch, contact loads, wheel slip).

    Args:
        results: the recorded runs (their plants and extent shape the layout and camera).
        plots_tab: index of the tab of time series shown first (default: the first, which
            is *Twin vs analytic* with both plants, else *Tracking*).
        docs_tab: document tab shown first (0 metrics, 1 scenario, 2 events).
        chassis: the robot's chassis body (the 3D camera follows it).
        extra_tabs: further tabs of the time-series side, after the others (e.g. a
            tuning's progress).
    """

    plants = [r.plant for r in results]
    tracking = results[0].mode == "tracking"
    center, half = scene_center(results)
    cx, cy = float(center[0]), float(center[1])
    # the viewer opens a recording at its end: the camera starts 1.3 m from the robot's last
    # pose (of a live stream: its start pose) and follows its chassis; the top view has the
    # whole path
    x_end, y_end = float(results[0].x_m[-1]), float(results[0].y_m[-1])
    trail_range = rrb.VisibleTimeRanges(rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0)))
    grow3 = {f"{plant_path(p)}/trail": trail_range for p in plants}
    grow3.update({f"{plant_path(p)}/events": trail_range for p in plants})
    view3d = rrb.Spatial3DView(
        name=view3d_name(results), origin="/",
        contents=["+ /world/**", *[f"+ {plant_path(p)}/**" for p in plants],
                  *[f"- {plant_path(p)}/series/**" for p in plants]],
        overrides=grow3,
        eye_controls=rrb.EyeControls3D(
            position=[x_end + 0.45 * scale, y_end - 1.0 * scale, 0.65 * scale],
            look_target=[x_end, y_end, 0.05 * scale],
            eye_up=[0.0, 0.0, 1.0],
            tracking_entity=f"{plant_path(plants[0])}/robot/bodies/{chassis}"),
        line_grid=rrb.LineGrid3D(visible=False),
        background=rrb.Background(color=[235, 238, 242]),
    )
    grow2 = {f"/top/{p}/trail": trail_range for p in plants}
    grow2.update({f"/top/{p}/events": trail_range for p in plants})
    view2d = rrb.Spatial2DView(
        name=f"Top view x–y (y up, grid {GRID_SPACING_M:g} m)", origin="/",
        contents=["+ /top/**"], overrides=grow2,
        # room around the path for the event labels and the reference ring
        visual_bounds=rrb.VisualBounds2D(x_range=[cx - 1.3 * half, cx + 1.3 * half],
                                         y_range=[-(cy + 1.3 * half), -(cy - 1.3 * half)]),
        background=rrb.Background(color=[250, 250, 250]),
    )

    axis = time_axis(float(results[0].time_s[-1]))

    def ts(name: str, keys: Sequence[str], ref: str | None = None, *,
           corner: rrb.Corner2D = rrb.Corner2D.RightBottom) -> rrb.TimeSeriesView:
        contents = [f"+ {plant_path(p)}/series/{k}" for p in plants for k in keys]
        if ref is not None and tracking:
            contents.append(f"+ /reference/series/{ref}")
        return rrb.TimeSeriesView(name=name, origin="/", contents=contents, axis_x=axis,
                                  plot_legend=rrb.PlotLegend(corner))

    if tracking:
        track = rrb.Vertical(
            ts("X vs reference [m]", ["x"], "x"), ts("Y vs reference [m]", ["y"], "y"),
            ts("θ vs reference [rad]", ["theta"], "theta"),
            # errors die out after the start: their legends at the top right cover nothing
            ts("Position errors e_x, e_y [m]", ["error_position"],
               corner=rrb.Corner2D.RightTop),
            ts("Heading error e_θ [rad]", ["error_heading"], corner=rrb.Corner2D.RightTop),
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
    tabs = [track, speeds, drives]
    traced = [r.plant for r in results if r.trace is not None]
    if traced:
        def tr(name: str, key: str) -> rrb.TimeSeriesView:
            return rrb.TimeSeriesView(
                name=name, origin="/", contents=[f"+ {plant_path(p)}/series/{key}"
                                                 for p in traced], axis_x=axis,
                plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom))

        tabs.append(rrb.Vertical(
            tr("Chassis frame height above the floor [m] (MuJoCo)", "chassis_height"),
            tr("Chassis roll and pitch [rad] (MuJoCo)", "chassis_tilt"),
            tr("Contact loads: wheels and caster [N] (MuJoCo)", "contact_load"),
            tr("Wheel slip at the contact [m/s] (MuJoCo)", "wheel_slip"),
            name="Chassis & contacts"))
    if pair(results) is not None:
        def cmp(name: str, key: str) -> rrb.TimeSeriesView:
            return rrb.TimeSeriesView(name=name, origin=f"{COMPARE_ROOT}/series/{key}",
                                      axis_x=axis,
                                      plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom))

        tabs.insert(0, rrb.Vertical(
            cmp("Position difference twin − analytic [m]", "position_difference"),
            cmp("Heading difference twin − analytic [rad]", "heading_difference"),
            ts("X: twin and analytic [m]", ["x"], "x"), ts("Y: twin and analytic [m]", ["y"], "y"),
            name="Twin vs analytic"))
    tabs += list(extra_tabs)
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
            rrb.Tabs(*tabs, active_tab=plots_tab or 0),
            column_shares=[1.15, 1.0],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
    )
