"""What every recording shares: the timeline, entity paths, colours, sizes, decimation."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ddwmr_twin.sim.result import SimulationResult, capture_indices

__all__ = ["TIMELINE", "DEFAULT_LOG_RATE_HZ", "APPLICATION_ID", "PLANT_COLORS", "OTHER_COLORS",
           "REF_COLOR", "REF_BAND_COLOR", "GRID_COLOR", "GRID_SPACING_M", "EVENT_COLOR",
           "EVENT_MERGE_M", "EVENT_MARKER_HEIGHT_M", "SIDE_COLORS", "SIDE_COLORS_LIGHT",
           "GHOST_RGBA", "PATH_LIFT_M", "FLUSH_TIMEOUT_S", "CONTACT_COLORS",
           "FORCE_SCALE_M_PER_N", "SLIP_COLOR", "SLIP_MIN_M_S", "SLIP_SCALE_S",
           "TRAIL_RADII_M", "TRAIL_RADIUS_M", "SERIES_WIDTH", "REF_SERIES_WIDTH",
           "RUN_COLORS", "REF_PIN_HEIGHT_M", "REF_RING_RADIUS_M", "plant_path", "plant_color",
           "side_colors", "lighter", "decimation_indices", "scene_center", "time_axis",
           "stacked_widths"]


TIMELINE = "sim_time"
"""Name of the duration timeline every temporal entity is logged on (simulated time [s])."""
DEFAULT_LOG_RATE_HZ = 50.0
"""Default logging rate [Hz]."""
APPLICATION_ID = "ddwmr_twin"
"""Rerun application id of every recording."""
PLANT_COLORS: dict[str, tuple[int, int, int]] = {"mujoco": (31, 119, 180),
                                                  "analytic": (255, 127, 14)}
OTHER_COLORS = ((148, 103, 189), (140, 86, 75), (227, 119, 194))
RUN_COLORS = ((31, 119, 180), (255, 127, 14), (148, 103, 189), (140, 86, 75),
              (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))
"""One colour per run beside others (a controller comparison): the tab10 palette without its
green (the reference's) and red (the right wheel's of a single run)."""
SERIES_WIDTH = 2.5
"""Width of a run's time-series lines [UI points]."""
REF_SERIES_WIDTH = 1.0
"""Width of the reference's lines [UI points]: thin and drawn over the run's wider ones, so a
robot that tracks well still shows as a coloured edge around the reference."""
REF_PIN_HEIGHT_M = 0.32
"""Height of the reference's marker in 3D [m]: above the chassis (its top at 0.14 m), on a
thin pin down to the floor, so a robot exactly on its reference does not hide it."""
REF_RING_RADIUS_M = 0.06
"""Radius of the ring that marks the reference in the top view [m], around the robot's
0.035 m dot: both stay visible when they coincide."""
REF_COLOR = (44, 160, 44)
REF_BAND_COLOR = (120, 200, 120)  # the reference path, drawn wider than the travelled path
GRID_COLOR = (215, 218, 222)
GRID_SPACING_M = 0.5
EVENT_COLOR = (214, 39, 40)
EVENT_MERGE_M = 0.05  # events this close to the previous marker share its label [m]
EVENT_MARKER_HEIGHT_M = 0.25  # 3D event markers float above the robot's spot [m]
SIDE_COLORS = ((214, 39, 40), (31, 119, 180))
SIDE_COLORS_LIGHT = ((255, 152, 150), (158, 202, 225))
GHOST_RGBA = (1.0, 0.50, 0.05, 0.35)
"""Colour of the analytic robot beside the twin (``--compare``): one translucent orange for
every part, so where the two overlap the twin shows through and where they part the ghost
stands out."""
TRAIL_RADII_M: dict[str, tuple[float, float]] = {"mujoco": (0.009, 0.011),
                                                 "analytic": (0.0035, 0.004)}
"""(3D, top view) radii of each plant's travelled path beside the other (``--compare``) [m]:
the twin's is wide and drawn first, the analytic one narrow and on top, so both stay visible
where they coincide. A single run's path is :data:`TRAIL_RADIUS_M` wide."""
TRAIL_RADIUS_M = (0.005, 0.006)
"""(3D, top view) radius of the travelled path of a single run [m], inside the reference's
wider band."""
CONTACT_COLORS: dict[str, tuple[int, int, int]] = {"right_wheel": (214, 39, 40),
                                                   "left_wheel": (31, 119, 180),
                                                   "caster": (70, 70, 70)}
FORCE_SCALE_M_PER_N = 0.008
"""Length of a contact-force arrow per newton [m/N]: a wheel's static load (≈ 64 N) draws
51 cm, well out of the top of the 13.5 cm wheel; the caster's (≈ 29 N) 24 cm, 10 cm out of
the top of the chassis (13.75 cm high above the caster's contact), so a change of a few
newtons shows."""
SLIP_COLOR = (204, 85, 0)
SLIP_MIN_M_S = 0.01
"""Wheel slip below which no slip arrow is drawn [m/s] (it would be under 5 mm long)."""
SLIP_SCALE_S = 0.5
"""Length of a slip arrow per m/s of slip [m per m/s]."""
PATH_LIFT_M = 0.002  # paths are drawn this high above the floor (no z-fighting) [m]
FLUSH_TIMEOUT_S = 60.0


def plant_path(plant: str) -> str:
    """Entity path under which everything of one plant is logged (``/plants/<plant>``)."""
    return f"/plants/{plant}"

def plant_color(plant: str, k: int) -> tuple[int, int, int]:
    """The colour of the k-th run: the twin blue, the analytic model orange, any other run
    (a controller of a comparison, a replayed parameter set) the k-th of :data:`RUN_COLORS`."""
    return PLANT_COLORS.get(plant, RUN_COLORS[k % len(RUN_COLORS)])


def lighter(color: tuple[int, int, int], share: float = 0.5) -> tuple[int, int, int]:
    """``color`` mixed with ``share`` of white."""
    return tuple(round(c + (255 - c) * share) for c in color)  # type: ignore[return-value]


def side_colors(k: int, plant: str | None = None, *, multi: bool = False
                ) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
    """Colours of the right and left series of the k-th run: alone, red and blue
    (:data:`SIDE_COLORS`); beside other runs, the run's own colour for the right side and a
    lighter shade of it for the left, so every run keeps one colour family."""
    if not multi:
        return SIDE_COLORS
    c = plant_color(plant or "", k)
    return c, lighter(c, 0.55)


def stacked_widths(names: Sequence[str], *, base: float = SERIES_WIDTH,
                   step: float = 1.25) -> dict[str, float]:
    """Line widths [UI points] for runs whose lines may coincide: the viewer draws a plot's
    series in the order of their entity paths, so the run drawn first (the name first in
    sorted order) is the widest and each later one ``step`` narrower, down to ``base``:
    where they coincide every one still shows as an edge around the next."""
    order = sorted(set(names))
    return {n: base + step * (len(order) - 1 - i) for i, n in enumerate(order)}


def time_axis(duration_s: float) -> object:
    """The x axis of a time-series view over a run of ``duration_s`` [s]: a little margin on
    both sides, so the last tick label (``+30s``) is not cut at the edge."""
    import rerun.blueprint as rrb

    pad = 0.05 * max(float(duration_s), 1e-3)
    return rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seconds=-0.5 * pad),
        end=rrb.TimeRangeBoundary.absolute(seconds=float(duration_s) + pad)))

def decimation_indices(n_samples: int, control_rate_hz: float, log_rate_hz: float) -> np.ndarray:
    """Indices of the samples to log: every ``stride``-th sample plus the last one
    (:func:`ddwmr_twin.sim.result.capture_indices`, the decimation the simulation's capture
    uses, so a trace captured at the logging rate lands on the logged samples).

    Raises:
        ValueError: ``log_rate_hz`` is not a finite number > 0, or no samples.
    """
    try:
        return capture_indices(n_samples, control_rate_hz, log_rate_hz)
    except ValueError as exc:
        raise ValueError(str(exc).replace("the rate", "log_rate_hz")) from None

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
