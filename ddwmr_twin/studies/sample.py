"""The work unit of a study: one plant sample simulated and summarised in a worker.

``run_sample(scenario, spec, k, ...)`` is a module-level function of picklable arguments that
rebuilds sample k in the worker from ``(seed, k)`` (``(seed, N, k)`` for the Latin hypercube)
and sends back metrics and a few decimated time series, never MuJoCo objects.

Stability: a run is *unstable* if it diverges (:class:`~ddwmr_twin.errors.SimulationError`),
or, in closed loop, if its final position error exceeds ``spec.max_final_error_m`` (by default
the scenario's ``metrics.max_final_error_m``, 0.1 m) or its position error after the settling
time ever exceeds the run's ``max_tracking_error_m`` (the single run's ``tracking`` test,
:mod:`ddwmr_twin.sim.metrics`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin.errors import ScenarioError, SimulationError
from ddwmr_twin.model.uncertainty import DEFAULT_SPEC, UncertaintySpec
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.metrics import scenario_metrics
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario

__all__ = ["SampleSeries", "SampleOutcome", "AXES", "STEP_KEYS", "DEFAULT_SERIES_RATE_HZ",
           "OPEN_LOOP_SERIES_RATE_HZ", "spec_for", "simulate_sample", "run_sample", "outcome_of",
           "is_stable", "sample_scenario"]

AXES = ("x", "y", "theta")
STEP_KEYS = ("v_peak", "v_final", "omega_peak", "omega_final")

DEFAULT_SERIES_RATE_HZ = 50.0
"""Default rate of the decimated per-sample series of a study [Hz] (``--log-rate``)."""
OPEN_LOOP_SERIES_RATE_HZ = 250.0
"""Least series rate of an open-loop (step) study in the CLI [Hz]: its transient lasts about
0.1 s."""

@dataclass(frozen=True, kw_only=True, eq=False)
class SampleSeries:
    """Decimated time series of one run, for recordings and charts (all shape (n,) unless
    said, SI units).

    Attributes:
        time_s: sample times [s].
        x_m, y_m: position [m]. theta_rad: heading [rad].
        x_ref_m, y_ref_m: reference position [m] (NaN in open loop).
        nu_m_s, omega_rad_s: forward speed [m/s] and yaw rate [rad/s].
        nu_ref_m_s, omega_ref_rad_s: inner-loop references (NaN in open loop).
        voltage_v: terminal voltages (right, left), shape (n, 2) [V].
    """

    time_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    theta_rad: np.ndarray
    x_ref_m: np.ndarray
    y_ref_m: np.ndarray
    nu_m_s: np.ndarray
    omega_rad_s: np.ndarray
    nu_ref_m_s: np.ndarray
    omega_ref_rad_s: np.ndarray
    voltage_v: np.ndarray


@dataclass(frozen=True, kw_only=True, eq=False)
class SampleOutcome:
    """What one run of a study sends back.

    Attributes:
        index: sample index k, or ``None`` for the nominal plant.
        factors: the sample's factors by dimension name (:meth:`UncertaintySpec.factors`;
            empty for the nominal run).
        stable: the run is stable (see the module doc).
        diverged: the run raised SimulationError.
        error: the divergence message, if any.
        metrics: ``api.scenario_metrics`` of the run without ``wall_time_s`` (deterministic:
            equal bit for bit to a replay); ``None`` if it diverged.
        series: decimated time series, ``None`` if it diverged or none were asked for.
        wall_time_s: wall-clock time of the run in its worker [s] (NaN if it failed).
        failed: the run never finished: every worker process that ran it died (it was
            rerun twice; ``error`` says why); not stable, no metrics.
    """

    index: int | None
    factors: dict[str, float]
    stable: bool
    diverged: bool
    error: str | None
    metrics: dict[str, Any] | None
    series: SampleSeries | None
    wall_time_s: float
    failed: bool = False



def spec_for(scenario: Scenario, spec: UncertaintySpec | None = None, *,
             samples: int | None = None, seed: int | None = None) -> UncertaintySpec:
    """The study's uncertainty: ``spec``, else the scenario's ``[uncertainty]`` table, else
    the paper's default; ``samples`` and ``seed`` override it when given. A spec without its
    own ``max_final_error_m`` takes the scenario's ``metrics.max_final_error_m``, so a study's
    "stable" and a single run's "tracking" use one threshold."""
    base = spec if spec is not None else scenario.extra.get("uncertainty") or DEFAULT_SPEC
    if not isinstance(base, UncertaintySpec):
        raise ScenarioError(f"the uncertainty of a study must be an UncertaintySpec, got "
                            f"{type(base).__name__}")
    return base.with_overrides(samples=samples, seed=seed,
                               max_final_error_m=(scenario.metrics.max_final_error_m
                                                  if base.max_final_error_m is None else None))


def simulate_sample(scenario: Scenario, spec: UncertaintySpec, k: int | None, *,
                    plant: str | None = None,
                    capture_rate_hz: float | None = None) -> SimulationResult:
    """Run sample k of ``spec`` (``None``: the nominal plant) and return the
    :class:`~ddwmr_twin.sim.result.SimulationResult`. The controller stays nominal.
    ``capture_rate_hz``: keep MuJoCo's own state at this rate (``run``), for a recording.

    Raises:
        SimulationError: the run diverged.
    """
    params = None if k is None else spec.sample_params(scenario.params, k)
    return run(_with_sample_noise(scenario, k), plant=plant, params=params,
               capture_rate_hz=capture_rate_hz)


def sample_scenario(scenario: Scenario, k: int | None) -> Scenario:
    """The scenario as sample k runs it: with sample k's own sensor-noise seed (the nominal,
    ``k = None``, keeps the scenario's). Every study and comparison uses it."""
    return _with_sample_noise(scenario, k)


def _with_sample_noise(scenario: Scenario, k: int | None) -> Scenario:
    """Sample k's own sensor-noise seed, drawn from (sensor seed, k): each sampled robot gets
    independent noise, still reproducible from (seed, k) alone; the nominal keeps the
    scenario's."""
    cfg = scenario.extra.get("sensors")
    if cfg is None or k is None:
        return scenario
    seed = int(np.random.SeedSequence([cfg.seed, k]).generate_state(1, dtype=np.uint64)[0]
               >> np.uint64(1))
    return scenario.with_changes(extra={**scenario.extra,
                                        "sensors": dataclasses.replace(cfg, seed=seed)})


def _decimate(n: int, rate_hz: float, series_rate_hz: float) -> np.ndarray:
    stride = max(1, round(rate_hz / series_rate_hz))
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _series(result: SimulationResult, series_rate_hz: float) -> SampleSeries:
    i = _decimate(result.n_samples, result.control_rate_hz, series_rate_hz)
    return SampleSeries(
        time_s=result.time_s[i], x_m=result.x_m[i], y_m=result.y_m[i],
        theta_rad=result.theta_rad[i], x_ref_m=result.x_ref_m[i], y_ref_m=result.y_ref_m[i],
        nu_m_s=result.nu_m_s[i], omega_rad_s=result.omega_rad_s[i],
        nu_ref_m_s=result.nu_ref_m_s[i], omega_ref_rad_s=result.omega_ref_rad_s[i],
        voltage_v=result.voltage_v[i].copy())


def is_stable(scenario: Scenario, spec: UncertaintySpec, m: dict[str, Any]) -> bool:
    if scenario.mode != "tracking":
        return True
    final = m.get("final_error", {}).get("position_m", math.inf)
    limit = spec_for(scenario, spec).max_final_error_m   # the scenario's, unless set
    v = m.get("verdict") or {}
    worst = v.get("max_tracking_error_m")
    whole = worst is None or worst <= v["max_tracking_error_limit_m"]
    return math.isfinite(final) and final <= limit and whole


def run_sample(scenario: Scenario, spec: UncertaintySpec, k: int | None, *,
               plant: str | None = None,
               series_rate_hz: float | None = DEFAULT_SERIES_RATE_HZ) -> SampleOutcome:
    """The work unit of a study: simulate sample k (``None``: nominal) and summarise it.

    Args:
        scenario: the scenario (picklable; the controller uses its design model,
            ``scenario.controller_params``).
        spec: the uncertainty (``spec.samples`` is N, which the Latin hypercube needs).
        k: sample index 0 ≤ k < N, or ``None`` for the nominal plant.
        plant: plant override (``"mujoco"`` or ``"analytic"``).
        series_rate_hz: rate of the decimated series sent back [Hz]; ``None``: none.

    A divergence is caught and reported in the outcome; any other error propagates.
    """
    factors = {} if k is None else spec.factors(k)
    t0 = time.perf_counter()
    try:
        result = simulate_sample(scenario, spec, k, plant=plant)
    except SimulationError as exc:
        return SampleOutcome(index=k, factors=factors, stable=False, diverged=True,
                             error=str(exc), metrics=None, series=None,
                             wall_time_s=time.perf_counter() - t0)
    return outcome_of(scenario, spec, k, result, series_rate_hz=series_rate_hz,
                      wall_time_s=time.perf_counter() - t0)


def outcome_of(scenario: Scenario, spec: UncertaintySpec, k: int | None,
               result: SimulationResult, *, series_rate_hz: float | None,
               wall_time_s: float) -> SampleOutcome:
    """The outcome of sample k from its finished run ``result`` (metrics, stability, the
    decimated series at ``series_rate_hz`` [Hz] or none), with ``wall_time_s`` [s]."""
    m = scenario_metrics(scenario, result)
    m.pop("wall_time_s", None)
    series = _series(result, series_rate_hz) if series_rate_hz else None
    factors = {} if k is None else spec.factors(k)
    return SampleOutcome(index=k, factors=factors, stable=is_stable(scenario, spec, m),
                         diverged=False, error=None, metrics=m, series=series,
                         wall_time_s=wall_time_s)
