"""A fair comparison of controllers: one scenario, each controller in turn.

Every controller runs the same scenario — plant, sensor chain (and its noise seed), faults,
duration — designed on the same design model; with samples, every controller meets the same
seeded plant samples (sample k depends only on (seed, k), its sensor-noise seed on (sensor
seed, k)), so a difference between two rows is the controllers' and nothing else's.

Per controller the figures are the metrics keys of a single run
(:func:`~ddwmr_twin.sim.metrics.scenario_metrics`) plus

- ``max_error.{position_m,theta_rad}``: the largest errors over the whole run;
- ``voltage_saturation_s`` / ``voltage_saturation_fraction``: time (and share of the run)
  with either applied terminal voltage at the supply limit (|u| ≥ (1 − 10⁻⁶) U_supply of the
  plant), the voltage of sample k held over [t_k, t_k+1);
- with faults, ``fault_peak_position_m`` (the largest position error after any fault
  event) and ``fault_recovery_s`` (the longest time back into the settle band after an
  event; ``null`` if the robot never got back), from ``faults.events``;
- ``controller_update_s.{median,mean,p95,max}``: wall-clock time of one ``update`` call [s]
  (not reproducible bit for bit, like ``wall_time_s``; an MPC that solves every few periods
  has a median of a held period and a mean of its average cost).

With samples, ``samples.{figure}.{min,median,p95,max}`` spread over the stable samples, for
the figures of :data:`SPREAD_FIGURES`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin.errors import ScenarioError, SimulationError
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.metrics import heading_error, scenario_metrics
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.studies.sample import is_stable, sample_scenario

__all__ = ["DEFAULT_CONTROLLERS", "SPREAD_FIGURES", "ControllerComparison", "with_controller",
           "comparison_metrics", "compare_sample", "compare_controllers", "figure", "label_of"]

DEFAULT_CONTROLLERS = ("paper", "kanayama", "mpc")
SATURATION_RTOL = 1e-6
"""A voltage within this fraction of the supply counts as saturated [-]."""

SPREAD_FIGURES: tuple[tuple[str, str], ...] = (
    ("rmse.position_m", "position RMSE [m]"),
    ("max_error.position_m", "position max [m]"),
    ("rmse.theta_rad", "heading RMSE [rad]"),
    ("max_error.theta_rad", "heading max [rad]"),
    ("rrmse_percent.x", "RRMSE X [%]"),
    ("rrmse_percent.y", "RRMSE Y [%]"),
    ("rrmse_percent.theta", "RRMSE θ [%]"),
    ("settling_time_s", "settling time [s]"),
    ("steady_rmse.position_m", "steady position RMSE [m]"),
    ("steady_max.position_m", "steady position max [m]"),
    ("steady_rmse.theta_rad", "steady heading RMSE [rad]"),
    ("fault_peak_position_m", "fault: peak position error [m]"),
    ("fault_recovery_s", "fault: recovery time [s]"),
    ("electrical_energy_j", "energy ∫u·i dt [J]"),
    ("voltage_saturation_s", "time in voltage saturation [s]"),
    ("controller_update_s.mean", "compute per update, mean [s]"),
    ("controller_update_s.max", "compute per update, max [s]"),
)
"""(dotted key, label) of the figures of the table and of the sample spread."""


def figure(metrics: dict[str, Any] | None, key: str) -> float | None:
    """The figure at dotted ``key`` of ``metrics`` (``None`` if absent or not finite)."""
    v: Any = metrics
    for part in key.split("."):
        if not isinstance(v, dict) or part not in v:
            return None
        v = v[part]
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) \
        and math.isfinite(v) else None


def label_of(type_text: str) -> str:
    """A short name of a controller type for tables and recordings: the built-in name, else
    ``Class`` (of ``module:Class`` or ``file.py:Class``)."""
    return type_text.rpartition(":")[2] if ":" in type_text else type_text


def with_controller(scenario: Scenario, type_text: str) -> Scenario:
    """``scenario`` run by the controller ``type_text``; the scenario's
    ``[controller.options]`` go with it only if it is the scenario's own type."""
    cfg = scenario.controller
    options = cfg.options if type_text == cfg.type else {}
    return scenario.with_changes(controller=dataclasses.replace(cfg, type=type_text,
                                                                options=options))


def _update_stats(result: SimulationResult) -> dict[str, float | None]:
    t = result.info.get("controller_update_s")
    if t is None or np.size(t) == 0:
        return {"median": None, "mean": None, "p95": None, "max": None}
    t = np.asarray(t, float)
    return {"median": float(np.median(t)), "mean": float(t.mean()),
            "p95": float(np.percentile(t, 95.0)), "max": float(t.max())}


def comparison_metrics(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """The metrics of a single run plus the comparison's figures (module docstring)."""
    m = scenario_metrics(scenario, result)
    if result.mode == "tracking":
        ep = np.hypot(result.x_m - result.x_ref_m, result.y_m - result.y_ref_m)
        et = np.abs(heading_error(result))     # modulo π where it drives backwards
        m["max_error"] = {"position_m": float(ep.max()), "theta_rad": float(et.max())}
    params = result.info.get("params") or scenario.params
    limit = (1.0 - SATURATION_RTOL) * float(params.supply_voltage_v)
    held = np.abs(result.voltage_v[:-1]) >= limit
    ts = 1.0 / result.control_rate_hz
    sat = int(np.count_nonzero(held.any(axis=1)))
    m["voltage_saturation_s"] = sat * ts
    m["voltage_saturation_fraction"] = sat / max(1, held.shape[0])
    events = (m.get("faults") or {}).get("events") or []
    if events:
        m["fault_peak_position_m"] = max(e["peak_position_error_m"] for e in events)
        rec = [e["recovery_time_s"] for e in events]
        m["fault_recovery_s"] = None if any(r is None for r in rec) else max(rec)
    m["controller_update_s"] = _update_stats(result)
    return m


def compare_sample(scenario: Scenario, spec: UncertaintySpec | None, k: int | None, *,
                   plant: str | None = None, keep_result: bool = False,
                   capture_rate_hz: float | None = None) -> dict[str, Any]:
    """The work unit of a comparison: ``scenario`` (with its controller) on sample k of
    ``spec`` (``None``: the nominal plant), picklable in and out.

    Returns ``{"index", "diverged", "error", "stable", "metrics", "result"}``; ``result`` is
    the full :class:`SimulationResult` only with ``keep_result`` (with MuJoCo's own state at
    ``capture_rate_hz`` [Hz] if given: what a recording draws). A divergence is reported,
    anything else (a ControllerError: a faulty controller) propagates.
    """
    params = None if k is None or spec is None else spec.sample_params(scenario.params, k)
    sc = scenario if k is None else sample_scenario(scenario, k)
    try:
        result = run(sc, plant=plant, params=params, time_controller=True,
                     capture_rate_hz=capture_rate_hz if keep_result else None)
    except SimulationError as exc:
        return {"index": k, "diverged": True, "error": str(exc), "stable": False,
                "metrics": None, "result": None}
    m = comparison_metrics(scenario, result)
    stable = is_stable(scenario, spec, m) if spec is not None else True
    return {"index": k, "diverged": False, "error": None, "stable": stable, "metrics": m,
            "result": result if keep_result else None}


@dataclass(frozen=True, kw_only=True, eq=False)
class ControllerComparison:
    """A finished comparison.

    Attributes:
        scenario: the scenario as given (its controller is replaced in turn).
        plant: plant name.
        controllers: the controller types, in the order asked.
        nominal: per type, the nominal run's outcome (:func:`compare_sample`, with its
            result).
        samples: per type, the sample outcomes in sample order (``None``: no samples).
        spec: the uncertainty of the samples (``None``: none).
        wall_time_s: wall-clock time of the whole comparison [s].
    """

    scenario: Scenario
    plant: str
    controllers: tuple[str, ...]
    nominal: dict[str, dict[str, Any]]
    samples: dict[str, list[dict[str, Any]]] | None
    spec: UncertaintySpec | None
    wall_time_s: float

    def labels(self) -> dict[str, str]:
        """Short, unique names of the controllers (type → label)."""
        out: dict[str, str] = {}
        for t in self.controllers:
            base = label_of(t)
            name, i = base, 2
            while name in out.values():
                name, i = f"{base}_{i}", i + 1
            out[t] = name
        return out

    def results(self) -> list[SimulationResult]:
        """The nominal runs that did not diverge, each labelled by its controller (its
        ``plant`` field holds the label, so the sinks draw one robot per controller)."""
        labels = self.labels()
        return [dataclasses.replace(o["result"], plant=labels[t])
                for t, o in self.nominal.items() if o["result"] is not None]

    def summary(self) -> dict[str, Any]:
        """JSON-ready: ``{"scenario", "plant", "controllers": {label: metrics}, ...}``."""
        labels = self.labels()
        out: dict[str, Any] = {"scenario": self.scenario.name, "plant": self.plant,
                               "wall_time_s": self.wall_time_s, "controllers": {}}
        if self.spec is not None:
            out.update({"samples": self.spec.samples, "seed": self.spec.seed,
                        "spread": self.spec.spread, "distribution": self.spec.distribution,
                        "sampler": self.spec.sampler})
        for t in self.controllers:
            o = self.nominal[t]
            entry: dict[str, Any] = dict(o["metrics"]) if o["metrics"] is not None else {
                "scenario": self.scenario.name, "plant": self.plant}
            entry["controller"] = t
            entry["diverged"] = o["diverged"]
            if o["error"]:
                entry["error"] = o["error"]
            if self.samples is not None:
                entry["samples"] = _spread(self.samples[t])
            out["controllers"][labels[t]] = entry
        return out


def _spread(outcomes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    stable = [o for o in outcomes if o["stable"]]
    out: dict[str, Any] = {
        "stable_fraction": len(stable) / len(outcomes) if outcomes else None,
        "unstable_samples": [o["index"] for o in outcomes if not o["stable"]],
        "diverged_samples": [o["index"] for o in outcomes if o["diverged"]],
    }
    for key, _ in SPREAD_FIGURES:
        vals = np.array([v for o in stable if (v := figure(o["metrics"], key)) is not None])
        out[key] = ({"min": None, "median": None, "p95": None, "max": None} if vals.size == 0
                    else {"min": float(vals.min()), "median": float(np.median(vals)),
                          "p95": float(np.percentile(vals, 95.0)), "max": float(vals.max())})
    return out


def compare_controllers(scenario: Scenario, controllers: Sequence[str] = DEFAULT_CONTROLLERS,
                        *, plant: str | None = None, spec: UncertaintySpec | None = None,
                        executor: Any = None, progress: Any = None,
                        capture_rate_hz: float | None = None) -> ControllerComparison:
    """Run ``scenario`` under each controller (and, with ``spec``, on its N plant samples).

    Args:
        scenario: a tracking scenario.
        controllers: controller types (``paper``, ``kanayama``, ``mpc``, ``module:Class``,
            ``file.py:Class``), each once.
        plant: plant override (``"mujoco"`` or ``"analytic"``).
        spec: the plant samples (``None``: the nominal plant only).
        executor: a :class:`concurrent.futures.Executor` (``None``: in this process).
        progress: called with no argument after each run (e.g. a progress bar's update).
        capture_rate_hz: keep the MuJoCo plant's own state of the nominal runs at this rate
            [Hz] (for a recording; ``None``: none).

    Raises:
        ScenarioError: not a tracking scenario, no or repeated controllers.
        ControllerError: a controller raised or returned non-finite voltages.
    """
    if scenario.mode != "tracking":
        raise ScenarioError(f"comparing controllers needs a tracking scenario; "
                            f"{scenario.name!r} is {scenario.mode}")
    types = tuple(controllers)
    if not types:
        raise ScenarioError("no controller to compare; give e.g. paper,kanayama,mpc")
    if len(set(types)) != len(types):
        raise ScenarioError(f"each controller once, got {', '.join(types)}")
    if spec is not None:
        for k in range(spec.samples):   # refuse an unphysical spread before any run
            spec.sample_params(scenario.params, k)
    jobs: list[tuple[str, int | None]] = [(t, None) for t in types]
    if spec is not None:
        jobs += [(t, k) for t in types for k in range(spec.samples)]
    t0 = time.perf_counter()
    done: dict[tuple[str, int | None], dict[str, Any]] = {}

    def args(job: tuple[str, int | None]) -> tuple[Any, ...]:
        return (with_controller(scenario, job[0]), spec, job[1])

    if executor is None:
        for job in jobs:
            done[job] = compare_sample(*args(job), plant=plant, keep_result=job[1] is None,
                                       capture_rate_hz=capture_rate_hz)
            if progress is not None:
                progress()
    else:
        import concurrent.futures as cf  # lazy: only with an executor

        futures = {executor.submit(compare_sample, *args(job), plant=plant,
                                   keep_result=job[1] is None,
                                   capture_rate_hz=capture_rate_hz): job for job in jobs}
        try:
            for fut in cf.as_completed(futures):
                done[futures[fut]] = fut.result()
                if progress is not None:
                    progress()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    nominal = {t: done[(t, None)] for t in types}
    samples = None if spec is None else {t: [done[(t, k)] for k in range(spec.samples)]
                                         for t in types}
    return ControllerComparison(scenario=scenario, plant=plant or scenario.plant.type,
                                controllers=types, nominal=nominal, samples=samples, spec=spec,
                                wall_time_s=time.perf_counter() - t0)
