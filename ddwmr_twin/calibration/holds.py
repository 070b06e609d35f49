"""What a log cannot determine: the parameters a fit holds instead of fitting, and those at a
bound (:mod:`ddwmr_twin.calibration.fit` describes the rules)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddwmr_twin.calibration.intervals import Z95, sandwich_covariance
from ddwmr_twin.calibration.parameters import ABSENT_ZERO, NATURAL_ZERO, value_of
from ddwmr_twin.calibration.problem import Problem

__all__ = ["UNDETERMINED_REL", "PREHOLD_REL", "AT_ZERO", "UNRESOLVED_TAU_SAMPLES",
           "bound_state", "undetermined", "prehold", "Columns"]

UNDETERMINED_REL = 1.0
"""A parameter whose 95 % half-width exceeds this fraction of its value is not determined by
the log: it is held at its start and the fit repeated."""

AT_ZERO = 1e-5
"""A parameter within this fraction of its scale of its lower bound is at it (a friction or
delay that small is 0: it is reported as 0, at its bound)."""


UNRESOLVED_TAU_SAMPLES = 1e-3
"""An inductance the log cannot resolve (its fit ran to the lower bound: the log wants an
electrical time constant below what a sample shows) is held at L = R·h·this, an electrical
time constant of a thousandth of a sample h: the current then lags the voltage by 1e-3 of a
sample, below any log's resolution. (It was h/10 before: on a 5 ms real drivetrain log, whose
fit ran to L's bound, that lag alone raised the twin's wheel-speed RMS by 0.2 %, above the
kS/kV/kA baseline's, docs/calibration.md; every motor model integrates the current exactly
over a step, so a small time constant costs no stability.)"""

PREHOLD_REL = 10.0
"""Before the fit, a parameter whose 95 % interval at the start (the start's residual as the
noise) is wider than this many times its value is held: the log clearly does not determine
it, and a fit along such a direction only crawls."""


def prehold(prob: Problem, start_values: dict[str, float],
             sigma: dict[str, float] | None) -> dict[str, tuple[str, float]]:
    """What the log clearly does not determine, judged at the start (:data:`PREHOLD_REL`):
    a forward-difference Jacobian there, and the hold rule of :func:`undetermined`. A viscous
    friction is not judged there: its start may be its natural scale (a value the log shows
    nothing of yet, :func:`~ddwmr_twin.calibration.start.mechanical_start`), whose relative
    width says nothing; the converged fit judges it."""
    if sigma is not None:
        prob.sigma = {s: float(sigma[s]) for s in prob.names}
    lo, hi = prob.bounds()
    theta = np.clip(prob.theta0(start_values), lo, hi)
    f0 = prob(theta)
    jac = np.empty((f0.size, theta.size))
    for k in range(theta.size):
        step = 1e-6 * max(1.0, abs(theta[k]))
        if theta[k] + step > hi[k]:
            step = -step
        t = theta.copy()
        t[k] += step
        jac[:, k] = (prob(t) - f0) / step

    class _Start:
        pass

    res = _Start()
    res.jac, res.fun = jac, f0
    out = undetermined(prob, theta, res, prob.design_factor(), start_values, zeros=False,
                        threshold=PREHOLD_REL, bounds_too=False, natural_zero_too=False)
    return {n: (why.replace("95 % interval", "95 % interval at the start"), v)
            for n, (why, v) in out.items()}


class Columns:
    """A least-squares result with some of its parameters (columns) taken out."""

    def __init__(self, res: Any, keep: list[int]) -> None:
        self.jac = res.jac[:, keep]
        self.fun, self.status, self.message, self.cost = res.fun, res.status, res.message, \
            res.cost


def bound_state(prob: Problem, theta: np.ndarray) -> dict[str, str]:
    """Free names at a bound: ``"lower"`` (natural 0 or the artificial 1e-6 of the start) or
    ``"upper"``."""
    lo, hi = prob.bounds()
    out = {}
    for k, n in enumerate(prob.free):
        span = max(abs(hi[k]), 1.0) if np.isfinite(hi[k]) else 1.0
        if theta[k] <= lo[k] + AT_ZERO * max(1.0, abs(lo[k])):
            out[n] = "lower"
        elif np.isfinite(hi[k]) and theta[k] >= hi[k] - 1e-9 * span:
            out[n] = "upper"
    return out


def undetermined(prob: Problem, theta: np.ndarray, res: Any, factor: np.ndarray,
                  start_values: dict[str, float], *, zeros: bool,
                  threshold: float = UNDETERMINED_REL, bounds_too: bool = True,
                  natural_zero_too: bool = True) -> dict[str, tuple[str, float]]:
    """Free names the log does not determine → (why, the value to hold them at): those at an
    artificial bound, then, one at a time, the one with the widest relative 95 % interval while it
    is wider than ±:data:`UNDETERMINED_REL` (its covariance recomputed without the ones already
    taken: of a degenerate pair, one is held and the other then determined; a friction or delay at
    its lower bound 0 is left out of it, as out of the fit's final one). Held at their start, but an
    inductance the log cannot resolve at L = R·h· :data:`UNRESOLVED_TAU_SAMPLES` (an electrical time
    constant far below a sample). With ``zeros`` (the converged fit), also a dry friction or delay
    whose 95 % interval reaches 0, at 0 (an effect that may be absent,
    :data:`~ddwmr_twin.calibration.parameters.ABSENT_ZERO`; a viscous friction, always there, is
    judged by the width like the rest)."""
    out: dict[str, tuple[str, float]] = {}
    bounds = bound_state(prob, theta)
    nf = len(prob.free)
    h = prob.ts

    def hold(n: str, why: str) -> None:
        if n.endswith(".inductance_h"):
            r = value_of(prob.unpack(theta)[0], n.replace("inductance_h", "resistance_ohm"))
            lo = r * h * UNRESOLVED_TAU_SAMPLES
            out[n] = (f"{why}: the electrical time constant is below what the log resolves "
                      f"(a sample is {1e3 * h:.3g} ms); held at L = R·h/"
                      f"{1 / UNRESOLVED_TAU_SAMPLES:.0f} = {lo:.4g} H", lo)
        else:
            out[n] = (f"{why}; held at its start", start_values[n])

    for n in prob.free:
        key = n.rpartition(".")[2]
        where = bounds.get(n) if bounds_too else None
        if where is not None and not (where == "lower" and key in NATURAL_ZERO):
            hold(n, f"the log does not determine it (the fit ran to its {where} bound)")
    nuisance = list(range(nf, res.jac.shape[1]))
    cov, _, _ = sandwich_covariance(res.jac, res.fun, prob.rows, prob.n_rows,
                                    design=res.jac * factor[:, None])
    for k, n in enumerate(prob.free):
        key = n.rpartition(".")[2]
        value = float(theta[k] * prob.scale[k])
        if zeros and key in ABSENT_ZERO and n not in out and value > 0.0 \
                and bounds.get(n) is None:
            var = cov[k, k]
            se = math.sqrt(var) * prob.scale[k] if np.isfinite(var) and var >= 0 else math.inf
            if not Z95 * se < value:         # its 95 % interval reaches 0: none shown
                what = {"viscous_friction_nms": "viscous friction",
                        "coulomb_friction_nm": "dry friction",
                        "input_delay_s": "input delay"}[key]
                out[n] = (f"the log shows no {what} (its 95 % interval reaches 0); held at 0",
                          0.0)
    # a friction or delay at 0 (its lower bound) stays out of the covariance the widths are
    # judged by, as the fit's final covariance leaves it out: an active bound is no interior
    # optimum for the sandwich, and its spurious width spreads to what it is confounded with
    # (a delay at 0 gave the car's inductance ±131 % instead of ±3 %: both lag the current)
    at_zero = {n for n in prob.free
               if n.rpartition(".")[2] in NATURAL_ZERO and bounds.get(n) == "lower"}
    keep = [k for k, n in enumerate(prob.free) if n not in out and n not in at_zero]
    while keep:
        cols = keep + nuisance
        jac = res.jac[:, cols]
        cov, _, _ = sandwich_covariance(jac, res.fun, prob.rows, prob.n_rows,
                                        design=jac * factor[:, None])
        worst, worst_rel = None, threshold
        for j, k in enumerate(keep):
            n = prob.free[k]
            if n.rpartition(".")[2] in ABSENT_ZERO:
                continue                 # none: judged by the rule above
            if not natural_zero_too and n.rpartition(".")[2] in NATURAL_ZERO:
                continue                 # a start at its natural scale has no relative width
            var = cov[j, j]
            se = math.sqrt(var) * prob.scale[k] if np.isfinite(var) and var >= 0 else math.inf
            rel = Z95 * se / max(abs(theta[k] * prob.scale[k]), 1e-300)
            if rel > worst_rel:
                worst, worst_rel = k, rel
        if worst is None:
            break
        n = prob.free[worst]
        width = "infinite" if not math.isfinite(worst_rel) else f"±{100 * worst_rel:.0f} %"
        hold(n, f"the log does not determine it (95 % interval {width} of its value)")
        keep.remove(worst)
    return out


