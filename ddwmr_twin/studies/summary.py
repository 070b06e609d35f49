"""A study's figures: statistics over the samples, sensitivities, the paper's reference
values; JSON-ready (keys in ``docs/montecarlo.md``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from ddwmr_twin.io.json_out import jsonable
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.studies.sample import AXES, STEP_KEYS, SampleOutcome

__all__ = ["PAPER_TRACKING_RRMSE", "PAPER_STEP", "StudyLike", "summarize", "with_series",
           "envelopes"]

PAPER_TRACKING_RRMSE: dict[str, dict[str, float]] = {
    "circle": {"x": 7.2, "y": 7.46, "theta": 3.61},
    "eight": {"x": 5.25, "y": 8.19, "theta": 2.83},
}
"""The paper's nominal RRMSE [%] (§4.1) by reference type: circle (eq. 24), eight (eq. 26)."""

PAPER_STEP: dict[str, dict[str, float]] = {
    "v": {"nominal": 0.0317, "min": 0.0271, "max": 0.0372},
    "omega": {"nominal": 0.159, "min": 0.138, "max": 0.186},
}
"""The paper's Fig. 12 family: ν [m/s per V] and ω [rad/s per V] from u_aR, nominal and range
over the uncertain samples (§4.2)."""

_MIN_SENSITIVITY_SAMPLES = 8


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


def _correlations(names: Sequence[str], factors: np.ndarray, values: np.ndarray,
                  top: int = 5) -> list[dict[str, Any]]:
    """Pearson correlation of each factor with ``values`` across samples, strongest first."""
    if values.size < _MIN_SENSITIVITY_SAMPLES or np.ptp(values) == 0.0:
        return []
    out = []
    for j, name in enumerate(names):
        col = factors[:, j]
        if np.ptp(col) == 0.0:
            continue
        r = float(np.corrcoef(col, values)[0, 1])
        if math.isfinite(r):
            out.append({"parameter": name, "correlation": r})
    out.sort(key=lambda d: -abs(d["correlation"]))
    return out[:top]


def _paper_reference(scenario: Scenario) -> dict[str, Any] | None:
    if scenario.mode == "tracking":
        kind = scenario.reference_spec.get("type")
        if kind in PAPER_TRACKING_RRMSE:
            return {"reference": kind, "rrmse_percent": PAPER_TRACKING_RRMSE[kind]}
        return None
    prof = scenario.voltage_profile
    if (isinstance(prof, tuple) and prof and prof[0].voltage_v[0] != 0.0
            and prof[0].voltage_v[1] == 0.0):
        return {"figure": "Fig. 12 (u_aR step)", "step_response": PAPER_STEP}
    return None


def summarize(study: StudyLike, *, per_sample: bool = True) -> dict[str, Any]:
    """The study's figures, JSON-ready (non-finite numbers as ``None``)."""
    sp = study.spec
    outs = study.outcomes
    n = len(outs)
    stable = [o for o in outs if o.stable]
    ok = [o for o in outs if not o.diverged]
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
        "stable_fraction": len(stable) / n if n else None,
        "unstable_samples": [o.index for o in outs if not o.stable],
        "diverged_samples": [o.index for o in outs if o.diverged],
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
        out["sensitivity"] = {a: _correlations(names, fac, np.array(rr[a], float))
                              for a in AXES} if ok else {}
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
        out["sensitivity"] = {key: _correlations(names, fac, np.array(sr[key], float))
                              for key in ("v_peak", "omega_peak")} if ok else {}
    out["worst_sample"] = worst
    paper = _paper_reference(study.scenario)
    if paper is not None:
        out["paper"] = paper
    out["wall_time_s"] = float(study.wall_time_s)
    out["workers"] = study.workers
    if per_sample:
        out["per_sample"] = [_sample_row(o, study.tracking) for o in outs]
    return jsonable(out)


def _sample_row(o: SampleOutcome, tracking: bool) -> dict[str, Any]:
    row: dict[str, Any] = {"sample": o.index, "stable": o.stable, "diverged": o.diverged}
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
