"""The agreement of a ``--compare`` recording: the twin against the analytic model over time,
and the figures of :func:`ddwmr_twin.sim.metrics.agreement` as the first thing on screen."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import rerun as rr

from ddwmr_twin.io.format import format_si
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sinks.rerun.series import send_series
from ddwmr_twin.sinks.rerun.style import PLANT_COLORS

__all__ = ["COMPARE_ROOT", "pair", "differences", "log_agreement_series", "agreement_markdown"]

COMPARE_ROOT = "/compare"
"""Entity path of the twin-vs-analytic series and document."""


def pair(results: Sequence[SimulationResult]) -> tuple[SimulationResult, SimulationResult] | None:
    """(twin, analytic) if ``results`` hold both plants, else ``None``."""
    by = {r.plant: r for r in results}
    if "mujoco" in by and "analytic" in by:
        return by["mujoco"], by["analytic"]
    return None


def differences(twin: SimulationResult, analytic: SimulationResult) -> dict[str, np.ndarray]:
    """Twin minus analytic at every sample: ``dx``, ``dy`` [m], ``distance`` = |Δp| [m] (the
    quantity whose RMS and max are ``agreement.position_*``) and ``dtheta`` [rad]."""
    if twin.time_s.shape != analytic.time_s.shape:
        raise ValueError("the two runs must share one time grid")
    dx = twin.x_m - analytic.x_m
    dy = twin.y_m - analytic.y_m
    return {"dx": dx, "dy": dy, "distance": np.hypot(dx, dy),
            "dtheta": twin.theta_rad - analytic.theta_rad}


def log_agreement_series(rec: rr.RecordingStream, twin: SimulationResult,
                         analytic: SimulationResult, idx: np.ndarray) -> None:
    """``/compare/series/position_difference`` (|Δp|, Δx, Δy [m]) and
    ``/compare/series/heading_difference`` (Δθ [rad]) at the samples ``idx``."""
    d = differences(twin, analytic)
    t = twin.time_s[idx]
    c = PLANT_COLORS["mujoco"]
    send_series(rec, f"{COMPARE_ROOT}/series/position_difference", t,
                np.column_stack([d["distance"], d["dx"], d["dy"]])[idx],
                ["|p_twin − p_analytic| [m]", "x_twin − x_analytic [m]",
                 "y_twin − y_analytic [m]"], [(30, 30, 30), (214, 39, 40), c])
    send_series(rec, f"{COMPARE_ROOT}/series/heading_difference", t, d["dtheta"][idx],
                ["θ_twin − θ_analytic [rad]"], [(148, 103, 189)])


def agreement_markdown(agreement: dict[str, Any] | None) -> str:
    """The agreement figures as a short markdown table (the first lines of the metrics)."""
    if not agreement:
        return ""
    a = agreement

    def f(key: str, unit: str) -> str:
        return format_si(a.get(key), unit)

    return "\n".join([
        "## Twin vs analytic model", "",
        "| | RMS | max |", "|---|---|---|",
        f"| position difference | {f('position_rms_m', 'm')} | {f('position_max_m', 'm')} |",
        f"| heading difference | {f('theta_rms_rad', 'rad')} | {f('theta_max_rad', 'rad')} |",
        f"| ν difference | {f('nu_rms_m_s', 'm/s')} | |",
        f"| ω difference | {f('omega_rms_rad_s', 'rad/s')} | |", "",
        "Over time: the *Twin vs analytic* plots. In 3D the analytic robot is the orange "
        "ghost; in both views its path is the thin orange line on the twin's wide blue one.",
        ""])
