"""Monte Carlo robustness studies (paper §4.2, Fig. 12–16): N plant samples, one nominal
controller.

A study runs the nominal plant and N sampled plants (:mod:`ddwmr_twin.uncertainty`) of one
scenario; the controller is always designed on the scenario's nominal parameters, only the
plant gets the sample (the MuJoCo model is rebuilt through MjSpec, the analytic plant from the
same parameters). It runs through any :class:`concurrent.futures.Executor`:

* ``executor=None``: in this process, one run after the other;
* :func:`process_executor` (``--workers N``): a local process pool;
* a Dask cluster: ``run_study(..., executor=client.get_executor())``.

A work unit is ``run_sample(scenario, spec, k, ...)``: a module-level function of picklable
arguments that rebuilds sample k in the worker from ``(seed, k)`` (``(seed, N, k)`` for the
Latin hypercube) and sends back metrics and a few decimated time series, never MuJoCo objects.
Results are put in sample order before any statistic, so a study's numbers do not depend on the
executor, the worker count or the order of completion.

Stability: a run is *unstable* if it diverges (:class:`~ddwmr_twin.errors.SimulationError`),
or, in closed loop, if its final position error exceeds ``spec.max_final_error_m`` (0.1 m by
default) or an RRMSE is not finite. JSON keys: ``docs/montecarlo.md``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import json
import math
import multiprocessing
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ddwmr_twin.errors import ScenarioError, SimulationError
from ddwmr_twin.result import SimulationResult
from ddwmr_twin.scenario import Scenario
from ddwmr_twin.uncertainty import DEFAULT_SPEC, UncertaintySpec

__all__ = ["SampleSeries", "SampleOutcome", "StudyResult", "PAPER_TRACKING_RRMSE",
           "PAPER_STEP", "AXES", "STEP_KEYS", "spec_for", "run_sample", "simulate_sample",
           "run_study", "process_executor", "cli_study"]

AXES = ("x", "y", "theta")
STEP_KEYS = ("v_peak", "v_final", "omega_peak", "omega_final")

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

DEFAULT_SERIES_RATE_HZ = 50.0
"""Default rate of the decimated per-sample series of a study [Hz] (``--log-rate``)."""
OPEN_LOOP_SERIES_RATE_HZ = 250.0
"""Least series rate of an open-loop (step) study in the CLI [Hz]: its transient lasts about
0.1 s."""
_MIN_SENSITIVITY_SAMPLES = 8


# ---------------------------------------------------------------------------------- results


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
        wall_time_s: wall-clock time of the run in its worker [s].
    """

    index: int | None
    factors: dict[str, float]
    stable: bool
    diverged: bool
    error: str | None
    metrics: dict[str, Any] | None
    series: SampleSeries | None
    wall_time_s: float


@dataclass(frozen=True, kw_only=True, eq=False)
class StudyResult:
    """A finished study: the nominal run and every sample, in sample order.

    Attributes:
        scenario: the scenario (its nominal parameters are the controller's).
        plant: plant name.
        spec: the uncertainty of the study (``samples`` and ``seed`` as run).
        nominal: the nominal run.
        outcomes: sample k at position k.
        wall_time_s: wall-clock time of the whole study [s].
        workers: number of workers, if known (``None`` for an outside executor).
    """

    scenario: Scenario
    plant: str
    spec: UncertaintySpec
    nominal: SampleOutcome
    outcomes: tuple[SampleOutcome, ...]
    wall_time_s: float
    workers: int | None = None

    @property
    def tracking(self) -> bool:
        """Whether the scenario is closed-loop tracking."""
        return self.scenario.mode == "tracking"

    def summary(self, *, per_sample: bool = True) -> dict[str, Any]:
        """The study's figures, JSON-ready (keys in ``docs/montecarlo.md``)."""
        return _summary(self, per_sample=per_sample)


# ------------------------------------------------------------------------------- work unit


def spec_for(scenario: Scenario, spec: UncertaintySpec | None = None, *,
             samples: int | None = None, seed: int | None = None) -> UncertaintySpec:
    """The study's uncertainty: ``spec``, else the scenario's ``[uncertainty]`` table, else
    the paper's default; ``samples`` and ``seed`` override it when given."""
    base = spec if spec is not None else scenario.extra.get("uncertainty") or DEFAULT_SPEC
    if not isinstance(base, UncertaintySpec):
        raise ScenarioError(f"the uncertainty of a study must be an UncertaintySpec, got "
                            f"{type(base).__name__}")
    return base.with_overrides(samples=samples, seed=seed)


def simulate_sample(scenario: Scenario, spec: UncertaintySpec, k: int | None, *,
                    plant: str | None = None) -> SimulationResult:
    """Run sample k of ``spec`` (``None``: the nominal plant) and return the
    :class:`~ddwmr_twin.result.SimulationResult`. The controller stays nominal.

    Raises:
        SimulationError: the run diverged.
    """
    from ddwmr_twin.simulation import run

    params = None if k is None else spec.sample_params(scenario.params, k)
    return run(_with_sample_noise(scenario, k), plant=plant, params=params)


def _with_sample_noise(scenario: Scenario, k: int | None) -> Scenario:
    """Sample k's own sensor-noise seed, drawn from (sensor seed, k): each sampled robot gets
    independent noise, still reproducible from (seed, k) alone; the nominal keeps the
    scenario's."""
    cfg = scenario.extra.get("sensors")
    if cfg is None or k is None:
        return scenario
    import dataclasses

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


def _is_stable(scenario: Scenario, spec: UncertaintySpec, m: dict[str, Any]) -> bool:
    if scenario.mode != "tracking":
        return True
    r = m.get("rrmse_percent", {})
    finite = all(isinstance(r.get(a), float) and math.isfinite(r[a]) for a in AXES)
    final = m.get("final_error", {}).get("position_m", math.inf)
    return finite and math.isfinite(final) and final <= spec.max_final_error_m


def run_sample(scenario: Scenario, spec: UncertaintySpec, k: int | None, *,
               plant: str | None = None,
               series_rate_hz: float | None = DEFAULT_SERIES_RATE_HZ) -> SampleOutcome:
    """The work unit of a study: simulate sample k (``None``: nominal) and summarise it.

    Args:
        scenario: the scenario (picklable; the controller uses its nominal parameters).
        spec: the uncertainty (``spec.samples`` is N, which the Latin hypercube needs).
        k: sample index 0 ≤ k < N, or ``None`` for the nominal plant.
        plant: plant override (``"mujoco"`` or ``"analytic"``).
        series_rate_hz: rate of the decimated series sent back [Hz]; ``None``: none.

    A divergence is caught and reported in the outcome; any other error propagates.
    """
    from ddwmr_twin.api import scenario_metrics

    factors = {} if k is None else spec.factors(k)
    t0 = time.perf_counter()
    try:
        result = simulate_sample(scenario, spec, k, plant=plant)
    except SimulationError as exc:
        return SampleOutcome(index=k, factors=factors, stable=False, diverged=True,
                             error=str(exc), metrics=None, series=None,
                             wall_time_s=time.perf_counter() - t0)
    m = scenario_metrics(scenario, result)
    m.pop("wall_time_s", None)
    series = _series(result, series_rate_hz) if series_rate_hz else None
    return SampleOutcome(index=k, factors=factors, stable=_is_stable(scenario, spec, m),
                         diverged=False, error=None, metrics=m, series=series,
                         wall_time_s=time.perf_counter() - t0)


# ---------------------------------------------------------------------------------- running


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is handled by the parent (which cancels the study)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def process_executor(workers: int) -> Iterator[cf.Executor | None]:
    """A local process pool of ``workers`` processes (``None`` for 1: run in-process).

    Start method: ``fork`` when this process has a single thread (workers start at once with
    the twin already imported; the CLI's case), else ``forkserver`` with the twin preloaded
    (forking a multi-threaded process is unsafe), else ``spawn`` (platforms without either).
    On exit, pending work is cancelled and the workers are joined.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ScenarioError(f"--workers must be a whole number >= 1, got {workers!r}")
    if workers == 1:
        yield None
        return
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        method = "fork"
    else:
        method = "forkserver" if "forkserver" in methods else "spawn"
    ctx = multiprocessing.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["ddwmr_twin.montecarlo", "ddwmr_twin.simulation",
                                    "ddwmr_twin.mujoco_plant", "ddwmr_twin.api"])
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                  initializer=_ignore_sigint)
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _progress(total: int, enabled: bool, desc: str) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="run", file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, leave=False)


def run_study(scenario: Scenario, *, spec: UncertaintySpec | None = None,
              samples: int | None = None, seed: int | None = None,
              executor: cf.Executor | None = None, plant: str | None = None,
              series_rate_hz: float | None = DEFAULT_SERIES_RATE_HZ,
              progress: bool = False, workers: int | None = None) -> StudyResult:
    """Run the nominal plant and N sampled plants of ``scenario``.

    Args:
        scenario: the scenario; its ``params`` are the nominal (controller) parameters.
        spec: the uncertainty (default: the scenario's ``[uncertainty]`` table, else the
            paper's ±10 % on the eight drive parameters per side).
        samples: N, overriding ``spec.samples``.
        seed: overriding ``spec.seed``.
        executor: any :class:`concurrent.futures.Executor` (a process pool, Dask's
            ``client.get_executor()``); ``None``: in this process, sequentially.
        plant: plant override (``"mujoco"``/``"analytic"``; default the scenario's).
        series_rate_hz: rate of the decimated per-sample series [Hz] (``None``: none; saves
            memory when no recording or chart is wanted).
        progress: show a tqdm progress bar on stderr.
        workers: the executor's worker count, for the report only.

    Raises:
        ParameterError: a sample is not a physical robot (checked for every sample before
            anything runs).
    """
    sp = spec_for(scenario, spec, samples=samples, seed=seed)
    n = sp.samples
    for k in range(n):  # cheap: refuse an unphysical spread before any simulation
        sp.sample_params(scenario.params, k)
    plant_name = plant or scenario.plant.type
    jobs: list[int | None] = [None, *range(n)]
    done: dict[int | None, SampleOutcome] = {}
    t0 = time.perf_counter()
    bar = _progress(len(jobs), progress, f"{scenario.name} x{n}")
    try:
        if executor is None:
            for k in jobs:
                done[k] = run_sample(scenario, sp, k, plant=plant,
                                     series_rate_hz=series_rate_hz)
                bar.update(1)
        else:
            futures = {executor.submit(run_sample, scenario, sp, k, plant=plant,
                                       series_rate_hz=series_rate_hz): k for k in jobs}
            try:
                for fut in cf.as_completed(futures):
                    done[futures[fut]] = fut.result()
                    bar.update(1)
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    return StudyResult(scenario=scenario, plant=plant_name, spec=sp, nominal=done[None],
                       outcomes=tuple(done[k] for k in range(n)), wall_time_s=wall,
                       workers=workers)


# ------------------------------------------------------------------------------- statistics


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
    if prof and prof[0].voltage_v[0] != 0.0 and prof[0].voltage_v[1] == 0.0:
        return {"figure": "Fig. 12 (u_aR step)", "step_response": PAPER_STEP}
    return None


def _summary(study: StudyResult, *, per_sample: bool) -> dict[str, Any]:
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
    return _jsonable(out)


def _jsonable(v: Any) -> Any:
    """``v`` with every non-finite float replaced by ``None`` (strict JSON)."""
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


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


# ----------------------------------------------------------------------------------- CLI


def _cli_spec(args: argparse.Namespace, scenario: Scenario) -> UncertaintySpec:
    base = spec_for(scenario)
    try:
        return base.with_overrides(spread=args.spread, distribution=args.distribution,
                                   sampler=args.sampler, samples=args.samples, seed=args.seed)
    except ScenarioError as exc:
        msg = str(exc)
        for key in ("spread", "distribution", "sampler", "samples", "seed"):
            msg = msg.replace(f"uncertainty.{key}", f"--{key}")
        raise ScenarioError(msg) from None


def _pct(v: Any) -> str:
    return "n/a" if v is None else f"{v:.2f}"


def _print_study(s: dict[str, Any]) -> None:
    wk = f", {s['workers']} worker{'s' if s['workers'] != 1 else ''}" if s.get("workers") else ""
    print(f"Monte Carlo study: scenario {s['scenario']}, plant {s['plant']}, {s['samples']} "
          f"samples ({s['distribution']} ±{100 * s['spread']:g} %, {s['sampler']} sampler, "
          f"seed {s['seed']}){wk}: {s['wall_time_s']:.1f} s")
    nst = round(s["stable_fraction"] * s["samples"]) if s["stable_fraction"] is not None else 0
    crit = (f"no divergence, final position error <= {s['max_final_error_m']:g} m"
            if s["mode"] == "tracking" else "no divergence")
    print(f"  stable: {nst}/{s['samples']} ({crit})")
    if s["unstable_samples"]:
        print(f"  unstable samples: {', '.join(map(str, s['unstable_samples'][:20]))}")
    paper = s.get("paper") or {}
    if "rrmse_percent" in s:
        pr = paper.get("rrmse_percent")
        head = f"  {'RRMSE [%]':<10}{'nominal':>9}{'min':>9}{'median':>9}{'p95':>9}{'max':>9}"
        print(head + (f"{'paper':>9}" if pr else ""))
        for a, label in zip(AXES, ("X", "Y", "theta"), strict=True):
            r = s["rrmse_percent"][a]
            line = f"  {label:<10}" + "".join(f"{_pct(r[k]):>9}" for k in
                                             ("nominal", "min", "median", "p95", "max"))
            print(line + (f"{pr[a]:>9.2f}" if pr else ""))
    if "step_response" in s:
        sr = s["step_response"]
        print(f"  step {s['step_voltage_v']:g} V, per volt: {'nominal':>9}{'min':>9}{'max':>9}")
        for key, unit in (("v_peak", "m/s"), ("v_final", "m/s"), ("omega_peak", "rad/s"),
                          ("omega_final", "rad/s")):
            r = sr[key]
            vals = "".join("      n/a" if r[k] is None else f"{r[k]:>9.4f}"
                           for k in ("nominal", "min", "max"))
            print(f"  {key + ' [' + unit + ']':<26}{vals}")
        ps = paper.get("step_response")
        if ps:
            print(f"  paper Fig. 12: v {ps['v']['nominal']} in [{ps['v']['min']}, "
                  f"{ps['v']['max']}] m/s, omega {ps['omega']['nominal']} in "
                  f"[{ps['omega']['min']}, {ps['omega']['max']}] rad/s")
    if s.get("worst_sample") is not None:
        row = s["per_sample"][s["worst_sample"]] if "per_sample" in s else {}
        extra = ""
        if "rrmse_percent" in row:
            r = row["rrmse_percent"]
            extra = f" (RRMSE X {r['x']:.2f}, Y {r['y']:.2f}, theta {r['theta']:.2f} %)"
        print(f"  worst sample: {s['worst_sample']}{extra}; replay it with --sample "
              f"{s['worst_sample']} --samples {s['samples']}")
    sens = s.get("sensitivity") or {}
    for key, rows in sens.items():
        if rows:
            top = ", ".join(f"{d['parameter']} ({d['correlation']:+.2f})" for d in rows[:3])
            print(f"  most correlated with {key}: {top}")


def _replay(args: argparse.Namespace, scenario: Scenario, spec: UncertaintySpec,
            *, print_summary: bool) -> int:
    from ddwmr_twin.api import scenario_metrics

    k = int(args.sample)
    if k >= spec.samples:
        raise ScenarioError(f"--sample {k} is not in the study: samples are 0..{spec.samples - 1} "
                            f"(--samples {spec.samples}); give the study's --samples N")
    spec.sample_params(scenario.params, k)  # ParameterError before running
    result = simulate_sample(scenario, spec, k, plant=args.plant)
    metrics = scenario_metrics(scenario, result)
    probe = dict(metrics)
    probe.pop("wall_time_s", None)
    metrics["sample"] = {"index": k, "samples": spec.samples, "seed": spec.seed,
                         "spread": spec.spread, "distribution": spec.distribution,
                         "sampler": spec.sampler, "stable": _is_stable(scenario, spec, probe),
                         "factors": spec.factors(k)}
    if args.record or args.spawn or args.connect is not None:
        from ddwmr_twin.recording import record_results

        record_results([result], scenario=scenario, metrics=metrics,
                       path=Path(args.record) if args.record else None, spawn=args.spawn,
                       connect=args.connect, log_rate_hz=args.log_rate)
    if args.plots:
        from ddwmr_twin.plots import write_plots

        write_plots([result], Path(args.plots), metrics=metrics)
    if args.json:
        from ddwmr_twin.outputs import atomic_write_text

        atomic_write_text(args.json, json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    if print_summary:
        from ddwmr_twin.cli import _print_summary

        print(f"sample {k} of {spec.samples} (seed {spec.seed}, {spec.distribution} "
              f"±{100 * spec.spread:g} %, {spec.sampler}); stable: "
              f"{'yes' if metrics['sample']['stable'] else 'no'}")
        _print_summary(metrics)
    return 0


def cli_study(args: argparse.Namespace, scenario: Scenario, *, print_summary: bool = True) -> int:
    """The CLI's study: ``--samples N`` runs a study, ``--sample K`` replays sample K alone.

    Options used: ``--samples --spread --distribution --sampler --seed --workers --sample
    --no-progress --plant --json --record --spawn --connect --log-rate --plots``; CLI values
    override the scenario's ``[uncertainty]`` table. Returns the exit code (0: the study ran,
    whatever the share of unstable samples). Bad values raise ScenarioError/ParameterError.
    """
    if getattr(args, "compare", False):
        raise ScenarioError("--compare cannot be combined with --samples or --sample")
    spec = _cli_spec(args, scenario)
    if args.sample is not None:
        return _replay(args, scenario, spec, print_summary=print_summary)
    want_series = bool(args.record or args.spawn or args.connect is not None or args.plots)
    rate = float(args.log_rate) if args.log_rate else DEFAULT_SERIES_RATE_HZ
    if scenario.mode != "tracking":  # a step transient lasts ~0.1 s: keep it visible
        rate = max(rate, OPEN_LOOP_SERIES_RATE_HZ)
    show = not args.no_progress and sys.stderr.isatty()
    with process_executor(args.workers) as pool:
        study = run_study(scenario, spec=spec, executor=pool, plant=args.plant,
                          series_rate_hz=rate if want_series else None, progress=show,
                          workers=args.workers)
    summary = study.summary()
    if args.record or args.spawn or args.connect is not None:
        from ddwmr_twin.study_sinks import record_study

        record_study(study, path=Path(args.record) if args.record else None,
                     spawn=args.spawn, connect=args.connect, summary=summary)
    if args.plots:
        from ddwmr_twin.study_sinks import write_study_plots

        write_study_plots(study, Path(args.plots), summary=summary)
    if args.json:
        from ddwmr_twin.outputs import atomic_write_text

        atomic_write_text(args.json, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    if print_summary:
        _print_study(summary)
    return 0
