"""Fit the twin's parameters to one or more logs (runs of one robot): ``scipy.optimize.
least_squares`` on the analytic model.

The residuals are, per logged signal, (model − log)/σ_signal over the log
(:mod:`ddwmr_twin.calibration.model`): wheel speeds and currents simulated from the logged
voltages, the pose dead-reckoned from the logged wheel speeds. Free are the parameters of
:data:`~ddwmr_twin.calibration.parameters.FIT_NAMES` that are neither fixed (``--fix``) nor
held to break a structural degeneracy (:mod:`ddwmr_twin.calibration.identifiability`), plus
nuisance parameters: the averaging window of the logged wheel speeds and the initial pose.
Each σ is the signal's residual RMS, found in a second pass (the first weighs each signal by
its own RMS).
The fit starts from linear estimates (:mod:`ddwmr_twin.calibration.start`: the equation
error of the currents, the kS/kV/kA baseline of the runs), not from Table 2, so a robot far
from it starts near its own values. Runs are fitted together, each from its own first row
(:mod:`ddwmr_twin.calibration.problem`).

What the log cannot determine is not fitted: a parameter whose fitted value ran to an
artificial bound (a radius of 2 m, a value of 1e-6 of its start), or whose 95 % interval is
wider than ±:data:`UNDETERMINED_REL` of it (or infinite), is held at its start (and said so)
and the fit is repeated without it. A friction or delay at 0 (its natural bound) is reported
*at its bound*: the log shows none.

The model's matrices are tiny (4 states), so the fit runs with one BLAS thread
(``threadpoolctl``): a multi-threaded BLAS on 4×4 products is slower, and much slower on a
busy machine.

Uncertainty: the sandwich covariance of :mod:`ddwmr_twin.calibration.intervals` at the
optimum; a 95 % interval is the estimate ± 1.96 standard errors.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from ddwmr_twin.calibration import identifiability as ident
from ddwmr_twin.calibration.baseline import Baseline, fit_baseline
from ddwmr_twin.calibration.holds import (
    UNDETERMINED_REL,
    Columns,
    bound_state,
    prehold,
    undetermined,
)
from ddwmr_twin.calibration.intervals import Z95, sandwich_covariance
from ddwmr_twin.calibration.logs import check_for_fit, check_runs, idle_sides
from ddwmr_twin.calibration.model import predict
from ddwmr_twin.calibration.parameters import (
    FIT_NAMES,
    NATURAL_ZERO,
    SIDE_FIT,
    fit_internal,
    parse_fix,
    value_of,
    with_values,
)
from ddwmr_twin.calibration.problem import Problem, natural_scale
from ddwmr_twin.calibration.start import (
    electrical_start,
    kinematic_start,
    mechanical_start,
    torque_start,
)
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams

__all__ = ["FitResult", "fit_log", "POORLY_DETERMINED_REL", "poorly_determined",
           "UNDETERMINED_REL"]

POORLY_DETERMINED_REL = 0.25
"""A fitted parameter whose 95 % half-width exceeds this fraction of its value is reported
as poorly determined by the log."""


def poorly_determined(free: tuple[str, ...], std_error: dict[str, float],
                      values: dict[str, float],
                      at_bound: dict[str, str] | None = None) -> tuple[str, ...]:
    """The names of ``free`` whose 95 % half-width exceeds :data:`POORLY_DETERMINED_REL` of
    their value (or is not finite); a parameter at its bound is reported as such instead."""
    skip = at_bound or {}
    return tuple(n for n in free if n not in skip
                 and not (Z95 * std_error[n] <= POORLY_DETERMINED_REL * abs(values[n])))


_SIGMA_FLOOR = 1e-6
"""A signal's weight σ is at least this fraction of its RMS (a noiseless log would
otherwise have the second pass chase rounding errors)."""
@dataclass(frozen=True, eq=False)
class FitResult:
    """Everything a fit found (the JSON layout is :func:`ddwmr_twin.calibration.report`).

    Attributes:
        params: the fitted robot (every parameter: fitted, held or fixed).
        start: the starting parameters (after ``--fix`` values).
        log: the first log fitted; ``logs``: every one (the runs).
        free: names of the fitted parameters.
        fixed: names the user fixed.
        held: names held to break a degeneracy, or that the log does not determine → why.
        at_bound: fitted names whose estimate is at a bound → which (``"lower"`` for a
            friction or delay of 0: the log shows none).
        estimate, std_error: fitted value and standard error per free name (SI).
        interval_95: (low, high) per free name whose standard error is finite and
            positive (a degenerate one gives no interval).
        correlation: correlation matrix of the free parameters (in ``free`` order).
        window_s, window_std_s: the averaging window of the logged wheel speeds and its
            standard error [s] (0: instantaneous readings; one sample: encoder counts).
        initial_pose: fitted initial pose of the first run's odometry (x, y, θ), or ``None``.
        combinations: what the data determine where single parameters are not (dicts).
        residual_rms: per signal, RMS of model − log at the fit and at the start (SI).
        sigma: the weights' σ per signal (the fit's residual RMS).
        poorly_determined: free names whose interval is wider than ±25 %.
        condition_number: of the column-normalised Jacobian.
        bandwidth: lags of the covariance's long-run estimate.
        optimizer: facts of the optimisation (evaluations, status, cost).
        wall_time_s: time the fit took [s].
        prediction, prediction_start: model signals at the fit and at the start (first run);
            ``predictions``: at the fit, per run.
        baseline: the kS/kV/kA baseline fitted to the same runs (``None`` for a fit from a
            warm start, ``start_from_log=False``).
        warnings: misfit warnings (dicts, :mod:`ddwmr_twin.calibration.misfit`).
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
    logs: tuple[RobotLog, ...] = ()
    predictions: tuple[dict[str, np.ndarray], ...] = field(default=(), repr=False)
    at_bound: dict[str, str] = field(default_factory=dict)
    baseline: Baseline | None = None
    warnings: tuple[dict[str, Any], ...] = ()
    refinement: dict[str, Any] | None = None

    def start_value(self, name: str) -> float:
        """The starting value of parameter ``name``."""
        return value_of(self.start, name)


def fit_log(log: RobotLog | Sequence[RobotLog], *, start: RobotParams = PAPER_PARAMS,
            fix: tuple[str, ...] = (), passes: int = 2, sigma: dict[str, float] | None = None,
            start_from_log: bool = True) -> FitResult:
    """Fit the twin to ``log`` (one log, or several runs of the robot fitted together).

    Args:
        log: the log or logs (checked with :func:`~ddwmr_twin.calibration.logs.check_for_fit`
            and :func:`~ddwmr_twin.calibration.logs.check_runs`).
        start: starting values, and the values of every held parameter.
        fix: ``NAME`` or ``NAME=VALUE`` items (:func:`~ddwmr_twin.calibration.parameters.
            parse_fix`).
        passes: optimisation passes (the second re-weighs each signal by its residual).
        sigma: the signals' weights σ (SI, per signal the log has): one pass with these
            (the refinement on the twin fits its twin logs with the log's weights).
        start_from_log: start from the linear estimates of the log (module docstring);
            ``False``: from ``start`` (the refinement's warm starts).

    Raises:
        LogError: the log cannot be fitted. ParameterError: a bad ``--fix``, or fitted values
            the twin refuses (a yaw inertia below its centre-of-mass offset allows).
    """
    logs = (log,) if isinstance(log, RobotLog) else tuple(log)
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit(logs, start=start, fix=fix, passes=passes, sigma=sigma,
                    start_from_log=start_from_log)


def _fit(logs: tuple[RobotLog, ...], *, start: RobotParams, fix: tuple[str, ...], passes: int,
         sigma: dict[str, float] | None, start_from_log: bool) -> FitResult:
    t_start = time.perf_counter()
    params0, fixed = parse_fix(list(fix), start)
    for log in logs:
        check_for_fit(log, supply_v=params0.supply_voltage_v)
    check_runs(logs)
    degs = ident.structural_degeneracies(has_currents=logs[0].has_currents,
                                         has_pose=logs[0].has_pose)
    # a parameter fixed at 0 (no dry friction) breaks no scaling: 0 scales to 0
    held = ident.choose_held(degs, {n for n in fixed if value_of(params0, n) != 0.0})
    for side, why in idle_sides(logs).items():
        for key in SIDE_FIT:
            n = f"{side}.{key}"
            if n not in fixed and n not in held and not (key == "wheel_radius_m"
                                                         and "turns" in why):
                held[n] = why
    base0 = fit_internal(params0)
    # the baseline: the start's kV/kA and the comparison of a fit from the log (a warm
    # start, the refinement's fits of its twin logs, needs neither)
    baseline = fit_baseline(logs) if start_from_log else None
    held_values: dict[str, float] = {}
    first_start: dict[str, float] | None = None
    pre_done = False
    warm: dict[str, float] = {}
    retried: set[str] = set()        # frictions tried once more from afar (once per fit)
    for _ in range(4):               # at most two refits after holding what is undetermined
        base = with_values(base0, held_values) if held_values else base0
        free = [n for n in FIT_NAMES if n not in fixed and n not in held]
        start_values = {n: value_of(base, n) for n in free}
        if start_from_log:
            kin = kinematic_start(logs, base, set(free))
            start_values.update(kin)
            base_k = with_values(base, kin) if kin else base
            elec = electrical_start(logs, base_k, set(free))
            start_values.update(elec)
            assert baseline is not None
            start_values.update(mechanical_start(baseline, base_k, set(free), elec))
            start_values.update(torque_start(logs, base_k, set(free)))
        for n in ("input_delay_s", "right.coulomb_friction_nm", "left.coulomb_friction_nm"):
            if n in free and start_values[n] == 0.0:     # off its bound: its natural scale
                start_values[n] = natural_scale(n, logs, base, start_values)
        if first_start is None:
            first_start = dict(start_values)
        start_values.update({n: v for n, v in warm.items() if n in start_values})
        prob = Problem(logs, base, free, start_values)
        if not pre_done and start_from_log:
            pre_done = True              # clearly undetermined at the start: held before
            pre = prehold(prob, start_values, sigma)
            if pre:
                for n, (why, value) in pre.items():
                    held[n] = why
                    held_values[n] = value
                continue
        # first the weighting pass alone: what it cannot determine is held before the rest
        theta, res, nfev = _optimise(prob, start_values, 1, sigma, coarse=passes > 1)
        if start_from_log:
            theta, res, nfev = _retry_friction(prob, start_values, sigma, passes, theta, res,
                                               nfev, retried)
        factor = prob.design_factor()
        more = undetermined(prob, theta, res, factor, first_start, zeros=passes <= 1)
        if not more and passes > 1 and sigma is None:
            theta, res, nfev2 = _optimise(prob, start_values, passes, sigma, theta=theta,
                                          skip=1)
            nfev += nfev2
            more = undetermined(prob, theta, res, factor, first_start, zeros=True)
        cov, lag, sv = sandwich_covariance(res.jac, res.fun, prob.rows, prob.n_rows,
                                           design=res.jac * factor[:, None])
        if not more:
            break
        # only frictions or delays found to be none: the rest warm from this fit
        warm = {n: float(v) for n, v in zip(prob.free, theta[:len(prob.free)] * prob.scale,
                                            strict=True) if n not in more} \
            if all(v == 0.0 and n.rpartition(".")[2] in NATURAL_ZERO
                   for n, (_, v) in more.items()) else {}
        for n, (why, value) in more.items():
            held[n] = why
            held_values[n] = value
    # a friction or delay at 0 (its bound) is none: held there, out of the covariance (the
    # optimum is the same; an active bound is no interior optimum for the sandwich)
    zero = [k for k, n in enumerate(prob.free) if n.rpartition(".")[2] in NATURAL_ZERO
            and bound_state(prob, theta).get(n) == "lower"]
    if zero:
        keep = [k for k in range(theta.size) if k not in zero]
        for k in zero:
            n = prob.free[k]
            held[n] = "at its lower bound 0: the log shows none; held at 0"
            held_values[n] = 0.0
        base = with_values(base0, held_values)
        free = [n for k, n in enumerate(prob.free) if k not in zero]
        start_values = {n: v for n, v in start_values.items() if n in free}
        sigma_w = dict(prob.sigma)
        prob = Problem(logs, base, free, start_values)   # the same scales: θ, J sliced
        prob.sigma = sigma_w
        theta = theta[keep]
        res = Columns(res, keep)
        factor = prob.design_factor()
        cov, lag, sv = sandwich_covariance(res.jac, res.fun, prob.rows, prob.n_rows,
                                           design=res.jac * factor[:, None])
    params0 = with_values(params0, held_values) if held_values else params0
    return _result(prob, theta, cov, lag, sv, res, nfev, params0, fixed, held, degs,
                   t_start, baseline)


def _optimise(prob: Problem, start_values: dict[str, float], passes: int,
              sigma: dict[str, float] | None, *, coarse: bool = False,
              theta: np.ndarray | None = None, skip: int = 0) -> tuple[np.ndarray, Any, int]:
    """``passes`` least-squares passes (the second and later re-weigh each signal by its
    residual RMS), from ``theta`` (default the start) and skipping the first ``skip``;
    ``coarse``: a tolerance of 1e-6 (a pass that only sets the weights) instead of 1e-10."""
    if sigma is not None:                          # the weights given: one pass
        prob.sigma = {s: float(sigma[s]) for s in prob.names}
        passes = 1
    lo, hi = prob.bounds()
    theta = np.clip(prob.theta0(start_values) if theta is None else theta, lo, hi)
    nfev = 0
    res = None
    for k in range(skip, max(1, passes)):
        if k:                                      # weigh each signal by its residual RMS
            rms = prob.rms_of(prob.signals(theta))
            prob.sigma = {s: max(rms[s], _SIGMA_FLOOR * prob.sigma[s]) for s in prob.names}
        tol = 1e-6 if coarse and k == 0 else 1e-10
        res = least_squares(prob, theta, bounds=(lo, hi), method="trf", x_scale="jac",
                            ftol=tol, xtol=tol, gtol=tol, max_nfev=100 * theta.size)
        nfev += int(res.nfev)
        theta = res.x
    assert res is not None
    return theta, res, nfev


def _retry_friction(prob: Problem, start_values: dict[str, float],
                    sigma: dict[str, float] | None, passes: int, theta: np.ndarray, res: Any,
                    nfev: int, retried: set[str]) -> tuple[np.ndarray, Any, int]:
    """Stick-slip makes the criterion non-convex in the dry friction: a fit can end with a
    friction of 0 and the viscous friction holding its share. If a friction ended at 0, try
    once more from five times its start (and the viscous friction halved); keep the better.
    Once per fit: a friction in ``retried`` (tried by an earlier pass of the same fit, before
    it held what the log does not determine) is not tried again; those tried are added."""
    zero = [n for n, w in bound_state(prob, theta).items()
            if w == "lower" and n.endswith("coulomb_friction_nm") and n not in retried]
    if not zero:
        return theta, res, nfev
    retried.update(zero)
    other = dict(start_values)
    for n in zero:
        other[n] = 5.0 * start_values[n]
        vis = n.replace("coulomb_friction_nm", "viscous_friction_nms")
        if vis in other:
            other[vis] = 0.5 * other[vis]
    saved = dict(prob.sigma)
    theta2, res2, nfev2 = _optimise(prob, other, 1, sigma, coarse=passes > 1)
    if res2.cost < res.cost:
        return theta2, res2, nfev + nfev2
    prob.sigma = saved
    return theta, res, nfev + nfev2


def _result(prob: Problem, theta: np.ndarray, cov: np.ndarray, lag: int, sv: np.ndarray,
            res: Any, nfev: int, params0: RobotParams, fixed: set[str], held: dict[str, str],
            degs: list[ident.Degeneracy], t_start: float, baseline: Baseline | None) -> FitResult:
    from ddwmr_twin.calibration.misfit import misfit_warnings  # the residuals' checks

    nf = len(prob.free)
    bounds = bound_state(prob, theta)
    theta = theta.copy()
    for k, n in enumerate(prob.free):      # none: exactly 0
        if bounds.get(n) == "lower" and n.rpartition(".")[2] in NATURAL_ZERO:
            theta[k] = 0.0
    fitted, window, poses = prob.unpack(theta)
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
    iv = {}
    for n in prob.free:
        if not (math.isfinite(se[n]) and se[n] > 0.0):
            continue                 # a degenerate standard error is no interval
        lo, hi = values[n] - Z95 * se[n], values[n] + Z95 * se[n]
        if n.rpartition(".")[2] in NATURAL_ZERO:
            lo = max(lo, 0.0)
        iv[n] = (lo, hi)
    d = se_all[:nf].copy()
    d[(d == 0.0) | ~np.isfinite(d)] = 1.0
    with np.errstate(invalid="ignore"):
        corr = cov_p[:nf, :nf] / np.outer(d, d)
    corr[~np.isfinite(corr)] = np.nan
    poor = poorly_determined(prob.free, se, values, bounds)

    preds = prob.signals(theta)
    start_params = fit_internal(params0)
    preds0 = [predict(start_params, log) for log in prob.logs]
    fit_rms, start_rms = prob.rms_of(preds), prob.rms_of(preds0)
    rms = {s: {"fit": fit_rms[s], "start": start_rms[s]} for s in prob.names}
    combos = ident.combinations(params, values, se, held=held, fixed=fixed,
                                degeneracies=degs)
    warnings = misfit_warnings(prob.logs, preds, prob.names)
    return FitResult(
        params=params, start=params0, log=prob.logs[0], free=tuple(prob.free),
        fixed=tuple(n for n in FIT_NAMES if n in fixed), held=held, estimate=values,
        std_error=se, interval_95=iv, correlation=corr, window_s=window,
        window_std_s=float(se_all[nf]), initial_pose=poses[0], combinations=combos,
        residual_rms=rms, sigma=dict(prob.sigma), poorly_determined=poor,
        condition_number=float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else math.inf,
        bandwidth=lag,
        optimizer={"evaluations": nfev, "status": int(res.status), "message": str(res.message),
                   "cost": float(res.cost), "free_parameters": nf,
                   "nuisance_parameters": 1 + prob.n_pose, "runs": len(prob.logs)},
        wall_time_s=time.perf_counter() - t_start, prediction=preds[0],
        prediction_start=preds0[0], logs=prob.logs, predictions=tuple(preds),
        at_bound=bounds, baseline=baseline, warnings=tuple(warnings))
