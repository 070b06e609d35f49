"""A study's figures: statistics over the samples, sensitivities (rank correlations,
:mod:`ddwmr_twin.studies.sensitivity`), the paper's values when the study ran one of the
paper's own set-ups (:mod:`ddwmr_twin.studies.paper`); JSON-ready (keys in
``docs/montecarlo.md``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from ddwmr_twin.io.json_out import jsonable
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.studies.paper import PAPER_STEP, paper_setup
from ddwmr_twin.studies.sample import AXES, STEP_KEYS, SampleOutcome
from ddwmr_twin.studies.sensitivity import N_RESAMPLES, rank_correlations

__all__ = ["PAPER_STEP", "StudyLike", "summarize", "with_series", "envelopes",
           "WORST_TRACKING", "WORST_STEP", "SENSITIVITY_METHOD"]

WORST_TRACKING = ("the first diverged sample, else the one with the largest RRMSE X + Y + θ")
WORST_STEP = ("the first diverged sample, else the one whose peak ν or peak ω per volt is "
              "farthest (relatively) from the nominal's")
SENSITIVITY_METHOD = (f"Spearman rank correlation ρ of each parameter's factor with the output "
                      f"across the finished samples; two-sided permutation p ({N_RESAMPLES} "
                      f"shuffles), Bonferroni-adjusted over the parameters")


class StudyLike(Protocol):
    """What :func:`summarize` reads of a study (:class:`~ddwmr_twin.studies.runner.StudyResult`)."""

    scenario: Scenario
    plant: str
    spec: UncertaintySpec
    nominal: SampleOutcome
    outcomes: tuple[SampleOutcome, ...]
    wall_time_s: float
    workers: int | None

    @property
    def tracking(self) -> bool: ...


def _f(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def _stats(nominal: float | None, values: Sequence[float], *, full: bool) -> dict[str, Any]:
    vals = np.array([v for v in values if v is not None and math.isfinite(v)], float)
    out: dict[str, Any] = {"nominal": _f(nominal)}
    if vals.size == 0:
        keys = ("min", "median", "p95", "max") if full else ("min", "max")
        out.update({k: None for k in keys})
        return out
    out["min"] = float(vals.min())
    if full:
        out["median"] = float(np.median(vals))
        out["p95"] = float(np.percentile(vals, 95.0))
    out["max"] = float(vals.max())
    return out


def summarize(study: StudyLike, *, per_sample: bool = True) -> dict[str, Any]:
    """The study's figures, JSON-ready (non-finite numbers as ``None``)."""
    sp = study.spec
    outs = study.outcomes
    n = len(outs)
    stable = [o for o in outs if o.stable]
    ok = [o for o in outs if o.metrics is not None]  # neither diverged nor failed
    nm = study.nominal.metrics or {}
    names = sp.dimension_names
    out: dict[str, Any] = {
        "scenario": study.scenario.name,
        "plant": study.plant,
        "mode": study.scenario.mode,
        "samples": n,
        "seed": sp.seed,
        "spread": sp.spread,
        "distribution": sp.distribution,
        "sampler": sp.sampler,
        "parameters": list(sp.parameters),
        "chassis": sp.chassis,
        "payload_kg": sp.payload_kg,
        "max_final_error_m": sp.max_final_error_m,
        "nominal_stable": study.nominal.stable,
        "nominal_failed": study.nominal.failed,
        "stable_fraction": len(stable) / n if n else None,
        "unstable_samples": [o.index for o in outs if not o.stable and not o.failed],
        "diverged_samples": [o.index for o in outs if o.diverged],
        "failed_samples": [o.index for o in outs if o.failed],
    }
    fac = np.array([[o.factors[d] for d in names] for o in ok], float).reshape(len(ok),
                                                                                len(names))
    worst: int | None = None
    if study.tracking:
        rr = {a: [o.metrics["rrmse_percent"][a] for o in ok] for a in AXES}  # type: ignore[index]
        nom = nm.get("rrmse_percent", {})
        out["rrmse_percent"] = {a: _stats(nom.get(a), rr[a], full=True) for a in AXES}
        fe = [o.metrics["final_error"]["position_m"] for o in ok]  # type: ignore[index]
        out["final_position_error_m"] = _stats(
            nm.get("final_error", {}).get("position_m"), fe, full=True)
        per_axis = {}
        for a in AXES:
            vals = np.array(rr[a], float)
            per_axis[a] = ok[int(np.nanargmax(vals))].index if vals.size and \
                np.isfinite(vals).any() else None
        out["worst_sample_per_axis"] = per_axis
        diverged = [o.index for o in outs if o.diverged]
        if diverged:
            worst = diverged[0]
        elif ok:
            score = np.nansum(np.array([rr[a] for a in AXES], float), axis=0)
            worst = ok[int(np.argmax(score))].index
        out["worst_sample_criterion"] = WORST_TRACKING
        out["sensitivity"] = {a: rank_correlations(names, fac, np.array(rr[a], float),
                                                   seed=sp.seed) for a in AXES}
    else:
        nsr = nm.get("step_response", {})
        sr = {key: [o.metrics["step_response"][key] for o in ok]  # type: ignore[index]
              for key in STEP_KEYS}
        out["step_response"] = {key: _stats(nsr.get(key), sr[key], full=False)
                                for key in STEP_KEYS}
        out["step_voltage_v"] = _f(nsr.get("step_voltage_v"))
        diverged = [o.index for o in outs if o.diverged]
        if diverged:
            worst = diverged[0]
        elif ok and nsr:
            dev = np.maximum(np.abs(np.array(sr["v_peak"]) / nsr["v_peak"] - 1.0),
                             np.abs(np.array(sr["omega_peak"]) / nsr["omega_peak"] - 1.0))
            worst = ok[int(np.argmax(dev))].index
        out["worst_sample_criterion"] = WORST_STEP
        out["sensitivity"] = {key: rank_correlations(names, fac, np.array(sr[key], float),
                                                     seed=sp.seed)
                              for key in ("v_peak", "omega_peak")}
    out["worst_sample"] = worst
    out["sensitivity_method"] = SENSITIVITY_METHOD
    paper = paper_setup(study.scenario)
    if paper is not None:
        out["paper"] = paper
    out["wall_time_s"] = float(study.wall_time_s)
    out["workers"] = study.workers
    if per_sample:
        out["per_sample"] = [_sample_row(o, study.tracking) for o in outs]
    return jsonable(out)


def _sample_row(o: SampleOutcome, tracking: bool) -> dict[str, Any]:
    row: dict[str, Any] = {"sample": o.index, "stable": o.stable, "diverged": o.diverged,
                           "failed": o.failed}
    if o.error is not None:
        row["error"] = o.error
    if o.metrics is not None:
        if tracking:
            row["rrmse_percent"] = o.metrics["rrmse_percent"]
            row["final_position_error_m"] = o.metrics["final_error"]["position_m"]
        else:
            row["step_response"] = o.metrics["step_response"]
        row["max_abs_voltage_v"] = o.metrics["max_abs_voltage_v"]
    row["factors"] = o.factors
    row["wall_time_s"] = o.wall_time_s
    return row


def with_series(study: StudyLike) -> list[SampleOutcome]:
    return [o for o in study.outcomes if o.series is not None]

def envelopes(study: StudyLike) -> dict[str, dict[str, np.ndarray]]:
    """Min and max across the (non-diverged) samples at each decimated instant.

    Returns ``{"time_s": {"t": t}, "nu": {"min", "max"}, "omega": …, "voltage_right": …,
    "voltage_left": …}`` with arrays of shape (n,) in SI units ([m/s], [rad/s], [V]).
    Empty if the study kept no series.
    """
    outs = with_series(study)
    if not outs:
        return {}
    t = outs[0].series.time_s  # type: ignore[union-attr]
    out: dict[str, dict[str, np.ndarray]] = {"time_s": {"t": t}}
    getters = {"nu": lambda s: s.nu_m_s, "omega": lambda s: s.omega_rad_s,
               "voltage_right": lambda s: s.voltage_v[:, 0],
               "voltage_left": lambda s: s.voltage_v[:, 1]}
    for key, get in getters.items():
        stack = np.vstack([get(o.series) for o in outs])
        out[key] = {"min": stack.min(axis=0), "max": stack.max(axis=0)}
    return out
