"""What MuJoCo simulated, drawn as it was: every body's pose, the contact forces and the wheel
slip of a result's :class:`~ddwmr_twin.sim.result.PlantTrace` (``run(capture_rate_hz=…)``).

The 3D robot of a MuJoCo run is placed by the captured ``xpos`` / ``xquat`` of each body, so
its height, roll and pitch (the caster lifting at launch, the pitch under braking, a tip-over)
and its wheels' true angles are what the viewer shows. Each contact gets an arrow of its force
(normal load and friction) from the contact point (its label, on hover, the load); a wheel that
slips
gets an arrow of its slip velocity; and the chassis height, tilt, loads and slip become time
series. A run without a trace (the analytic plant, or MuJoCo without capture) is drawn from its
planar pose by :mod:`ddwmr_twin.sinks.rerun.world` instead, and its 3D view says so.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

from ddwmr_twin.sim.result import PlantTrace
from ddwmr_twin.sinks.rerun.series import send_series
from ddwmr_twin.sinks.rerun.style import (
    CONTACT_COLORS,
    FORCE_SCALE_M_PER_N,
    SLIP_COLOR,
    SLIP_MIN_M_S,
    SLIP_SCALE_S,
    TIMELINE,
    side_colors,
)

__all__ = ["trace_rows", "log_trace_poses", "log_contacts", "log_trace_series",
           "TRACE_SERIES"]

TRACE_SERIES = ("chassis_height", "chassis_tilt", "contact_load", "wheel_slip")
"""Series keys (under ``/plants/<plant>/series/``) drawn from a trace."""


def trace_rows(trace: PlantTrace, idx: np.ndarray, since: int = -1) -> np.ndarray:
    """Rows of ``trace`` to log with the samples ``idx``: those captured after sample
    ``since`` and up to the last of ``idx`` (all rows for a finished run, ``since = -1``)."""
    s = trace.sample_index
    if idx.size == 0:
        return np.zeros(0, dtype=int)
    return np.flatnonzero((s > since) & (s <= idx[-1]))


def log_trace_poses(rec: rr.RecordingStream, logger: Any, trace: PlantTrace,
                    rows: np.ndarray) -> None:
    """Body transforms of the loader's body entities straight from the captured ``xpos`` /
    ``xquat`` (one ``send_columns`` of ``Transform3D`` per body, matched by name)."""
    if rows.size == 0:
        return
    t = [rr.TimeColumn(TIMELINE, duration=trace.time_s[rows])]
    for j, name in enumerate(trace.body_names):
        q = trace.body_quat_wxyz[rows, j]
        rec.send_columns(logger.paths.body_path(name), indexes=t,
                         columns=rr.Transform3D.columns(
                             translation=trace.body_pos_m[rows, j],
                             quaternion=np.column_stack([q[:, 1], q[:, 2], q[:, 3], q[:, 0]])))


def log_contacts(rec: rr.RecordingStream, base: str, trace: PlantTrace, rows: np.ndarray,
                 *, static_style: bool = True) -> None:
    """Contact arrows under ``{base}/contacts``: ``force`` (one arrow per touching contact,
    from its point, :data:`FORCE_SCALE_M_PER_N`, the load as its label, shown on hover) and
    ``slip`` (one
    arrow per wheel slipping faster than :data:`SLIP_MIN_M_S`, :data:`SLIP_SCALE_S`)."""
    if static_style:
        rec.log(f"{base}/contacts/force", rr.Arrows3D.from_fields(radii=0.006,
                                                                  show_labels=False),
                static=True)   # the loads are labelled on hover and plotted (contact_load)
        rec.log(f"{base}/contacts/slip", rr.Arrows3D.from_fields(colors=[SLIP_COLOR],
                                                                 radii=0.008,
                                                                 show_labels=True),
                static=True)
    if rows.size == 0:
        return
    t = [rr.TimeColumn(TIMELINE, duration=trace.time_s[rows])]
    point = trace.contact_point_m[rows]
    touching = np.isfinite(point).all(axis=2)                       # (m, C)
    lengths = touching.sum(axis=1)
    names = trace.contact_names
    colors = np.array([CONTACT_COLORS.get(n, (90, 90, 90)) for n in names], np.uint8)
    load = trace.contact_normal_force_n[rows]
    labels = [f"{names[c]} {load[i, c]:.0f} N" for i, c in zip(*np.nonzero(touching),
                                                               strict=True)]
    rec.send_columns(f"{base}/contacts/force", indexes=t, columns=rr.Arrows3D.columns(
        origins=point[touching],
        vectors=FORCE_SCALE_M_PER_N * trace.contact_force_n[rows][touching],
        colors=np.broadcast_to(colors, (*touching.shape, 3))[touching],
        labels=labels).partition(lengths))
    slip = trace.wheel_slip_velocity_m_s[rows]                       # (m, 2, 3)
    speed = np.linalg.norm(slip, axis=2)
    shown = np.isfinite(speed) & (speed >= SLIP_MIN_M_S)
    wheels = names[:2]
    slabels = [f"{wheels[c]} slip {speed[i, c]:.2f} m/s" for i, c in zip(*np.nonzero(shown),
                                                                        strict=True)]
    rec.send_columns(f"{base}/contacts/slip", indexes=t, columns=rr.Arrows3D.columns(
        origins=point[:, :2][shown], vectors=SLIP_SCALE_S * slip[shown],
        labels=slabels).partition(shown.sum(axis=1)))


def log_trace_series(rec: rr.RecordingStream, base: str, trace: PlantTrace, rows: np.ndarray,
                     k: int, sfx: str) -> None:
    """The trace's time series under ``{base}/series``: chassis height [m], roll and pitch
    [rad], the load of each contact [N], each wheel's slip speed [m/s]."""
    if rows.size == 0:
        return
    t = trace.time_s[rows]
    multi = bool(sfx)            # beside other runs: this run's colour family throughout
    cr, cl = side_colors(k, base.rpartition("/")[2], multi=multi)
    c = trace.body(trace.chassis_name)
    send_series(rec, f"{base}/series/chassis_height", t, trace.body_pos_m[rows, c, 2],
                [f"chassis frame height z [m]{sfx}"], [(60, 60, 60)])
    roll, pitch, _ = trace.chassis_tilt()
    send_series(rec, f"{base}/series/chassis_tilt", t,
                np.column_stack([roll[rows], pitch[rows]]),
                [f"roll (right side down +) [rad]{sfx}", f"pitch (nose down +) [rad]{sfx}"],
                [(148, 103, 189), (140, 86, 75)])
    names = trace.contact_names
    own = {names[0]: cr, names[1]: cl} if multi and len(names) >= 2 else {}
    send_series(rec, f"{base}/series/contact_load", t, trace.contact_normal_force_n[rows],
                [f"{n} load [N]{sfx}" for n in names],
                [own.get(n, CONTACT_COLORS.get(n, (90, 90, 90))) for n in names])
    send_series(rec, f"{base}/series/wheel_slip", t, trace.wheel_slip_m_s[rows],
                [f"{n} slip [m/s]{sfx}" for n in names[:2]], [cr, cl])
