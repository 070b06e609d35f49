"""The paper's RRMSE (eq. 25) and the figures practitioners expect, from a SimulationResult.

Normalisation of eq. (25): RRMSE = 100 · RMS(y_ref − y) / RMS(y_ref), over all samples of the
run, on the raw signals (not mean-removed): X and Y in the world frame [m], θ the unwrapped
heading [rad] with θ_ref = atan2(Ẏ_ref, Ẋ_ref) unwrapped. The heading error is taken modulo
whole turns, wrap(θ − θ_ref) ∈ [−π, π): a robot that turned the other way round to face the
same direction has no heading error (for the paper's runs this equals the plain unwrapped
difference).

**Driving backwards on purpose.** Where the controller commands a negative forward speed
(ν_ref < 0; a controller that reports no ν_ref: the robot's own ν), and from then on until it
commands a positive one again (a robot at rest keeps the direction it last travelled in), the
robot's axis, not its nose, is what must follow the path: the heading error there is taken
modulo π, wrap(θ − θ_ref) brought into [−π/2, π/2). A forward-only controller (the paper's
default) never commands ν < 0, so its figures are the plain ones.

**Whether the robot tracked** (``tracking``): over the whole run, not only at its end. The
position error after ``settling_time_s`` must stay within ``max_tracking_error_m`` at all
times (default: 10 % of the size of the path, the diagonal of the box the reference covers
over the run, and never less than ``max_final_error_m``: an error that large puts the robot
on another part of the path, whatever happens later), and the final error within
``max_final_error_m``. ``verdict`` keeps both figures, their limits and the time of the worst.

**Which 2π branch.** The RMS of θ_ref (the denominator) depends on the branch θ_ref is
written in, so it is fixed first: the robot's initial heading θ0 is normalised to [−π, π)
and θ_ref is shifted by whole turns to start within π of that normalised θ0. A start written
θ0 = 0 or θ0 = 2π gives the same figure. θ RRMSE remains a ratio to how far θ_ref strays from
0 on the way (a path that winds up to 9 rad gets a small figure for the same error); the
heading RMSE [rad] is the comparable figure and comes first wherever heading error is
reported.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddwmr_twin.sim.diagnostics import run_warnings
from ddwmr_twin.sim.faults.metrics import fault_metrics
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario

__all__ = ["rrmse_percent", "wrap_angle", "tracking_metrics", "step_response", "agreement",
           "metrics", "scenario_metrics", "fault_free_run", "reversed_travel", "heading_error",
           "path_size_m", "default_max_tracking_error_m", "TRACKING_ERROR_PATH_FRACTION"]

TRACKING_ERROR_PATH_FRACTION = 0.1
"""Default ``metrics.max_tracking_error_m`` as a share of the path's size (module docstring)."""

_REST_SPEED_M_S = 1e-3
"""A commanded speed slower than this [m/s] does not set the direction of travel."""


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


def reversed_travel(result: SimulationResult) -> np.ndarray:
    """Where the robot travels backwards on purpose, shape (N,) bool: the sign of the
    commanded forward speed ν_ref (the measured ν where the controller reports none), held
    while it is below 1 mm/s in magnitude (forward before anything was commanded)."""
    v = np.where(np.isfinite(result.nu_ref_m_s), result.nu_ref_m_s, result.nu_m_s)
    sign = np.where(np.abs(v) >= _REST_SPEED_M_S, np.sign(v), 0.0)
    if not (sign < 0.0).any():
        return np.zeros(v.shape, dtype=bool)
    idx = np.where(sign != 0.0, np.arange(v.size), -1)
    last = np.maximum.accumulate(idx)
    held = np.where(last >= 0, sign[np.maximum(last, 0)], 1.0)
    return held < 0.0


def _heading_error(theta: np.ndarray, theta_ref: np.ndarray,
                   backwards: np.ndarray) -> np.ndarray:
    """wrap(θ − θ_ref) [rad], modulo π where ``backwards`` (module docstring)."""
    et = wrap_angle(theta - theta_ref)
    if backwards.any():
        half = (et + 0.5 * math.pi) % math.pi - 0.5 * math.pi
        et = np.where(backwards, half, et)
    return et


def heading_error(result: SimulationResult) -> np.ndarray:
    """The heading error of every sample, wrap(θ − θ_ref) [rad], modulo π where the robot
    drives backwards on purpose (:func:`reversed_travel`), shape (N,)."""
    return _heading_error(result.theta_rad, result.theta_ref_rad, reversed_travel(result))


def path_size_m(result: SimulationResult) -> float:
    """The size of the run's path: the diagonal of the box its reference X, Y covers [m]."""
    x, y = result.x_ref_m, result.y_ref_m
    if not (np.isfinite(x).all() and np.isfinite(y).all()) or x.size == 0:
        return math.nan
    return float(math.hypot(float(np.ptp(x)), float(np.ptp(y))))


def default_max_tracking_error_m(result: SimulationResult, max_final_error_m: float) -> float:
    """The default ``metrics.max_tracking_error_m`` of ``result`` [m]:
    :data:`TRACKING_ERROR_PATH_FRACTION` of :func:`path_size_m`, at least
    ``max_final_error_m``."""
    size = path_size_m(result)
    frac = TRACKING_ERROR_PATH_FRACTION * size if math.isfinite(size) else 0.0
    return float(max(max_final_error_m, frac))


def tracking_metrics(result: SimulationResult, *, settling_time_s: float = 5.0,
                     settle_band_m: float = 0.01, max_final_error_m: float = 0.1,
                     max_tracking_error_m: float | None = None) -> dict[str, Any]:
    """Tracking figures of a closed-loop run.

    Args:
        result: the run.
        settling_time_s: start of the steady-state window [s].
        settle_band_m: band of the settling time on the position error [m].
        max_final_error_m: the largest final position error of a run that tracked [m].
        max_tracking_error_m: the largest position error after ``settling_time_s`` of a run
            that tracked [m]; ``None``: :func:`default_max_tracking_error_m`.

    Returns a dictionary with ``tracking`` (the run tracked its reference: its position
    error after ``settling_time_s`` never exceeded ``max_tracking_error_m`` and its final
    error is at most ``max_final_error_m``; the studies' "stable" uses the same test),
    ``max_final_error_m``, ``max_tracking_error_m`` (the limits in use), ``verdict``
    {tracking, failed (which limits were exceeded), max_tracking_error_m (the figure),
    max_tracking_error_time_s, max_tracking_error_limit_m, limit_source, final_error_m,
    final_error_limit_m, window_start_s, path_size_m}, ``rmse`` {theta_rad, x_m, y_m,
    position_m}, ``rrmse_percent`` {x, y, theta}, ``steady_rmse`` {theta_rad, position_m,
    window_start_s}, ``steady_max`` {theta_rad, position_m}, ``settling_time_s`` (time after
    which the position error stays within the band; ``None`` if it never does) and
    ``final_error`` {theta_rad, position_m}. Heading errors are modulo π where the robot
    drives backwards on purpose (:func:`reversed_travel`).
    """
    t = result.time_s
    # the 2π branch of θ_ref for the RRMSE: within π of θ0 normalised to [−π, π)
    turn = 2.0 * math.pi
    th0 = float(result.theta_rad[0])
    th0n = float(wrap_angle(th0))
    theta = result.theta_rad - (th0 - th0n)
    theta_ref = result.theta_ref_rad - turn * round((result.theta_ref_rad[0] - th0n) / turn)
    ex = result.x_m - result.x_ref_m
    ey = result.y_m - result.y_ref_m
    backwards = reversed_travel(result)
    et = _heading_error(result.theta_rad, result.theta_ref_rad, backwards)
    ep = np.hypot(ex, ey)
    ss = t >= settling_time_s
    outside = np.nonzero(ep > settle_band_m)[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == t.size - 1:
        settle = math.nan
    else:
        settle = float(t[outside[-1] + 1])
    rr = {"x": rrmse_percent(result.x_ref_m, result.x_m),
          "y": rrmse_percent(result.y_ref_m, result.y_m),
          "theta": _theta_rrmse(theta_ref, theta, backwards)}
    final = float(ep[-1])
    if max_tracking_error_m is None:
        limit = default_max_tracking_error_m(result, max_final_error_m)
        source = (f"default: {100 * TRACKING_ERROR_PATH_FRACTION:g} % of the path's size "
                  f"{path_size_m(result):.4g} m, at least max_final_error_m")
    else:
        limit = float(max_tracking_error_m)
        source = "metrics.max_tracking_error_m"
    if ss.any():
        k_worst = int(np.argmax(np.where(ss, ep, -np.inf)))
        worst, t_worst = float(ep[k_worst]), float(t[k_worst])
    else:
        worst, t_worst = math.nan, math.nan
    failed = []
    if not (math.isfinite(final) and final <= max_final_error_m):
        failed.append("final_error")
    if (math.isfinite(worst) and worst > limit) or not np.isfinite(ep).all():
        failed.append("max_tracking_error")
    tracking = not failed
    return {
        "tracking": tracking,
        "max_final_error_m": float(max_final_error_m),
        "max_tracking_error_m": limit,
        "verdict": {"tracking": tracking, "failed": failed,
                    "max_tracking_error_m": _nan_to_none(worst),
                    "max_tracking_error_time_s": _nan_to_none(t_worst),
                    "max_tracking_error_limit_m": limit, "limit_source": source,
                    "final_error_m": final, "final_error_limit_m": float(max_final_error_m),
                    "window_start_s": float(settling_time_s),
                    "path_size_m": _nan_to_none(path_size_m(result))},
        "rmse": {"theta_rad": _rms(et), "x_m": _rms(ex), "y_m": _rms(ey),
                 "position_m": _rms(ep)},
        "rrmse_percent": rr,
        "steady_rmse": {"theta_rad": _nan_to_none(_rms(et[ss])),
                        "position_m": _nan_to_none(_rms(ep[ss])),
                        "window_start_s": float(settling_time_s)},
        "steady_max": {"theta_rad": _nan_to_none(float(np.abs(et[ss]).max())
                                                 if ss.any() else math.nan),
                       "position_m": _nan_to_none(float(ep[ss].max()) if ss.any() else math.nan)},
        "settling_time_s": _nan_to_none(settle),
        "final_error": {"theta_rad": float(et[-1]), "position_m": final},
    }


def _theta_rrmse(theta_ref: np.ndarray, theta: np.ndarray, backwards: np.ndarray) -> float:
    """Eq. (25) on the heading, its error modulo π where ``backwards``."""
    if not backwards.any():
        return rrmse_percent(theta_ref, theta, angular=True)
    den = math.sqrt(float(np.mean(np.asarray(theta_ref, float) ** 2)))
    if den == 0.0:
        return math.nan
    diff = _heading_error(theta, theta_ref, backwards)
    return 100.0 * math.sqrt(float(np.mean(diff**2))) / den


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
            settle_band_m: float = 0.01, max_final_error_m: float = 0.1,
            max_tracking_error_m: float | None = None) -> dict[str, Any]:
    """All metrics of one run, JSON-ready (keys documented in README).

    ``max_wheel_slip_m_s`` is the largest sliding speed of a drive wheel's contact point
    over the run (``result.wheel_slip_m_s``, MuJoCo twin) [m/s]; ``None`` for a plant
    without contacts (the analytic one).
    """
    # The voltage of sample k is held over [t_k, t_k+1); the current changes within the
    # period: trapezoid on the current, u_k · (i_k + i_k+1)/2 · Δt, per side.
    dt = np.diff(result.time_s)
    i_mid = 0.5 * (result.current_a[:-1] + result.current_a[1:])
    energy = float(np.sum((result.voltage_v[:-1] * i_mid).sum(axis=1) * dt))
    out: dict[str, Any] = {
        "scenario": result.scenario,
        "plant": result.plant,
        "actuator": result.info.get("actuator"),
        "mode": result.mode,
    }
    if result.mode == "tracking":
        out["controller"] = (result.info.get("controller") or {}).get("type")
        out.update(tracking_metrics(result, settling_time_s=settling_time_s,
                                    settle_band_m=settle_band_m,
                                    max_final_error_m=max_final_error_m,
                                    max_tracking_error_m=max_tracking_error_m))
    else:
        out["step_response"] = step_response(result)
    out.update({
        "max_abs_voltage_v": float(np.abs(result.voltage_v).max()),
        "max_abs_current_a": float(np.abs(result.current_a).max()),
        "electrical_energy_j": energy,
        "max_wheel_slip_m_s": _nan_to_none(float(np.max(result.wheel_slip_m_s))
                                           if np.isfinite(result.wheel_slip_m_s).all()
                                           else math.nan),
        "physics_timestep_s": _nan_to_none(result.physics_timestep_s),
        "control_rate_hz": float(result.control_rate_hz),
        "sim_time_s": float(result.time_s[-1]),
        "wall_time_s": float(result.wall_time_s),
    })
    return out


def fault_free_run(scenario: Scenario, result: SimulationResult) -> SimulationResult:
    """The run ``result`` again without the scenario's faults: same plant, parameters, design
    model, duration and sensor seed (the baseline of
    :func:`~ddwmr_twin.sim.faults.metrics.fault_metrics`)."""
    from ddwmr_twin.sim.loop import run  # lazy: the loop is needed only with faults

    extra = {k: v for k, v in scenario.extra.items() if k != "faults"}
    return run(scenario.with_changes(extra=extra), plant=result.plant,
               params=result.info.get("params"), nominal=result.info.get("nominal"),
               duration_s=float(result.time_s[-1]))


def scenario_metrics(scenario: Scenario, result: SimulationResult, *,
                     baseline: SimulationResult | None = None) -> dict[str, Any]:
    """All metrics of ``result`` with the scenario's metric settings (JSON-ready), and the
    per-fault figures when faults took place.

    The fault figures count only what the faults caused: they compare ``result`` with the
    same run without its faults, ``baseline``; when it is not given and faults took place in
    closed loop, it is simulated here (:func:`fault_free_run`, one more run).
    """
    m = metrics(result, settling_time_s=scenario.metrics.settling_time_s,
                settle_band_m=scenario.metrics.settle_band_m,
                max_final_error_m=scenario.metrics.max_final_error_m,
                max_tracking_error_m=scenario.metrics.max_tracking_error_m)
    if not isinstance(scenario.voltage_profile, tuple):
        m.pop("step_response", None)    # a voltage series (excitation, replay) is no step
    m["warnings"] = run_warnings(scenario, result)
    step = scenario.plant.timestep_s
    if result.plant == "mujoco" and result.physics_timestep_s != step:
        n = round(scenario.controller.period_s / result.physics_timestep_s)
        m["physics_timestep_note"] = (
            f"plant.timestep_s = {step:g} s does not divide the control period "
            f"{scenario.controller.period_s:.6g} s ({scenario.controller.rate_hz:g} Hz): the "
            f"physics ran at {result.physics_timestep_s:.6g} s = period/{n}, the largest step "
            "not above it that does")
    if result.events:
        if baseline is None and result.mode == "tracking":
            baseline = fault_free_run(scenario, result)
        m["faults"] = fault_metrics(result, baseline=baseline,
                                    band_m=scenario.metrics.settle_band_m)
    return m
