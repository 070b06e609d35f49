"""Fit the twin's parameters to a log: ``scipy.optimize.least_squares`` on the analytic model.

The residuals are, per logged signal, (model − log)/σ_signal over the log
(:mod:`ddwmr_twin.calibration.model`): wheel speeds and currents simulated from the logged
voltages, the pose dead-reckoned from the logged wheel speeds. Free are the parameters of
:data:`~ddwmr_twin.calibration.parameters.FIT_NAMES` that are neither fixed (``--fix``) nor
held to break a structural degeneracy (:mod:`ddwmr_twin.calibration.identifiability`), plus
nuisance parameters: the averaging window of the logged wheel speeds and the initial pose.
Each σ is the signal's residual RMS, found in a second pass (the first weighs each signal by
its own RMS).
With currents logged, the electrical parameters start from an equation-error estimate
(u = R i + L di/dt + K_e ω_m by linear least squares) instead of the starting values.

The model's matrices are tiny (4 states), so the fit runs with one BLAS thread
(``threadpoolctl``): a multi-threaded BLAS on 4×4 products is slower, and much slower on a
busy machine.

Uncertainty: the sandwich covariance of :mod:`ddwmr_twin.calibration.intervals` at the
optimum; a 95 % interval is the estimate ± 1.96 standard errors.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from ddwmr_twin.calibration import identifiability as ident
from ddwmr_twin.calibration.intervals import Z95, sandwich_covariance
from ddwmr_twin.calibration.logs import check_for_fit
from ddwmr_twin.calibration.model import (
    SIGNAL_UNITS,
    measured_signals,
    pose_fresh_rows,
    predict,
)
from ddwmr_twin.calibration.parameters import (
    FIT_NAMES,
    fit_internal,
    parse_fix,
    value_of,
    with_values,
)
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.names import SIDES
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams

__all__ = ["FitResult", "fit_log", "POORLY_DETERMINED_REL", "poorly_determined"]

POORLY_DETERMINED_REL = 0.25
"""A fitted parameter whose 95 % half-width exceeds this fraction of its value is reported
as poorly determined by the log."""


def poorly_determined(free: tuple[str, ...], std_error: dict[str, float],
                      values: dict[str, float]) -> tuple[str, ...]:
    """The names of ``free`` whose 95 % half-width exceeds :data:`POORLY_DETERMINED_REL` of
    their value (or is not finite)."""
    return tuple(n for n in free
                 if not (Z95 * std_error[n] <= POORLY_DETERMINED_REL * abs(values[n])))


_UPPER = {"wheel_radius_m": 2.0, "half_track_m": 10.0}

_DEFAULT_SCALE = 1e-3
_SCALE_FLOOR = {"rad/s": 1e-3, "A": 1e-3, "m": 1e-4, "rad": 1e-4}
"""Scale of a signal that barely moves (a straight run's heading), to judge what the log
sees: about a sensor's resolution."""
_SIGMA_FLOOR = 1e-6
"""A signal's weight σ is at least this fraction of its RMS (a noiseless log would
otherwise have the second pass chase rounding errors)."""


@dataclass(frozen=True, eq=False)
class FitResult:
    """Everything a fit found (the JSON layout is :func:`ddwmr_twin.calibration.report`).

    Attributes:
        params: the fitted robot (every parameter: fitted, held or fixed).
        start: the starting parameters (after ``--fix`` values).
        log: the log fitted.
        free: names of the fitted parameters.
        fixed: names the user fixed.
        held: names held to break a degeneracy → why.
        estimate, std_error: fitted value and standard error per free name (SI).
        interval_95: (low, high) per free name.
        correlation: correlation matrix of the free parameters (in ``free`` order).
        window_s, window_std_s: the averaging window of the logged wheel speeds and its
            standard error [s] (0: instantaneous readings; one sample: encoder counts).
        initial_pose: fitted initial pose of the odometry (x, y, θ), or ``None``.
        combinations: what the data determine where single parameters are not (dicts).
        residual_rms: per signal, RMS of model − log at the fit and at the start (SI).
        sigma: the weights' σ per signal (the fit's residual RMS).
        poorly_determined: free names whose interval is wider than ±25 %.
        condition_number: of the column-normalised Jacobian.
        bandwidth: lags of the covariance's long-run estimate.
        optimizer: facts of the optimisation (evaluations, status, cost).
        wall_time_s: time the fit took [s].
        prediction, prediction_start: model signals at the fit and at the start.
        refinement: how :func:`~ddwmr_twin.calibration.refine.refine_on_twin` moved the
            estimate (``None``: the analytic fit alone); ``prediction`` and
            ``residual_rms`` stay the analytic model's at its own optimum.
    """

    params: RobotParams
    start: RobotParams
    log: RobotLog
    free: tuple[str, ...]
    fixed: tuple[str, ...]
    held: dict[str, str]
    estimate: dict[str, float]
    std_error: dict[str, float]
    interval_95: dict[str, tuple[float, float]]
    correlation: np.ndarray
    window_s: float
    window_std_s: float
    initial_pose: tuple[float, float, float] | None
    combinations: list[dict[str, Any]]
    residual_rms: dict[str, dict[str, float]]
    sigma: dict[str, float]
    poorly_determined: tuple[str, ...]
    condition_number: float
    bandwidth: int
    optimizer: dict[str, Any]
    wall_time_s: float
    prediction: dict[str, np.ndarray] = field(repr=False)
    prediction_start: dict[str, np.ndarray] = field(repr=False)
    refinement: dict[str, Any] | None = None

    def start_value(self, name: str) -> float:
        """The starting value of parameter ``name``."""
        return value_of(self.start, name)


def _electrical_start(log: RobotLog, params: RobotParams, free: set[str]) -> dict[str, float]:
    """Equation-error estimates of R_a, L_a, K_e per side from the logged currents (empty
    without currents); an estimate that is not positive, or off the start by more than a
    factor of 20, is dropped."""
    if log.current_a is None:
        return {}
    t = log.time_s
    h = np.diff(t)
    out: dict[str, float] = {}
    for k, side in enumerate(SIDES):
        names = [f"{side}.resistance_ohm", f"{side}.inductance_h",
                 f"{side}.back_emf_constant_vs"]
        if not all(n in free for n in names):
            continue
        i = log.current_a[:, k]
        wm = log.wheel_speed_rad_s[:, k] * params.side(side).gear_ratio
        # ∫ over [t_k, t_k+1] of u = R i + L di/dt + K_e ω_m, u held, trapezoids
        a = np.column_stack([0.5 * (i[1:] + i[:-1]) * h, np.diff(i),
                             0.5 * (wm[1:] + wm[:-1]) * h])
        rhs = log.voltage_v[:-1, k] * h
        try:
            est, *_ = np.linalg.lstsq(a, rhs, rcond=None)
        except np.linalg.LinAlgError:
            continue
        for n, v in zip(names, est, strict=True):
            v0 = value_of(params, n)
            if math.isfinite(v) and v > 0.0 and v0 / 20.0 < v < v0 * 20.0:
                out[n] = float(v)
    return out


class _Problem:
    """The residual function of one fit pass and its bookkeeping."""

    def __init__(self, log: RobotLog, base: RobotParams, free: list[str],
                 start: dict[str, float]) -> None:
        self.log = log
        self.base = base
        self.free = free
        self.scale = np.array([start[n] if start[n] > 0.0 else _DEFAULT_SCALE for n in free])
        self.ts = log.sample_interval_s
        self.meas = measured_signals(log)
        fresh = pose_fresh_rows(log)
        rows = np.arange(log.n_samples)
        self.masks = {s: (fresh if s in ("x_m", "y_m", "theta_rad") else slice(None))
                      for s in self.meas}
        self.rows = np.concatenate([rows[self.masks[s]] for s in self.meas])
        self.sigma = {s: max(float(np.sqrt(np.mean(v**2))), 1e-12) for s, v in
                      self.meas.items()}
        self.rms = {s: max(float(np.sqrt(np.mean(v**2))), _SCALE_FLOOR[SIGNAL_UNITS[s]])
                    for s, v in self.meas.items()}
        self.n_pose = 3 if log.pose is not None else 0

    def theta0(self, start: dict[str, float]) -> np.ndarray:
        pose = []
        if self.log.pose is not None:
            th0 = float(self.meas["theta_rad"][0])
            pose = [float(self.log.pose[0, 0]), float(self.log.pose[0, 1]), th0]
        return np.array([start[n] / s for n, s in zip(self.free, self.scale, strict=True)]
                        + [0.5] + pose)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [], []
        for n, s in zip(self.free, self.scale, strict=True):
            key = n.rpartition(".")[2]
            lo.append(0.0 if key == "viscous_friction_nms" else 1e-6)
            hi.append(_UPPER.get(key, 1e6) / s)
        lo += [-2.0] + [-np.inf] * self.n_pose
        hi += [4.0] + [np.inf] * self.n_pose
        return np.array(lo), np.array(hi)

    def unpack(self, theta: np.ndarray) -> tuple[RobotParams, float, tuple | None]:
        nf = len(self.free)
        values = {n: float(v) for n, v in zip(self.free, theta[:nf] * self.scale,
                                              strict=True)}
        params = with_values(self.base, values)
        window = float(theta[nf]) * self.ts
        pose = tuple(float(v) for v in theta[nf + 1:]) if self.n_pose else None
        return params, window, pose

    def signals(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        params, window, pose = self.unpack(theta)
        return predict(params, self.log, window_s=window, pose0=pose)

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        try:
            pred = self.signals(theta)
        except ParameterError:               # a trial point outside the physical ranges
            return np.full(self.rows.size, 1e6)
        return np.concatenate([(pred[s][self.masks[s]] - m[self.masks[s]]) / self.sigma[s]
                               for s, m in self.meas.items()])


def fit_log(log: RobotLog, *, start: RobotParams = PAPER_PARAMS, fix: tuple[str, ...] = (),
            passes: int = 2, sigma: dict[str, float] | None = None) -> FitResult:
    """Fit the twin to ``log``.

    Args:
        log: the log (checked with :func:`~ddwmr_twin.calibration.logs.check_for_fit`).
        start: starting values, and the values of every held parameter.
        fix: ``NAME`` or ``NAME=VALUE`` items (:func:`~ddwmr_twin.calibration.parameters.
            parse_fix`).
        passes: optimisation passes (the second re-weighs each signal by its residual).
        sigma: the signals' weights σ (SI, per signal the log has): one pass with these
            (the refinement on the twin fits its twin logs with the log's weights).

    Raises:
        LogError: the log cannot be fitted. ParameterError: a bad ``--fix``, or fitted values
            the twin refuses (a yaw inertia below its centre-of-mass offset allows).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit(log, start=start, fix=fix, passes=passes, sigma=sigma)


def _fit(log: RobotLog, *, start: RobotParams, fix: tuple[str, ...], passes: int,
         sigma: dict[str, float] | None) -> FitResult:
    t_start = time.perf_counter()
    params0, fixed = parse_fix(list(fix), start)
    check_for_fit(log, supply_v=params0.supply_voltage_v)
    degs = ident.structural_degeneracies(has_currents=log.has_currents, has_pose=log.has_pose)
    held = ident.choose_held(degs, fixed)
    free = [n for n in FIT_NAMES if n not in fixed and n not in held]
    base = fit_internal(params0)
    start_values = {n: value_of(base, n) for n in free}
    start_values.update(_electrical_start(log, base, set(free)))
    prob = _Problem(log, base, free, start_values)
    if sigma is not None:                          # the weights given: one pass
        prob.sigma = {s: float(sigma[s]) for s in prob.meas}
        passes = 1
    theta = prob.theta0(start_values)
    lo, hi = prob.bounds()
    theta = np.clip(theta, lo, hi)
    nfev = 0
    res = None
    for k in range(max(1, passes)):
        if k:                                      # weigh each signal by its residual RMS
            pred = prob.signals(theta)
            prob.sigma = {s: max(float(np.sqrt(np.mean((pred[s][prob.masks[s]]
                                                         - m[prob.masks[s]]) ** 2))),
                                 _SIGMA_FLOOR * prob.sigma[s]) for s, m in prob.meas.items()}
        res = least_squares(prob, theta, bounds=(lo, hi), method="trf", x_scale="jac",
                            ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=100 * theta.size)
        nfev += int(res.nfev)
        theta = res.x
    assert res is not None
    # the design on a fixed scale: each signal over its own RMS (not over its residual)
    factor = np.concatenate([np.full(np.arange(log.n_samples)[prob.masks[s]].size,
                                     prob.sigma[s] / prob.rms[s]) for s in prob.meas])
    cov, lag, sv = sandwich_covariance(res.jac, res.fun, prob.rows, log.n_samples,
                                       design=res.jac * factor[:, None])
    return _result(prob, theta, cov, lag, sv, res, nfev, params0, fixed, held, degs,
                   t_start)


def _result(prob: _Problem, theta: np.ndarray, cov: np.ndarray, lag: int, sv: np.ndarray,
            res: Any, nfev: int, params0: RobotParams, fixed: set[str], held: dict[str, str],
            degs: list[ident.Degeneracy], t_start: float) -> FitResult:
    nf = len(prob.free)
    fitted, window, pose = prob.unpack(theta)
    values = {n: value_of(fitted, n) for n in prob.free}
    try:
        params = with_values(params0, values)
    except ParameterError as exc:
        raise ParameterError(f"the fitted parameters do not make a valid twin: {exc}") \
            from None
    scale = np.concatenate([prob.scale, [prob.ts], np.ones(prob.n_pose)])
    with np.errstate(invalid="ignore"):
        cov_p = cov * np.outer(scale, scale)
    se_all = np.sqrt(np.clip(np.nan_to_num(np.diag(cov_p), nan=np.inf, posinf=np.inf), 0.0,
                             None))
    se = {n: float(se_all[k]) for k, n in enumerate(prob.free)}
    iv = {n: (values[n] - Z95 * se[n], values[n] + Z95 * se[n]) for n in prob.free}
    d = se_all[:nf].copy()
    d[(d == 0.0) | ~np.isfinite(d)] = 1.0
    with np.errstate(invalid="ignore"):
        corr = cov_p[:nf, :nf] / np.outer(d, d)
    corr[~np.isfinite(corr)] = np.nan
    poor = poorly_determined(prob.free, se, values)

    pred = prob.signals(theta)
    pred0 = predict(fit_internal(params0), prob.log)
    rms = {s: {"fit": float(np.sqrt(np.mean((pred[s][prob.masks[s]] - m[prob.masks[s]])**2))),
               "start": float(np.sqrt(np.mean((pred0[s][prob.masks[s]]
                                               - m[prob.masks[s]])**2)))}
           for s, m in prob.meas.items()}
    combos = ident.combinations(params, values, se, held=held, fixed=fixed,
                                degeneracies=degs)
    return FitResult(
        params=params, start=params0, log=prob.log, free=tuple(prob.free),
        fixed=tuple(n for n in FIT_NAMES if n in fixed), held=held, estimate=values,
        std_error=se, interval_95=iv, correlation=corr, window_s=window,
        window_std_s=float(se_all[nf]), initial_pose=pose, combinations=combos,
        residual_rms=rms, sigma=dict(prob.sigma), poorly_determined=poor,
        condition_number=float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf,
        bandwidth=lag,
        optimizer={"evaluations": nfev, "status": int(res.status), "message": str(res.message),
                   "cost": float(res.cost), "free_parameters": nf,
                   "nuisance_parameters": 1 + prob.n_pose},
        wall_time_s=time.perf_counter() - t_start, prediction=pred, prediction_start=pred0)
