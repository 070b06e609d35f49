"""Honest misfit: when the fitted model's residual is far above what the sensors explain.

Per run and logged signal, the **noise floor** is estimated from the log alone: the robust
scale of the second differences of its distinct values (a reading a sensor holds between its
updates counts once), σ_n = 1.4826 · median |Δ²y| / √6 (for white noise of σ, Δ²y has
variance 6σ²; the median ignores the few samples where the signal itself turns fast, such as
a voltage step). The fit's residual r = model − log is then compared with it:
a **misfit** is a residual RMS above :data:`RATIO` times the noise floor *and* above
:data:`MIN_PERCENT_OF_PEAK` % of the signal's peak (a noiseless log has no floor, and a
residual of a thousandth of the peak is not worth a warning). The warning names the signal,
the run, the ratio, and the time where the residual, smoothed over :data:`SMOOTH_S`, is
largest — where to look for what the model lacks (backlash at a reversal, torque ripple, a
second time constant, wheel slip).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ddwmr_twin.io.robot_log import RobotLog

__all__ = ["misfit_warnings", "noise_floor", "RATIO", "MIN_PERCENT_OF_PEAK", "SMOOTH_S"]

RATIO = 4.0
"""A residual RMS this many times the noise floor is a misfit."""
MIN_PERCENT_OF_PEAK = 1.0
"""... if it is also at least this percentage of the signal's peak."""
SMOOTH_S = 0.05
"""Window of the moving average that locates the worst misfit [s]."""


def noise_floor(y: np.ndarray) -> float:
    """The signal's noise level from its second differences (module docstring), over its
    distinct values (a reading held between updates counts once)."""
    fresh = np.ones(y.size, bool)
    fresh[1:] = y[1:] != y[:-1]
    y = y[fresh]
    if y.size < 5:
        return 0.0
    d2 = np.diff(y, 2)
    return float(1.4826 * np.median(np.abs(d2)) / np.sqrt(6.0))


def misfit_warnings(logs: Sequence[RobotLog], preds: Sequence[dict[str, np.ndarray]],
                    names: Sequence[str]) -> list[dict[str, Any]]:
    """The misfit warnings of a fit (JSON-ready dicts with ``message``), worst first."""
    from ddwmr_twin.calibration.model import measured_signals  # the logged signals

    out = []
    for log, pred in zip(logs, preds, strict=True):
        meas = measured_signals(log)
        for s in names:
            if not s.startswith(("wheel_speed", "current")):
                continue               # the pose is dead reckoning: its residual is geometry
            y = meas[s]
            r = pred[s] - y
            rms = float(np.sqrt(np.mean(r**2)))
            floor = noise_floor(y)
            peak = float(np.max(np.abs(y)))
            if peak <= 0.0:
                continue
            if rms > RATIO * floor and rms > MIN_PERCENT_OF_PEAK / 100.0 * peak:
                w = max(1, round(SMOOTH_S / log.sample_interval_s))
                smooth = np.convolve(r, np.ones(w) / w, mode="same")
                k = int(np.argmax(np.abs(smooth)))
                t = float(log.time_s[k] - log.time_s[0])
                ratio = rms / floor if floor > 0.0 else float("inf")
                run = log.source or "the log"
                out.append({
                    "kind": "misfit", "run": run, "signal": s, "residual_rms": rms,
                    "noise_floor": floor, "ratio": ratio,
                    "percent_of_peak": 100.0 * rms / peak, "worst_time_s": t,
                    "message": (f"misfit: {s} of {run}: residual RMS {rms:.3g} is "
                                f"{ratio:.1f}× its noise floor ({100 * rms / peak:.1f} % of "
                                f"peak), worst at t = {t:.2f} s: the model lacks something "
                                "there (backlash, torque ripple, slip, a second time "
                                "constant?)")})
    out.sort(key=lambda w: -w["ratio"])
    return out
