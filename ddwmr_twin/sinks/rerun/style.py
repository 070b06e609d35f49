"""What every recording shares: the timeline, entity paths, colours, sizes, decimation."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ddwmr_twin.sim.result import SimulationResult

__all__ = ["TIMELINE", "DEFAULT_LOG_RATE_HZ", "APPLICATION_ID", "PLANT_COLORS", "OTHER_COLORS",
           "REF_COLOR", "REF_BAND_COLOR", "GRID_COLOR", "GRID_SPACING_M", "EVENT_COLOR",
           "EVENT_MERGE_M", "EVENT_MARKER_HEIGHT_M", "SIDE_COLORS", "SIDE_COLORS_LIGHT",
           "ANALYTIC_OPACITY", "PATH_LIFT_M", "FLUSH_TIMEOUT_S", "plant_path", "plant_color",
           "side_colors", "decimation_indices", "scene_center"]


TIMELINE = "sim_time"
"""Name of the duration timeline every temporal entity is logged on (simulated time [s])."""
DEFAULT_LOG_RATE_HZ = 50.0
"""Default logging rate [Hz]."""
APPLICATION_ID = "ddwmr_twin"
"""Rerun application id of every recording."""
PLANT_COLORS: dict[str, tuple[int, int, int]] = {"mujoco": (31, 119, 180),
                                                  "analytic": (255, 127, 14)}
OTHER_COLORS = ((148, 103, 189), (140, 86, 75), (227, 119, 194))
REF_COLOR = (44, 160, 44)
REF_BAND_COLOR = (120, 200, 120)  # the reference path, drawn wider than the travelled path
GRID_COLOR = (215, 218, 222)
GRID_SPACING_M = 0.5
EVENT_COLOR = (214, 39, 40)
EVENT_MERGE_M = 0.05  # events this close to the previous marker share its label [m]
EVENT_MARKER_HEIGHT_M = 0.25  # 3D event markers float above the robot's spot [m]
SIDE_COLORS = ((214, 39, 40), (31, 119, 180))
SIDE_COLORS_LIGHT = ((255, 152, 150), (158, 202, 225))
ANALYTIC_OPACITY = 0.45
PATH_LIFT_M = 0.002  # paths are drawn this high above the floor (no z-fighting) [m]
FLUSH_TIMEOUT_S = 60.0


def plant_path(plant: str) -> str:
    """Entity path under which everything of one plant is logged (``/plants/<plant>``)."""
    return f"/plants/{plant}"

def plant_color(plant: str, k: int) -> tuple[int, int, int]:
    return PLANT_COLORS.get(plant, OTHER_COLORS[k % len(OTHER_COLORS)])

def side_colors(k: int) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
    """Colours of the right and left series of the k-th plant (dark, then light shades)."""
    return SIDE_COLORS if k == 0 else SIDE_COLORS_LIGHT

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

def scene_center(results: Sequence[SimulationResult]) -> tuple[np.ndarray, float]:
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
