"""Per-fault figures of a closed-loop run: the deviation each fault caused, its peak and the
recovery."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddwmr_twin.sim.result import SimulationResult

__all__ = ["fault_metrics", "ATTRIBUTION"]

_METRIC_KINDS = ("payload", "weak_motor", "slip_patch", "push", "encoder_dropout")


ATTRIBUTION = "deviation from the same run without its faults"
"""What the fault figures measure (``"attribution"`` in their JSON)."""


def fault_metrics(result: SimulationResult, *, baseline: SimulationResult | None = None,
                  band_m: float = 0.01) -> dict[str, Any]:
    """Per-fault figures of a closed-loop run, JSON-ready: only what the faults caused.

    ``baseline`` is the same run without its faults (same scenario, plant, parameters and
    sensor seed: :func:`ddwmr_twin.sim.metrics.fault_free_run`), identical to ``result`` up
    to the first fault. The figures are taken on the *deviation* of the faulted run from it,
    ‖(X, Y) − (X₀, Y₀)‖ and |θ − θ₀| (modulo whole turns): what the robot would have done
    anyway (a lag, an overshoot of its own) is not charged to the fault. Without a baseline
    the deviation is taken from the reference instead (the tracking error; only for
    results no baseline can be run for).

    For every fault event (kinds ``payload``, ``weak_motor``, ``slip_patch`` (a wheel entering
    the patch), ``push``, ``encoder_dropout``; not the ``*_end`` / ``*_exit`` markers), over
    the window from the event to the next fault event (or the end of the run):

    - ``error_at_event_m``: the tracking error ‖(X, Y) − (X_ref, Y_ref)‖ at the event [m];
    - ``peak_position_error_m`` and ``peak_time_s``: the largest position deviation the
      fault caused in the window, and when [m, s];
    - ``peak_heading_error_rad``: the largest heading deviation it caused [rad];
    - ``recovery_time_s``: time from the event until the deviation is back within
      ``band_m`` for good (to the window's end); 0 if it never left the band; ``None`` if it
      is outside the band at the window's end.

    Returns ``{"band_m": band_m, "attribution": ..., "events": [ {kind, time_s, description,
    ...}, ... ]}`` (an empty list in open loop or without faults).

    Raises:
        ValueError: ``baseline`` is not sampled on the same time grid.
    """
    attribution = ATTRIBUTION if baseline is not None else "tracking error (no fault-free run)"
    out: dict[str, Any] = {"band_m": float(band_m), "attribution": attribution, "events": []}
    if result.mode != "tracking":
        return out
    events = [e for e in result.events if e.kind in _METRIC_KINDS]
    t = result.time_s
    ep_ref = np.hypot(result.x_m - result.x_ref_m, result.y_m - result.y_ref_m)
    if baseline is not None:
        if baseline.time_s.shape != t.shape or not np.array_equal(baseline.time_s, t):
            raise ValueError("the fault-free baseline must be sampled on the run's time grid")
        ox, oy, oth = baseline.x_m, baseline.y_m, baseline.theta_rad
    else:
        ox, oy, oth = result.x_ref_m, result.y_ref_m, result.theta_ref_rad
    ep = np.hypot(result.x_m - ox, result.y_m - oy)
    et = np.abs(np.remainder(result.theta_rad - oth + math.pi, 2.0 * math.pi) - math.pi)
    for j, e in enumerate(events):
        t_end = events[j + 1].time_s if j + 1 < len(events) else math.inf
        sel = np.nonzero((t >= e.time_s - 1e-12) & (t < t_end - 1e-12))[0]
        if sel.size == 0:
            continue
        w_ep, w_t = ep[sel], t[sel]
        ipk = int(np.argmax(w_ep))
        outside = np.nonzero(w_ep > band_m)[0]
        if outside.size == 0:
            recovery: float | None = 0.0
        elif outside[-1] == sel.size - 1:
            recovery = None
        else:
            recovery = round(float(w_t[outside[-1] + 1] - e.time_s), 9)
        out["events"].append({
            "kind": e.kind, "time_s": float(e.time_s), "description": e.description,
            "error_at_event_m": float(ep_ref[sel[0]]),
            "peak_position_error_m": float(w_ep[ipk]), "peak_time_s": float(w_t[ipk]),
            "peak_heading_error_rad": float(et[sel].max()),
            "recovery_time_s": recovery,
        })
    return out
