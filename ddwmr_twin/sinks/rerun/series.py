"""The time series of a recording: pose vs reference, errors, speeds, drives (batched)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sinks.rerun.style import (
    REF_COLOR,
    REF_SERIES_WIDTH,
    SERIES_WIDTH,
    TIMELINE,
    lighter,
    plant_color,
    plant_path,
    side_colors,
)

__all__ = ["tracking_errors", "send_series", "log_series", "log_reference_series"]


def tracking_errors(result: SimulationResult) -> np.ndarray:
    """Tracking errors (e_x [m], e_y [m], e_θ [rad]) = reference − measured, shape (N, 3),
    the sign of the paper's Fig. 7 and 10 (NaN in open loop)."""
    return np.column_stack([result.x_ref_m - result.x_m, result.y_ref_m - result.y_m,
                            result.theta_ref_rad - result.theta_rad])

def send_series(rec: rr.RecordingStream, path: str, t: np.ndarray, values: np.ndarray,
                names: Sequence[str], colors: Sequence[tuple[int, int, int]], *,
                width: float | Sequence[float] = SERIES_WIDTH) -> None:
    """One time-series entity: the columns of ``values`` (n, k) as k named lines, ``width``
    UI points wide (one for all, or one per line)."""
    widths = [width] * len(names) if isinstance(width, (int, float)) else list(width)
    rec.log(path, rr.SeriesLines(names=list(names), colors=list(colors), widths=widths),
            static=True)
    vals = np.asarray(values, float)
    if vals.ndim == 1:
        vals = vals[:, None]
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t)],
                     columns=rr.Scalars.columns(scalars=vals))

def log_series(rec: rr.RecordingStream, result: SimulationResult, idx: np.ndarray,
               k: int, multi: bool, *, width: float = SERIES_WIDTH) -> None:
    """The time-series groups of one plant under ``/plants/<plant>/series/...``: the k-th
    run (``multi``: beside others; each keeps one colour family and its legends name it),
    its lines ``width`` UI points wide (beside others:
    :func:`~ddwmr_twin.sinks.rerun.style.stacked_widths`, so the later-drawn lines on top
    leave the earlier ones visible)."""
    base = f"{plant_path(result.plant)}/series"
    t = result.time_s[idx]
    p = result.plant
    sfx = f" · {p}" if multi else ""
    c = plant_color(p, k)
    cr, cl = side_colors(k, p, multi=multi)
    w = width

    def send(path: str, vals: np.ndarray, names: Sequence[str],
             colors: Sequence[tuple[int, int, int]]) -> None:
        send_series(rec, path, t, vals, names, colors, width=w)

    tracking = result.mode == "tracking"
    for key, arr, label in (("x", result.x_m, "x [m]"), ("y", result.y_m, "y [m]"),
                            ("theta", result.theta_rad, "θ [rad]")):
        send(f"{base}/{key}", arr[idx], [label + sfx], [c])
    if tracking:
        e = tracking_errors(result)[idx]
        send(f"{base}/error_position", e[:, :2],
             [f"e_x = x_ref − x [m]{sfx}", f"e_y = y_ref − y [m]{sfx}"], [cr, cl])
        send(f"{base}/error_heading", e[:, 2], [f"e_θ = θ_ref − θ [rad]{sfx}"], [c])
    ref_col = lighter(c, 0.55) if multi else REF_COLOR
    if tracking and np.all(np.isfinite(result.nu_ref_m_s)):
        send_series(rec, f"{base}/nu", t,
                    np.column_stack([result.nu_m_s, result.nu_ref_m_s])[idx],
                    [f"ν [m/s]{sfx}", f"ν_ref [m/s]{sfx}"], [c, ref_col],
                    width=[w, REF_SERIES_WIDTH])
        send_series(rec, f"{base}/omega", t,
                    np.column_stack([result.omega_rad_s, result.omega_ref_rad_s])[idx],
                    [f"ω [rad/s]{sfx}", f"ω_ref [rad/s]{sfx}"], [c, ref_col],
                    width=[w, REF_SERIES_WIDTH])
    else:
        send(f"{base}/nu", result.nu_m_s[idx], [f"ν [m/s]{sfx}"], [c])
        send(f"{base}/omega", result.omega_rad_s[idx], [f"ω [rad/s]{sfx}"], [c])
    pairs = (("voltage", result.voltage_v, "u", "V"), ("current", result.current_a, "i", "A"),
             ("wheel_speed", result.wheel_speed_rad_s, "ω_wheel", "rad/s"),
             ("back_emf", result.back_emf_v, "e_b", "V"),
             ("power", result.electrical_power_w, "P = u·i", "W"))
    for key, arr, sym, unit in pairs:
        send(f"{base}/{key}", arr[idx],
             [f"{sym} right [{unit}]{sfx}", f"{sym} left [{unit}]{sfx}"], [cr, cl])

def log_reference_series(rec: rr.RecordingStream, result: SimulationResult,
                          idx: np.ndarray) -> None:
    """The pose reference (shared by all plants) under ``/reference/series``."""
    if result.mode != "tracking" or not np.all(np.isfinite(result.x_ref_m)):
        return
    t = result.time_s[idx]
    for key, arr, label in (("x", result.x_ref_m, "x_ref [m]"), ("y", result.y_ref_m,
                                                                   "y_ref [m]"),
                            ("theta", result.theta_ref_rad, "θ_ref [rad]")):
        send_series(rec, f"/reference/series/{key}", t, arr[idx], [label], [REF_COLOR],
                    width=REF_SERIES_WIDTH)
