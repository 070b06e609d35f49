"""The fit's model of a log: what the paper's analytic model predicts for each logged signal.

- **Wheel speeds and currents** are simulated from the logged voltages (held between samples,
  :mod:`ddwmr_twin.calibration.simulate`) from the logged initial state: eq. (4) of
  :mod:`ddwmr_twin.model.linear_model`, exact, so a log of the analytic plant is reproduced
  to rounding. A logged wheel speed is the mean speed over the ``window_s`` before its
  time: (φ(t_k) − φ(t_k − w))/w with φ the wheel angle, simulated exactly at the samples
  and interpolated between them by cubic Hermite (angle and speed at both ends; error
  O(h⁴)). w = 0 is an instantaneous reading, w = one sample interval a speed from encoder
  counts over the last sample; the window is a nuisance parameter of the fit.
- **The pose** is dead reckoning from the *logged* wheel speeds with the wheel radii and the
  half-track: ν = (r_R ω_R + r_L ω_L)/2, ω = (r_R ω_R − r_L ω_L)/(2W), integrated by the
  trapezoidal rule from a fitted initial pose. It sees only the geometry (r_R, r_L, W), not
  the dynamics, so drift of a simulated path cannot bias the motor parameters. A speed
  averaged over w is the speed w/2 earlier; the odometry integrates it over nodes shifted
  by w/2 (exact for encoder speeds: the sum telescopes to the counted angle). Logged poses
  repeated from the previous row (a pose fix held between fixes) count once, at the row they
  first appear.
"""

from __future__ import annotations

import functools

import numpy as np

from ddwmr_twin.calibration.dry_sim import (
    simulate_dry,
    simulate_dry_stepwise,
    uniform_interval,
)
from ddwmr_twin.calibration.logs import voltage_before
from ddwmr_twin.calibration.simulate import simulate_zoh
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.linear_model import shaft_torque_gain, state_matrices
from ddwmr_twin.model.params import RobotParams

__all__ = ["SIGNALS", "SIGNAL_UNITS", "measured_signals", "pose_fresh_rows", "predict",
           "odometry", "initial_state", "simulate_states"]

SIGNALS = ("wheel_speed_right_rad_s", "wheel_speed_left_rad_s", "current_right_a",
           "current_left_a", "x_m", "y_m", "theta_rad")
"""The signals a fit compares (those the log has)."""
SIGNAL_UNITS = {"wheel_speed_right_rad_s": "rad/s", "wheel_speed_left_rad_s": "rad/s",
                "current_right_a": "A", "current_left_a": "A", "x_m": "m", "y_m": "m",
                "theta_rad": "rad"}


def measured_signals(log: RobotLog) -> dict[str, np.ndarray]:
    """The log's signals by :data:`SIGNALS` name (the heading unwrapped), shape (N,)."""
    out = {"wheel_speed_right_rad_s": log.wheel_speed_rad_s[:, 0],
           "wheel_speed_left_rad_s": log.wheel_speed_rad_s[:, 1]}
    if log.current_a is not None:
        out["current_right_a"] = log.current_a[:, 0]
        out["current_left_a"] = log.current_a[:, 1]
    if log.pose is not None:
        out["x_m"] = log.pose[:, 0]
        out["y_m"] = log.pose[:, 1]
        out["theta_rad"] = np.unwrap(log.pose[:, 2])
    return out


def pose_fresh_rows(log: RobotLog) -> np.ndarray:
    """Boolean mask of the rows whose pose differs from the previous row's (the first row
    counts), shape (N,)."""
    if log.pose is None:
        return np.zeros(log.n_samples, dtype=bool)
    fresh = np.ones(log.n_samples, dtype=bool)
    fresh[1:] = np.any(log.pose[1:] != log.pose[:-1], axis=1)
    return fresh


def initial_state(params: RobotParams, log: RobotLog) -> np.ndarray:
    """x0 = [i_R, ω_mR, i_L, ω_mL] at the first sample: the logged wheel speeds times the gear
    ratios, and the logged currents or, without currents, the quasi-steady ones
    (u⁻ − K_e ω_m)/R_a under the voltage before the log
    (:func:`~ddwmr_twin.calibration.logs.voltage_before`: 0 at rest)."""
    w = log.wheel_speed_rad_s[0]
    wm = (w[0] * params.right.gear_ratio, w[1] * params.left.gear_ratio)
    if log.current_a is not None:
        i = log.current_a[0]
    else:
        u = voltage_before(log)
        i = [(float(u[k]) - d.ke_vs * wm[k]) / d.resistance_ohm
             for k, d in enumerate((params.right, params.left))]
    return np.array([i[0], wm[0], i[1], wm[1]])


def _cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def odometry(log: RobotLog, *, radius_m: tuple[float, float], half_track_m: float,
             delay_s: float, pose0: tuple[float, float, float]) -> dict[str, np.ndarray]:
    """Dead-reckoned x, y [m] and θ [rad] at the log's times from its wheel speeds (see the
    module docstring), each shape (N,)."""
    t = log.time_s
    w = log.wheel_speed_rad_s
    nu = 0.5 * (radius_m[0] * w[:, 0] + radius_m[1] * w[:, 1])
    om = (radius_m[0] * w[:, 0] - radius_m[1] * w[:, 1]) / (2.0 * half_track_m)
    # the speed of row j was that of t_j − delay: integrate over the shifted nodes, and add
    # the pieces between t_0 and its node and between each node and t_j
    c = _cumtrapz(om, t) - delay_s * om[0]
    th_node = pose0[2] + c
    th = th_node + delay_s * om
    g = nu * np.cos(th_node)
    h = nu * np.sin(th_node)
    x = pose0[0] + _cumtrapz(g, t) - delay_s * g[0] + delay_s * g
    y = pose0[1] + _cumtrapz(h, t) - delay_s * h[0] + delay_s * h
    return {"x_m": x, "y_m": y, "theta_rad": th}


def _augmented(params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """A, B of eq. (4) with the motor angles appended: x = [i_R, ω_R, i_L, ω_L, φ_R, φ_L]."""
    a4, b4, _ = state_matrices(params)
    a = np.zeros((6, 6))
    a[:4, :4] = a4
    a[4, 1] = 1.0
    a[5, 3] = 1.0
    b = np.zeros((6, 2))
    b[:4] = b4
    return a, b


def simulate_states(params: RobotParams, log: RobotLog, x0: np.ndarray) -> np.ndarray:
    """The model's states x = [i_R, ω_mR, i_L, ω_mL, φ_mR, φ_mL] at the log's samples, (N, 6):
    the linear model exactly (:func:`~ddwmr_twin.calibration.simulate.simulate_zoh`), or,
    with dry friction or an input delay, :mod:`ddwmr_twin.calibration.dry_sim`."""
    a, b = _augmented(params)
    tau = np.array([params.right.coulomb_friction_nm, params.left.coulomb_friction_nm])
    delay = float(params.input_delay_s)
    if not np.any(tau > 0.0) and delay == 0.0:
        return simulate_zoh(a, b, log.time_s, log.voltage_v, x0)
    f = np.zeros((6, 2))
    gain = shaft_torque_gain(params)
    f[1], f[3] = gain[0], gain[1]
    before = voltage_before(log)
    h = uniform_interval(log.time_s)
    if h is None:
        return simulate_dry_stepwise(a, b, f, (1, 3), tau, log.time_s, log.voltage_v, x0,
                                     delay_s=delay, u_before=before)
    return simulate_dry(a, b, f, (1, 3), tau, h, log.voltage_v, x0, delay_s=delay,
                        u_before=before)


def _segment_mean(t: np.ndarray, angle: np.ndarray, speed: np.ndarray, j: np.ndarray,
                  s: np.ndarray, sigma: float) -> np.ndarray:
    """Mean speed between t_j and t_j + σ s (σ = ±1, 0 ≤ s ≤ the interval on that side),
    from the cubic Hermite interpolant f(s) = φ(t_j + σ s) of that interval: the cubic is
    φ_j + σ ω_j s + e₂ s² + e₃ s³, so the mean is ω_j + σ (e₂ s + e₃ s²) (nothing cancels as
    s → 0)."""
    k = j + 1 if sigma > 0 else j - 1
    h = sigma * (t[k] - t[j])
    a = (angle[k] - angle[j]) - sigma * speed[j] * h
    b = sigma * (speed[k] - speed[j])
    e2 = (3.0 * a - b * h) / h**2
    e3 = (b * h - 2.0 * a) / h**3
    return speed[j] + sigma * (e2 * s + e3 * s * s)


def _window_nodes(t: np.ndarray, window_s: float) -> tuple[np.ndarray, ...]:
    """What of :func:`_window_mean` depends on the times and the window only: j, the sample
    that bounds each window's far end, s, its distance to the far end (t_j − t_k + w, exact
    for j = k), the rows whose window reaches outside the log, and their reach beyond its
    end."""
    n = t.size
    target = t - window_s
    w = abs(window_s)
    if window_s > 0.0:
        j = np.clip(np.searchsorted(t, target, side="left"), 1, n - 1)
        return j, np.clip((t[j] - t) + w, 0.0, None), target < t[0], (t[0] - t) + w
    j = np.clip(np.searchsorted(t, target, side="right") - 1, 0, n - 2)
    return j, np.clip((t - t[j]) + w, 0.0, None), target > t[-1], (t - t[-1]) + w


@functools.lru_cache(maxsize=16)
def _log_window_nodes(log: RobotLog, window_s: float) -> tuple[np.ndarray, ...]:
    """:func:`_window_nodes` of ``log``'s times, read-only, remembered: a fit's Jacobian
    evaluates the model at one window for all but one of its columns (a log is hashed by
    identity)."""
    nodes = _window_nodes(log.time_s, window_s)
    for a in nodes:
        a.setflags(write=False)
    return nodes


def _window_mean(t: np.ndarray, angle: np.ndarray, speed: np.ndarray, window_s: float, *,
                 nodes: tuple[np.ndarray, ...] | None = None) -> np.ndarray:
    """Mean of ``speed`` over [t_k − w, t_k] (w < 0: over [t_k, t_k + |w|]), from the cubic
    Hermite interpolant of the angle on the interval holding t_k − w; outside the log the
    speed is taken as constant. ``nodes``: :func:`_window_nodes` of ``t`` and the window, if
    known."""
    if window_s == 0.0:
        return speed
    w = abs(window_s)
    # the mean is ((φ_k − φ_j) ± s · segment mean) / w
    j, s, outside, reach = _window_nodes(t, window_s) if nodes is None else nodes
    if window_s > 0.0:
        mean = ((angle - angle[j]) + s * _segment_mean(t, angle, speed, j, s, -1.0)) / w
        edge = ((angle - angle[0]) + speed[0] * reach) / w
    else:
        mean = ((angle[j] - angle) + s * _segment_mean(t, angle, speed, j, s, 1.0)) / w
        edge = ((angle[-1] - angle) + speed[-1] * reach) / w
    return np.where(outside, edge, mean)


def predict(params: RobotParams, log: RobotLog, *, window_s: float = 0.0,
            pose0: tuple[float, float, float] | None = None) -> dict[str, np.ndarray]:
    """The model's value of every signal the log has (:data:`SIGNALS` names), shape (N,).

    Args:
        params: the robot (the analytic model: caster, centre-of-mass offset and current
            limit play no part).
        log: the log (its voltages drive the model, its first row is the initial state, its
            wheel speeds feed the odometry).
        window_s: the averaging window of the logged wheel speeds [s] (0: instantaneous).
        pose0: the initial pose (x [m], y [m], θ [rad]) of the odometry; default the log's
            first pose.
    """
    t = log.time_s
    x0 = np.zeros(6)
    x0[:4] = initial_state(params, log)
    x = simulate_states(params, log, x0)
    out: dict[str, np.ndarray] = {}
    for k, (name, ratio) in enumerate((("wheel_speed_right_rad_s", params.right.gear_ratio),
                                       ("wheel_speed_left_rad_s", params.left.gear_ratio))):
        out[name] = _window_mean(t, x[:, 4 + k] / ratio, x[:, 1 + 2 * k] / ratio, window_s,
                                 nodes=_log_window_nodes(log, window_s) if window_s else None)
    if log.current_a is not None:
        out["current_right_a"] = x[:, 0]
        out["current_left_a"] = x[:, 2]
    if log.pose is not None:
        if pose0 is None:
            pose0 = (float(log.pose[0, 0]), float(log.pose[0, 1]),
                     float(np.unwrap(log.pose[:, 2])[0]))
        out.update(_odometry_cached(log, (params.right.wheel_radius_m,
                                          params.left.wheel_radius_m),
                                    params.half_track_m, 0.5 * window_s, tuple(pose0)))
    return out


@functools.lru_cache(maxsize=16)
def _odometry_cached(log: RobotLog, radius_m: tuple[float, float], half_track_m: float,
                     delay_s: float, pose0: tuple[float, float, float]
                     ) -> dict[str, np.ndarray]:
    """:func:`odometry`, read-only, remembered: it sees only the geometry, the window and the
    initial pose, so a fit's Jacobian columns of the motor parameters all share one (a log
    is hashed by identity)."""
    out = odometry(log, radius_m=radius_m, half_track_m=half_track_m, delay_s=delay_s,
                   pose0=pose0)
    for a in out.values():
        a.setflags(write=False)
    return out
