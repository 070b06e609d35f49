"""Refine a fit on the MuJoCo twin: remove the bias of the analytic model by indirect
inference.

The fit (:mod:`ddwmr_twin.calibration.fit`) uses the paper's analytic model; the twin is
the MuJoCo plant, which has what that model lacks (compliant contacts whose tyres creep by a
few mm/s under traction, the centre of mass ahead of the axle, the chassis pitching on its
contacts, the motor layer's per-step update). Fitted to a log of the twin, the analytic model
is off by a bias b(θ) = E[θ̂(log of the twin with θ)] − θ, which is smooth in θ. Indirect
inference (Gouriéroux, Monfort & Renault 1993; the analytic fit is the *auxiliary
estimator*) finds the θ whose twin log the analytic fit sees as the real log: the fixed
point of

    θ_{n+1} = θ_n · θ̂_log / θ̂(twin log of θ_n)          (per parameter)

from θ_0 = θ̂_log. A twin log of θ_n is the log's voltages replayed on the twin with θ_n
from the log's first row (:func:`twin_log`; ideal sensors, the signals the log has, at the
replay's ticks: the log's own times for a uniformly sampled log), and θ̂(·) is the same
analytic fit as the log's: the same held and fixed parameters and the log's signal weights
σ (the auxiliary criterion must be the same function for both; re-weighing by the twin
log's own, noiseless, residuals would weigh the signals differently and shift the
estimate). The ratio form keeps every parameter positive;
to first order it is θ_n + (θ̂_log − θ̂_n). Since the bias changes little with θ, one step
removes most of it and the second the rest (measured: parameters of noiseless twin logs of
two robots within 0.02 % after one step, 0.00 % after two; of 20 robots after the iteration
below, 0.00 %: ``benchmarks/calibration_accuracy.py``).
The iteration takes at least two steps and stops when a step moves no parameter by more
than :data:`STEP_TOL_SE` of its standard error, after :data:`TWIN_STEPS` at most.

Poorly determined parameters (95 % interval wider than ±25 %) stay at the analytic
estimate: their bias is far inside their interval. The refinement is taken only if the fixed
point is reached within :data:`TWIN_STEPS` and the twin with the refined parameters predicts
the held-out runs (the training runs when there are none) no worse than with the analytic
fit's (the fit's weighted criterion, 1 % slack); otherwise, or if the twin fails on the way
(a chassis that tips, an instability), the analytic fit is kept and ``refinement["reason"]``
says why (on a log that barely excites the robot the map can diverge: one such measured log
moved K_e by +147 % and made the twin's wheel-speed residual 40 times worse). Several runs are
refined together (a twin log of each). Parameters at a bound (no friction, no delay) move by
the additive form of the step, θ + (θ̂_log − θ̂_n), kept ≥ 0.

The intervals stay those of the analytic fit (the sandwich covariance of its residuals,
:mod:`ddwmr_twin.calibration.intervals`), moved with the estimate: the correction is a
smooth map whose Jacobian is the identity to within the bias's slope (a few per cent), and
the twin logs are noiseless, so it adds no variance of its own.

Cost: per step one twin run (about 1 s for a 20 s log at 500 Hz) and one analytic fit,
plus one twin run at the end for the twin's residual against the log.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ddwmr_twin.calibration import identifiability as ident
from ddwmr_twin.calibration.fit import FitResult, fit_log, poorly_determined
from ddwmr_twin.calibration.model import measured_signals
from ddwmr_twin.calibration.parameters import NATURAL_ZERO, with_values
from ddwmr_twin.calibration.replay import replay_scenario
from ddwmr_twin.errors import CalibrationError, ParameterError, SimulationError
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams

__all__ = ["TWIN_STEPS", "STEP_TOL_SE", "WORSE_TOLERANCE", "twin_log", "refine_on_twin",
           "fit_twin"]

TWIN_STEPS = 4
"""Most steps of the fixed-point iteration (module docstring); at least two are taken."""
STEP_TOL_SE = 0.1
"""The iteration stops after a step that moves no parameter by more than this many of its
standard errors (a tenth: far below the interval's half-width of 1.96)."""


WORSE_TOLERANCE = 0.01
"""Relative slack of the acceptance test: a refinement whose twin replay of the log is worse
than the analytic fit's by more than this (in the fit's weighted criterion) is refused."""


def twin_log(log: RobotLog, params: RobotParams, *, plant: str = "mujoco",
             robot: Any = None) -> RobotLog:
    """The log the twin with ``params`` records when driven by ``log``'s voltages from its
    first row (:func:`~ddwmr_twin.calibration.replay.replay_scenario`): its true
    (ideal-sensor) signals, the signals ``log`` has, at the replay's own ticks (the log's
    median sample interval, from the log's first time) with the voltages the twin was
    given there. A log sampled uniformly gets its own times back; a jittered one a uniform
    twin log that is consistent in itself (voltages held between its samples), which the
    fit models as exactly as the log. ``robot``: a user's robot (its own MJCF file; ``None``:
    the paper's)."""
    from ddwmr_twin.sim.loop import run  # the simulation loop only when refining

    result = run(replay_scenario(log, params, plant=plant, robot=robot))
    pose = None
    if log.pose is not None:
        pose = np.column_stack([result.x_m, result.y_m, result.theta_rad])
    return RobotLog(time_s=result.time_s + log.time_s[0], voltage_v=result.voltage_v,
                    wheel_speed_rad_s=result.wheel_speed_rad_s,
                    current_a=None if log.current_a is None else result.current_a,
                    pose=pose, source=f"{plant} twin replay of {log.source or 'a log'}")


def _rms_against(log: RobotLog, twin: RobotLog) -> dict[str, float]:
    """Per signal of ``log``, the RMS of twin − log, the twin interpolated to the log's
    times."""
    m, s = measured_signals(log), measured_signals(twin)
    return {k: float(np.sqrt(np.mean((np.interp(log.time_s, twin.time_s, s[k]) - v) ** 2)))
            for k, v in m.items()}


def _replays(logs: Sequence[RobotLog], params: RobotParams, plant: str,
             robot: Any = None) -> tuple[list[RobotLog], list[dict[str, float]]]:
    twins = [twin_log(log, params, plant=plant, robot=robot) for log in logs]
    return twins, [_rms_against(log, tw) for log, tw in zip(logs, twins, strict=True)]


def _weighted(rms: list[dict[str, float]], sigma: dict[str, float]) -> float:
    """Σ over runs and signals of (RMS/σ)²: the fit's criterion per sample, on twin replays."""
    return float(sum((v / sigma[k]) ** 2 for r in rms for k, v in r.items() if k in sigma))


def _mean_rms(rms: list[dict[str, float]]) -> dict[str, float]:
    keys = rms[0].keys()
    return {k: float(np.sqrt(np.mean([r[k] ** 2 for r in rms]))) for k in keys}


def refine_on_twin(fit: FitResult, *, plant: str = "mujoco", steps: int = TWIN_STEPS,
                   validate: Sequence[RobotLog] = (), robot: Any = None) -> FitResult:
    """``fit`` (an analytic fit of one or more runs) refined on the twin (module docstring):
    the estimate, parameters, intervals and combinations moved; ``refinement`` says how.
    ``validate``: held-out runs the acceptance judges by (default the training runs).
    ``robot``: the twin of a user's robot (its own MJCF file); ``None``: the paper's.

    Raises:
        CalibrationError: the twin with the analytic fit runs away on a training run (the
            fitted set is refused).
    """
    t0 = time.perf_counter()
    logs = fit.logs or (fit.log,)
    judged = tuple(validate) or logs
    target = fit.estimate
    moved = tuple(n for n in fit.free if n not in fit.poorly_determined)
    theta = dict(target)
    history: list[dict[str, float]] = []
    converged = False
    hold = tuple(fit.fixed) + tuple(n for n in fit.held if n not in fit.fixed)
    try:
        analytic_twins, analytic_rms = _replays(judged, _params(fit, theta), plant, robot)
        for k in range(max(1, steps)):
            params = _params(fit, theta)
            if k == 0 and judged is logs:   # the first step's twin logs are those replays
                twins = analytic_twins
            else:
                twins = [twin_log(log, params, plant=plant, robot=robot) for log in logs]
            # started at the log's estimate (the same held values as the log's fit): the same
            # criterion's minimum, found in fewer evaluations
            seen = fit_log(twins, start=fit.params, fix=hold, sigma=fit.sigma,
                           start_from_log=False)
            new = dict(theta)
            for n in moved:
                if n not in seen.estimate:
                    continue
                if n.rpartition(".")[2] in NATURAL_ZERO:
                    new[n] = max(0.0, theta[n] + (target[n] - seen.estimate[n]))
                else:
                    ratio = target[n] / seen.estimate[n] if seen.estimate[n] > 0.0 else 1.0
                    new[n] = theta[n] * ratio
            history.append({n: (abs(new[n] - theta[n]) / fit.std_error[n]
                                if np.isfinite(fit.std_error[n]) and fit.std_error[n] > 0.0
                                else float("nan")) for n in moved})
            theta = new
            if k >= 1 and _largest(history[-1]) <= STEP_TOL_SE:
                converged = True
                break
        params = _params(fit, theta)
        _, twin_rms = _replays(judged, params, plant, robot)
    except (SimulationError, ParameterError) as exc:
        if not history and isinstance(exc, SimulationError) and "runaway" in str(exc):
            raise CalibrationError(f"refused: the twin with the fitted parameters runs away on "
                                   f"the logged voltages ({exc}); nothing written") from None
        return _refused(fit, plant, t0, history, target, theta,
                        f"the twin failed on the way ({exc}); the analytic fit is kept")
    refused = _refusal(converged=converged, steps=len(history), sigma=fit.sigma,
                       analytic=analytic_rms, refined=twin_rms, held_out=bool(validate))
    if refused is not None:     # keep the analytic fit, and say why
        return _refused(fit, plant, t0, history, target, theta, refused,
                        twin_residual_rms=_mean_rms(analytic_rms),
                        refined_twin_residual_rms=_mean_rms(twin_rms))
    shift = {n: theta[n] - target[n] for n in fit.free}
    interval = {n: (lo + shift[n], hi + shift[n]) for n, (lo, hi) in fit.interval_95.items()}
    degs = ident.structural_degeneracies(has_currents=fit.log.has_currents,
                                         has_pose=fit.log.has_pose)
    combos = ident.combinations(params, theta, fit.std_error, held=fit.held,
                                fixed=set(fit.fixed), degeneracies=degs)
    refinement: dict[str, Any] = {
        "plant": plant, "method": "indirect inference (fixed point on the twin's logs)",
        "accepted": True, "reason": None, "steps": len(history),
        "analytic_estimate": dict(target),
        "last_step_std_errors": _largest(history[-1]),
        "judged_on": "held-out runs" if validate else "training runs",
        "correction_relative": {n: theta[n] / target[n] - 1.0 if target[n] else 0.0
                                for n in fit.free},
        "twin_residual_rms": _mean_rms(twin_rms),
        "analytic_twin_residual_rms": _mean_rms(analytic_rms),
        "wall_time_s": time.perf_counter() - t0}
    return dataclasses.replace(
        fit, params=params, estimate=theta, interval_95=interval, combinations=combos,
        poorly_determined=poorly_determined(fit.free, fit.std_error, theta, fit.at_bound),
        refinement=refinement, wall_time_s=fit.wall_time_s + refinement["wall_time_s"])


def _refused(fit: FitResult, plant: str, t0: float, history: list[dict[str, float]],
             target: dict[str, float], theta: dict[str, float], reason: str,
             **extra: Any) -> FitResult:
    refinement: dict[str, Any] = {
        "plant": plant, "method": "indirect inference (fixed point on the twin's logs)",
        "accepted": False, "reason": reason, "steps": len(history),
        "analytic_estimate": dict(target),
        "last_step_std_errors": _largest(history[-1]) if history else None,
        "refined_estimate": dict(theta), **extra,
        "wall_time_s": time.perf_counter() - t0}
    return dataclasses.replace(fit, refinement=refinement,
                               wall_time_s=fit.wall_time_s + refinement["wall_time_s"])


def _refusal(*, converged: bool, steps: int, sigma: dict[str, float],
             analytic: list[dict[str, float]], refined: list[dict[str, float]],
             held_out: bool) -> str | None:
    """Why the refinement is not taken (``None``: it is): the fixed point was not reached,
    or the twin with the refined parameters predicts the judged runs worse than with the
    analytic fit's (weighed as the fit weighs the signals, :data:`WORSE_TOLERANCE` slack)."""
    a, r = _weighted(analytic, sigma), _weighted(refined, sigma)
    runs = "held-out runs" if held_out else "log"
    if not (np.isfinite(r) and r <= a * (1.0 + WORSE_TOLERANCE)):
        return (f"the twin replays the {runs} worse with the refined parameters (weighted "
                f"residual {r:.3g} vs {a:.3g} with the analytic fit's)")
    if not converged:
        return (f"the fixed point was not reached in {steps} steps (the log determines the "
                "parameters too loosely for the twin's correction)")
    return None


def _largest(step: dict[str, float]) -> float:
    return max((v for v in step.values() if np.isfinite(v)), default=0.0)


def _params(fit: FitResult, values: dict[str, float]) -> RobotParams:
    try:
        return with_values(fit.params, values)
    except ParameterError as exc:
        raise ParameterError(f"refining on the twin gave parameters it refuses: {exc}") \
            from None


def fit_twin(log: RobotLog | Sequence[RobotLog], *, start: RobotParams = PAPER_PARAMS,
             fix: tuple[str, ...] = (), plant: str | None = "mujoco", steps: int = TWIN_STEPS,
             validate: Sequence[RobotLog] = (), robot: Any = None) -> FitResult:
    """The fit of ``log`` (one or more runs, :func:`~ddwmr_twin.calibration.fit.fit_log`),
    refined on the ``plant`` twin (:func:`refine_on_twin`) of ``robot`` (a user's robot;
    ``None``: the paper's); ``plant=None``: the analytic fit alone (refused if its own
    prediction of a run runs away). For a user's robot ``start`` is normally its derived
    design model (``robot.params``, with the motors given)."""
    fit = fit_log(log, start=start, fix=fix)
    if plant is None:
        check_no_runaway(fit)
        return fit
    return refine_on_twin(fit, plant=plant, steps=steps, validate=validate, robot=robot)


def check_no_runaway(fit: FitResult) -> None:
    """CalibrationError if the fitted model's prediction of a training run runs away (a
    wheel faster than the loop's runaway limit, or not finite)."""
    from ddwmr_twin.sim.divergence import RUNAWAY_WHEEL_SPEED_RAD_S

    for log, pred in zip(fit.logs or (fit.log,), fit.predictions or (fit.prediction,),
                         strict=True):
        for s in ("wheel_speed_right_rad_s", "wheel_speed_left_rad_s"):
            w = pred[s]
            if not np.all(np.isfinite(w)) or float(np.max(np.abs(w))) > RUNAWAY_WHEEL_SPEED_RAD_S:
                raise CalibrationError(f"refused: the fitted model runs away on run "
                                       f"{log.source or 'the log'!r} ({s} beyond "
                                       f"{RUNAWAY_WHEEL_SPEED_RAD_S:g} rad/s); nothing written")
