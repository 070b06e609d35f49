"""Per-fault figures of a closed-loop run: the peak error after each fault and its recovery."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddwmr_twin.sim.result import SimulationResult

__all__ = ["fault_metrics"]

_METRIC_KINDS = ("payload", "weak_motor", "slip_patch", "push", "encoder_dropout")


def fault_metrics(result: SimulationResult, *, band_m: float = 0.01) -> dict[str, Any]:
    """Per-fault figures of a closed-loop run, JSON-ready.

    For every fault event (kinds ``payload``, ``weak_motor``, ``slip_patch`` (a wheel entering
    the patch), ``push``, ``encoder_dropout``; not the ``*_end`` / ``*_exit`` markers), over
    the window from the event to the next fault event (or the end of the run):

    - ``error_at_event_m``: position error ‖(X, Y) − (X_ref, Y_ref)‖ at the event [m];
    - ``peak_position_error_m`` and ``peak_time_s``: its maximum in the window [m, s];
    - ``peak_heading_error_rad``: the largest |θ − θ_ref| (modulo whole turns) [rad];
    - ``recovery_time_s``: time from the event until the position error is back within
      ``band_m`` for good (to the window's end); 0 if it never left the band; ``None`` if it
      is outside the band at the window's end.

    Returns ``{"band_m": band_m, "events": [ {kind, time_s, description, ...}, ... ]}``
    (an empty list in open loop or without faults).
    """
    out: dict[str, Any] = {"band_m": float(band_m), "events": []}
    if result.mode != "tracking":
        return out
    events = [e for e in result.events if e.kind in _METRIC_KINDS]
    t = result.time_s
    ep = np.hypot(result.x_m - result.x_ref_m, result.y_m - result.y_ref_m)
    et = np.abs(np.remainder(result.theta_rad - result.theta_ref_rad + math.pi,
                             2.0 * math.pi) - math.pi)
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
            "error_at_event_m": float(w_ep[0]),
            "peak_position_error_m": float(w_ep[ipk]), "peak_time_s": float(w_t[ipk]),
            "peak_heading_error_rad": float(et[sel].max()),
            "recovery_time_s": recovery,
        })
    return out
