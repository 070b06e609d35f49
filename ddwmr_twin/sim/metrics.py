"""The paper's RRMSE (eq. 25) and the figures practitioners expect, from a SimulationResult.

Normalisation of eq. (25): RRMSE = 100 · RMS(y_ref − y) / RMS(y_ref), over all samples of the
run, on the raw signals (not mean-removed): X and Y in the world frame [m], θ the unwrapped
heading [rad] with θ_ref = atan2(Ẏ_ref, Ẋ_ref) unwrapped and shifted by whole turns to start
within π of the robot's initial heading. The heading error is taken modulo whole turns,
wrap(θ − θ_ref) ∈ [−π, π): a robot that turned the other way round to face the same direction
has no heading error (for the paper's runs this equals the plain unwrapped difference).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddwmr_twin.sim.faults.metrics import fault_metrics
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario

__all__ = ["rrmse_percent", "wrap_angle", "tracking_metrics", "step_response", "agreement",
           "metrics", "scenario_metrics"]


def rrmse_percent(reference: np.ndarray, actual: np.ndarray, *,
                  angular: bool = False) -> float:
    """Eq. (25): 100 · sqrt(mean((ref − act)²)) / sqrt(mean(ref²)) [%].

    With ``angular`` the difference is wrapped to [−π, π) (see the module docstring).
    """
    ref = np.asarray(reference, dtype=float)
    act = np.asarray(actual, dtype=float)
    den = math.sqrt(float(np.mean(ref**2)))
    if den == 0.0:
        return math.nan
    diff = wrap_angle(act - ref) if angular else act - ref
    return 100.0 * math.sqrt(float(np.mean(diff**2))) / den


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [−π, π) [rad]."""
    return (np.asarray(a, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi


def _rms(x: np.ndarray) -> float:
    return math.sqrt(float(np.mean(np.asarray(x) ** 2))) if np.size(x) else math.nan


def _nan_to_none(v: float) -> float | None:
    return None if not math.isfinite(v) else float(v)


def tracking_metrics(result: SimulationResult, *, settling_time_s: float = 5.0,
                     settle_band_m: float = 0.01) -> dict[str, Any]:
    """Tracking figures of a closed-loop run.

    Args:
        result: the run.
        settling_time_s: start of the steady-state window [s].
        settle_band_m: band of the settling time on the position error [m].

    Returns a dictionary with ``rrmse_percent`` {x, y, theta}, ``rmse`` {x_m, y_m,
    position_m, theta_rad}, ``steady_rmse`` {position_m, theta_rad, window_start_s},
    ``steady_max`` {position_m, theta_rad}, ``settling_time_s`` (time after which the position
    error stays within the band; ``None`` if it never does) and ``final_error``
    {position_m, theta_rad}.
    """
    t = result.time_s
    ex = result.x_m - result.x_ref_m
    ey = result.y_m - result.y_ref_m
    et = wrap_angle(result.theta_rad - result.theta_ref_rad)
    ep = np.hypot(ex, ey)
    ss = t >= settling_time_s
    outside = np.nonzero(ep > settle_band_m)[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == t.size - 1:
        settle = math.nan
    else:
        settle = float(t[outside[-1] + 1])
    return {
        "rrmse_percent": {"x": rrmse_percent(result.x_ref_m, result.x_m),
                          "y": rrmse_percent(result.y_ref_m, result.y_m),
                          "theta": rrmse_percent(result.theta_ref_rad, result.theta_rad,
                                                 angular=True)},
        "rmse": {"x_m": _rms(ex), "y_m": _rms(ey), "position_m": _rms(ep),
                 "theta_rad": _rms(et)},
        "steady_rmse": {"position_m": _nan_to_none(_rms(ep[ss])),
                        "theta_rad": _nan_to_none(_rms(et[ss])),
                        "window_start_s": float(settling_time_s)},
        "steady_max": {"position_m": _nan_to_none(float(ep[ss].max()) if ss.any() else math.nan),
                       "theta_rad": _nan_to_none(float(np.abs(et[ss]).max())
                                                 if ss.any() else math.nan)},
        "settling_time_s": _nan_to_none(settle),
        "final_error": {"position_m": float(ep[-1]), "theta_rad": float(et[-1])},
    }


def step_response(result: SimulationResult) -> dict[str, float]:
    """Open-loop step figures per volt of the first segment's largest voltage.

    ``v_peak``/``omega_peak``: the extreme (largest magnitude, signed) ν [m/s/V] and
    ω [rad/s/V]; ``v_final``/``omega_final``: the values at the end of the run.
    """
    u = result.voltage_v[0]
    amp = float(u[np.argmax(np.abs(u))])
    if amp == 0.0:
        amp = 1.0
    v, w = result.nu_m_s, result.omega_rad_s
    return {"v_peak": float(v[np.argmax(np.abs(v))]) / amp, "v_final": float(v[-1]) / amp,
            "omega_peak": float(w[np.argmax(np.abs(w))]) / amp,
            "omega_final": float(w[-1]) / amp, "step_voltage_v": amp}


def agreement(a: SimulationResult, b: SimulationResult) -> dict[str, float]:
    """Pose difference between two runs on the same time grid (e.g. twin vs analytic)."""
    if a.time_s.shape != b.time_s.shape or not np.allclose(a.time_s, b.time_s):
        raise ValueError("agreement needs two runs sampled on the same time grid")
    dp = np.hypot(a.x_m - b.x_m, a.y_m - b.y_m)
    dth = a.theta_rad - b.theta_rad
    return {"position_rms_m": _rms(dp), "position_max_m": float(dp.max()),
            "theta_rms_rad": _rms(dth), "theta_max_rad": float(np.abs(dth).max()),
            "nu_rms_m_s": _rms(a.nu_m_s - b.nu_m_s),
            "omega_rms_rad_s": _rms(a.omega_rad_s - b.omega_rad_s)}


def metrics(result: SimulationResult, *, settling_time_s: float = 5.0,
            settle_band_m: float = 0.01) -> dict[str, Any]:
    """All metrics of one run, JSON-ready (keys documented in README)."""
    # The voltage of sample k is held over [t_k, t_k+1); the current changes within the
    # period: trapezoid on the current, u_k · (i_k + i_k+1)/2 · Δt, per side.
    dt = np.diff(result.time_s)
    i_mid = 0.5 * (result.current_a[:-1] + result.current_a[1:])
    energy = float(np.sum((result.voltage_v[:-1] * i_mid).sum(axis=1) * dt))
    out: dict[str, Any] = {
        "scenario": result.scenario,
        "plant": result.plant,
        "mode": result.mode,
    }
    if result.mode == "tracking":
        out["controller"] = (result.info.get("controller") or {}).get("type")
        out.update(tracking_metrics(result, settling_time_s=settling_time_s,
                                    settle_band_m=settle_band_m))
    else:
        out["step_response"] = step_response(result)
    out.update({
        "max_abs_voltage_v": float(np.abs(result.voltage_v).max()),
        "max_abs_current_a": float(np.abs(result.current_a).max()),
        "electrical_energy_j": energy,
        "physics_timestep_s": _nan_to_none(result.physics_timestep_s),
        "control_rate_hz": float(result.control_rate_hz),
        "sim_time_s": float(result.time_s[-1]),
        "wall_time_s": float(result.wall_time_s),
    })
    return out


def scenario_metrics(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """All metrics of ``result`` with the scenario's metric settings (JSON-ready), and the
    per-fault figures when faults took place."""
    m = metrics(result, settling_time_s=scenario.metrics.settling_time_s,
                settle_band_m=scenario.metrics.settle_band_m)
    if result.events:
        m["faults"] = fault_metrics(result, band_m=scenario.metrics.settle_band_m)
    return m
