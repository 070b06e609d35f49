"""A fit as data: the ``fit.json`` layout and the ``[parameters]`` table of ``fitted.toml``.

``fit.json`` (strict JSON, docs/calibration.md):

- ``parameters``: every key of a scenario's ``[parameters]`` table in its layout (chassis
  keys; ``right`` / ``left`` / ``contact`` tables), fitted or held;
- ``status``: the same layout, ``"fitted"``, ``"fixed"`` (``--fix``), ``"held: why"`` (a
  degeneracy the log leaves open) or ``"held"`` (never fitted);
- ``intervals_95``, ``std_errors``: the same layout, for the fitted keys;
- ``combinations``: what the log determines where single parameters are not;
- ``residual_rms``: per signal, RMS of model − log at the fit and at the start;
- ``measurement``: the wheel-speed averaging window and the initial pose found;
- ``identifiability``: held parameters and why, poorly determined ones, the Jacobian's
  condition number, the correlation matrix of the fitted parameters;
- ``refinement``: how the refinement on the MuJoCo twin moved the analytic fit (``null``
  without): accepted (or refused, and why), steps, the analytic estimate, the relative
  corrections, the last step in standard errors, the twin's residual RMS against the log per
  signal;
- ``runs`` (every training run), ``read`` (what was read of each file), ``at_bound`` (fitted
  names at a bound: a friction or delay of 0), ``baseline`` (the kS/kV/kA model of each side
  fitted to the same runs), ``validation`` (per held-out run, the twin's differences as
  ``replay``'s and the baseline's), ``warnings`` (one line each: misfit, refused refinement)
  and ``misfit`` (their figures);
- ``log``, ``optimizer``, ``wall_time_s``.
"""

from __future__ import annotations

from typing import Any

from ddwmr_twin.calibration.fit import FitResult
from ddwmr_twin.calibration.intervals import Z95
from ddwmr_twin.calibration.model import SIGNAL_UNITS
from ddwmr_twin.calibration.parameters import (
    FIT_NAMES,
    NATURAL_ZERO,
    UNITS,
    parameters_table,
    side_keys,
    top_keys,
)
from ddwmr_twin.model.names import SIDES

__all__ = ["fit_json", "fit_status", "nested", "fitted_toml_table", "warning_lines"]


def nested(values: dict[str, Any]) -> dict[str, Any]:
    """Names → values as the ``[parameters]`` nesting (``right.x`` under ``right``)."""
    out: dict[str, Any] = {}
    for name, v in values.items():
        side, _, key = name.rpartition(".")
        if side:
            out.setdefault(side, {})[key] = v
        else:
            out[key] = v
    return out


def fit_status(result: FitResult) -> dict[str, str]:
    """Name → status of every parameter of the ``[parameters]`` layout (flat names)."""
    out: dict[str, str] = {}
    names = list(top_keys()) + [f"{s}.{k}" for s in SIDES for k in side_keys()]
    for n in names:
        if n in result.at_bound:
            bound = result.at_bound[n]
            out[n] = f"at its {bound} bound" + (" (0: the log shows none)" if bound == "lower"
                                                and n.endswith(NATURAL_ZERO) else "")
        elif n in result.free:
            out[n] = "fitted"
        elif n in result.fixed:
            out[n] = "fixed (--fix)"
        elif n in result.held:
            out[n] = f"held: {result.held[n]}"
        elif n.endswith(".gear_efficiency"):
            out[n] = ("held: only the products K_t·η_G and η_G·B_m enter the model "
                      "(see combinations)")
        else:
            out[n] = "held (not fitted)" if n not in FIT_NAMES else "held"
    return out


def warning_lines(result: FitResult) -> list[str]:
    """Every warning of the fit, one line each: misfits, a refused refinement."""
    lines = [w["message"] for w in result.warnings]
    ref = result.refinement
    if ref is not None and not ref["accepted"]:
        lines.append(f"not refined on the {ref['plant']} twin: {ref['reason']}; the values are "
                     "the analytic model's fit")
    return lines


def fit_json(result: FitResult, *, validation: list[dict[str, Any]] | None = None,
             notes: tuple[str, ...] = ()) -> dict[str, Any]:
    """The whole fit, JSON-ready (layout in the module docstring); ``validation``: the
    held-out runs (:func:`~ddwmr_twin.calibration.validate.validate_runs`)."""
    log = result.log
    table = parameters_table(result.params)
    status = fit_status(result)
    st = nested(status)
    st["contact"] = {k: "held (not fitted)" for k in table["contact"]}
    pose = None
    if result.initial_pose is not None:
        pose = dict(zip(("x_m", "y_m", "theta_rad"), result.initial_pose, strict=True))
    return {
        "log": {"path": log.source, "samples": log.n_samples, "duration_s": log.duration_s,
                "sample_interval_s": log.sample_interval_s,
                "signals": list(result.residual_rms)},
        "parameters": table,
        "status": st,
        "intervals_95": nested({n: list(v) for n, v in result.interval_95.items()}),
        "std_errors": nested(result.std_error),
        "start": nested({n: result.start_value(n) for n in result.free}),
        "combinations": result.combinations,
        "residual_rms": {s: {**v, "unit": SIGNAL_UNITS[s]}
                         for s, v in result.residual_rms.items()},
        "measurement": {
            "wheel_speed_window_s": result.window_s,
            "wheel_speed_window_interval_95_s": [result.window_s - Z95 * result.window_std_s,
                                                 result.window_s + Z95 * result.window_std_s],
            "initial_pose": pose},
        "identifiability": {
            "held": dict(result.held), "fixed": list(result.fixed),
            "poorly_determined": list(result.poorly_determined),
            "condition_number": result.condition_number,
            "covariance_bandwidth_samples": result.bandwidth,
            "correlation": {"names": list(result.free),
                            "matrix": result.correlation.tolist()}},
        "units": {n: UNITS[n.rpartition(".")[2]] for n in result.free},
        "refinement": result.refinement,
        "runs": [{"path": lg.source, "samples": lg.n_samples, "duration_s": lg.duration_s}
                 for lg in (result.logs or (log,))],
        "read": list(notes),
        "at_bound": dict(result.at_bound),
        "baseline": result.baseline.as_json() if result.baseline is not None else None,
        "validation": validation or [],
        "warnings": warning_lines(result),
        "misfit": list(result.warnings),
        "optimizer": result.optimizer,
        "wall_time_s": result.wall_time_s,
    }


def fitted_toml_table(result: FitResult) -> dict[str, Any]:
    """The ``[parameters]`` table of ``fitted.toml`` (every key; no current limit: left
    out)."""
    return parameters_table(result.params)
