"""The default dashboard of a run's recording (a Rerun blueprint)."""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sinks.rerun.style import (
    GRID_SPACING_M,
    TIMELINE,
    plant_path,
    scene_center,
)

__all__ = ["build_blueprint"]


def build_blueprint(results: Sequence[SimulationResult], *, plots_tab: int = 0,
                    docs_tab: int = 0) -> rrb.Blueprint:
    """The default layout: 3D twin and top view on the left with the metrics and scenario
    documents; on the right, tabs of time-series groups (tracking; speeds; drives).

    Args:
        results: the recorded runs (their plants and extent shape the layout and camera).
        plots_tab: tab of time series shown first (0 tracking, 1 speeds, 2 drives).
        docs_tab: document tab shown first (0 metrics, 1 scenario, 2 events).
    """

    plants = [r.plant for r in results]
    tracking = results[0].mode == "tracking"
    center, half = scene_center(results)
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
        name=f"Top view x–y (y up, grid {GRID_SPACING_M:g} m)", origin="/",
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
