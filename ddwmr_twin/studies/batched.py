"""The fast path of a study: every sample stepped together, physics in C, control in NumPy.

The samples of a study share one scenario and one nominal controller design; only the plant
differs. Here the nominal plant and the N samples are one :class:`mujoco.batch.Batch` over
per-sample models (each compiled from its parameters, the DC motors as the ``ddwmr.dcmotor``
actuator plugin), stepped a control period at a time on ``threads`` threads in C, with the
controller evaluated for all samples at once (:class:`~ddwmr_twin.controllers.batched.
BatchedController`). No Python runs per physics step or per sample within a tick.

Each sample's run is the sequential run, operation for operation: MuJoCo's batch is
bit-identical to one MjData per simulation (its state rows carry the warm start and the
plugin's current), the reading, the divergence checks, the controller and the voltage clip
repeat :func:`ddwmr_twin.sim.loop.run` and :class:`~ddwmr_twin.plants.mujoco.plant.MujocoPlant`
elementwise, and the result goes through the same metrics. A sample that diverges (non-finite
or runaway state, a MuJoCo instability, a tip-over) leaves the batch and is run again alone
through :func:`~ddwmr_twin.studies.sample.run_sample`, which gives its outcome (and message)
exactly. ``tests/test_batched.py`` checks the equality with the per-sample study.

It applies to MuJoCo studies with the plugin actuator (the default), ideal sensors and no
faults (:func:`unsupported_reason`); the others run sample by sample. Samples are batched in
chunks that keep the stored time series under :data:`MEMORY_BUDGET_BYTES`. A sample's
``wall_time_s`` is its chunk's wall time divided by the runs in the chunk.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import math
import multiprocessing
import time
from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ddwmr_twin.controllers.batched import BatchedController, math_map
from ddwmr_twin.controllers.cascaded import CascadedController
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.plants.mujoco.plant import TIP_OVER_TILT_RAD, MujocoPlant
from ddwmr_twin.plants.mujoco.plugin.library import plugin_available
from ddwmr_twin.sim import loop
from ddwmr_twin.sim.faults.schedule import faults_of
from ddwmr_twin.sim.metrics import scenario_metrics
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.sim.sensors import config_of
from ddwmr_twin.studies.sample import SampleOutcome, _series, is_stable, run_sample

__all__ = ["unsupported_reason", "run_batched", "run_jobs", "MEMORY_BUDGET_BYTES"]

MEMORY_BUDGET_BYTES = 256 * 2**20
"""Bound on the time series a chunk of samples stores while it runs [bytes] (13 float64 per
control tick and sample): a 30 s run at 500 Hz takes 1.6 MB, so 100 samples are one chunk."""

_TWO_PI = 2.0 * math.pi
_COS_TIP = math.cos(TIP_OVER_TILT_RAD)
_INSTABILITY = [int(k) for k in (mujoco.mjtWarning.mjWARN_BADQACC,
                                 mujoco.mjtWarning.mjWARN_BADQVEL,
                                 mujoco.mjtWarning.mjWARN_BADQPOS,
                                 mujoco.mjtWarning.mjWARN_BADCTRL)]


def unsupported_reason(scenario: Scenario, plant: str | None = None) -> str | None:
    """Why the study of ``scenario`` cannot take the batched path (``None``: it can)."""
    kind = plant or scenario.plant.type
    if kind != "mujoco":
        return f"the {kind} plant runs sample by sample"
    if scenario.plant.actuator != "plugin":
        return f"actuator {scenario.plant.actuator!r} runs sample by sample"
    if not config_of(scenario).is_ideal:
        return "a sensor chain runs sample by sample"
    if faults_of(scenario):
        return "faults run sample by sample"
    ok, why = plugin_available()
    return None if ok else why


class _Plant:
    """What :func:`ddwmr_twin.sim.loop` reads of a plant to build a result."""

    name = "mujoco"

    def __init__(self, timestep_s: float) -> None:
        self.timestep_s = timestep_s


def run_batched(scenario: Scenario, spec: UncertaintySpec, *, plant: str | None = None,
                series_rate_hz: float | None, threads: int = 1,
                executor: cf.Executor | None = None, groups: int = 1,
                on_progress: Callable[[float], None] | None = None
                ) -> tuple[SampleOutcome, tuple[SampleOutcome, ...]]:
    """Run the nominal plant and the ``spec.samples`` samples of ``scenario`` batched.

    Args:
        scenario: a scenario :func:`unsupported_reason` accepts.
        spec: the uncertainty (N = ``spec.samples``).
        plant: plant override (must be ``"mujoco"`` or ``None``).
        series_rate_hz: rate of the decimated per-sample series [Hz]; ``None``: none.
        threads: threads of each MuJoCo batch.
        executor: ``None``: one batch in this process; else ``groups`` batches of about
            (N + 1) / groups samples each, one per :func:`run_jobs` submitted to it.
        groups: number of batches on ``executor`` (its worker count).
        on_progress: called with the number of runs newly done (fractions while they run).

    Returns:
        (nominal outcome, outcomes in sample order).
    """
    why = unsupported_reason(scenario, plant)
    if why is not None:
        raise ValueError(f"this study cannot be batched: {why}")
    jobs: list[int | None] = [None, *range(spec.samples)]
    on_progress = _whole_runs(on_progress, len(jobs))
    if executor is None:
        done = run_jobs(scenario, spec, jobs, plant=plant, series_rate_hz=series_rate_hz,
                        threads=threads, on_progress=on_progress)
    else:
        g = max(1, min(int(groups), len(jobs)))
        parts = [jobs[i::g] for i in range(g)]       # interleaved: like costs in each part
        with contextlib.ExitStack() as stack:
            queue = None
            if on_progress is not None:    # the workers report their progress through it
                manager = stack.enter_context(multiprocessing.get_context("spawn").Manager())
                queue = manager.Queue()
            done = _gather([executor.submit(
                run_jobs, scenario, spec, part, plant=plant, series_rate_hz=series_rate_hz,
                threads=threads, progress_queue=queue) for part in parts], queue, on_progress)
    return done[None], tuple(done[k] for k in range(spec.samples))


def _whole_runs(report: Callable[[int], Any] | None,
                total: int) -> Callable[[float], None] | None:
    """``report`` called with whole numbers of runs as the fractions add up (a progress bar
    then counts runs, and reaches ``total`` exactly when everything is done)."""
    if report is None:
        return None
    state = {"sum": 0.0, "told": 0}

    def add(runs: float) -> None:
        state["sum"] += runs
        whole = min(total, int(state["sum"] + 1e-9))
        if whole > state["told"]:
            report(whole - state["told"])
            state["told"] = whole

    return add


def _gather(futures: list[cf.Future], queue: Any,
            on_progress: Callable[[float], None] | None) -> dict[int | None, SampleOutcome]:
    """The outcomes of ``futures``, forwarding the progress the workers put in ``queue``."""
    done: dict[int | None, SampleOutcome] = {}
    pending = set(futures)
    try:
        while pending:
            finished, pending = cf.wait(pending, timeout=0.25,
                                        return_when=cf.FIRST_COMPLETED)
            if queue is not None and on_progress is not None:
                while not queue.empty():
                    on_progress(queue.get_nowait())
            for fut in finished:
                done.update(fut.result())
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    if queue is not None and on_progress is not None:
        while not queue.empty():
            on_progress(queue.get_nowait())
    return done


def run_jobs(scenario: Scenario, spec: UncertaintySpec, jobs: Sequence[int | None], *,
             plant: str | None = None, series_rate_hz: float | None, threads: int = 1,
             on_progress: Callable[[float], None] | None = None,
             progress_queue: Any = None) -> dict[int | None, SampleOutcome]:
    """The outcomes of samples ``jobs`` (``None``: the nominal plant) batched in this process:
    the work unit of a batched study (picklable arguments, outcomes back). Progress (runs
    done, fractions while they run) goes to ``on_progress`` or is put in ``progress_queue``."""
    if on_progress is None and progress_queue is not None:
        on_progress = progress_queue.put
    ts = scenario.controller.period_s
    n = round(scenario.duration_s / ts)
    per_sample = (n + 1) * 13 * 8
    size = max(1, min(len(jobs), MEMORY_BUDGET_BYTES // per_sample))
    done: dict[int | None, SampleOutcome] = {}
    for start in range(0, len(jobs), size):
        chunk = list(jobs[start:start + size])
        done.update(_run_chunk(scenario, spec, chunk, plant=plant,
                               series_rate_hz=series_rate_hz, threads=threads,
                               on_progress=on_progress))
    return done


def _run_chunk(scenario: Scenario, spec: UncertaintySpec, jobs: Sequence[int | None], *,
               plant: str | None, series_rate_hz: float | None, threads: int,
               on_progress: Callable[[float], None] | None) -> dict[int | None, SampleOutcome]:
    t0 = time.perf_counter()
    cfg = scenario.plant
    params = [scenario.params if k is None else spec.sample_params(scenario.params, k)
              for k in jobs]
    plants = [MujocoPlant(p, timestep_s=cfg.timestep_s, integrator=cfg.integrator,
                          actuator="plugin") for p in params]
    for p in plants:
        p.reset(scenario.initial_pose)
    models = [p.model for p in plants]
    first = plants[0]
    batch = mjbatch.Batch(first.model, nsim=len(jobs), nthread=max(1, int(threads)))
    batch.set_models(models)
    spec_int = mujoco.mjtState.mjSTATE_INTEGRATION
    for i, p in enumerate(plants):
        row = np.empty(mujoco.mj_stateSize(p.model, spec_int))
        mujoco.mj_getState(p.model, p.data, row, spec_int)
        batch.state[i] = row
    ts = scenario.controller.period_s
    steps = first.steps_for(ts)
    n = round(scenario.duration_s / ts)
    rows, failed = _simulate(scenario, batch, first, params, n, ts, steps, on_progress)
    wall = (time.perf_counter() - t0) / len(jobs)
    out: dict[int | None, SampleOutcome] = {}
    for i, k in enumerate(jobs):
        if failed[i]:
            continue
        out[k] = _outcome(scenario, spec, k, rows[:, :, i], n, ts, first.timestep_s,
                          series_rate_hz, wall)
    del rows
    for i, k in enumerate(jobs):
        if failed[i]:      # run alone: the reference path gives the exact outcome and message
            out[k] = run_sample(scenario, spec, k, plant=plant, series_rate_hz=series_rate_hz)
            if on_progress is not None:
                on_progress(1.0)
    return out


def _simulate(scenario: Scenario, batch: mjbatch.Batch, plant: MujocoPlant,
              params: Sequence, n: int, ts: float, steps: int,
              on_progress: Callable[[float], None] | None) -> tuple[np.ndarray, np.ndarray]:
    """The control loop of :func:`ddwmr_twin.sim.loop.run` for every simulation at once.

    Returns the rows (n+1, 13, nsim): per tick and simulation the true reading (x, y, θ,
    wheel speeds, currents), ν, ω, ν_ref, ω_ref, u_R, u_L; and which simulations failed.
    """
    nsim = batch.nsim
    h = plant.handles
    sd, ps = batch.bind("sensordata"), batch.bind("plugin_state")
    ctrl, qpos, warn = batch.bind("ctrl"), batch.bind("qpos"), batch.warning
    batch.forward()          # the derived fields (sensors) at the initial state, as reset does
    st = [int(plant.model.plugin_stateadr[plant.model.actuator_plugin[a]]) for a in h.actuator]
    act_r, act_l = h.actuator
    pa, qa, la, aa = h.pos_adr, h.quat_adr, h.linvel_adr, h.angvel_adr
    # sensor columns: x, y, quaternion (4), wheel speeds (2), linear velocity x, y, yaw rate
    cols = np.array([pa, pa + 1, qa, qa + 1, qa + 2, qa + 3, *h.wheel_speed_adr, la, la + 1,
                     aa + 2])
    tilt = h.free_qpos + 3
    supply = np.array([float(p.supply_voltage_v) for p in params])
    controller = None
    if scenario.mode == "tracking":
        scalar = CascadedController(scenario.params, scenario.reference, scenario.controller)
        controller = BatchedController(scalar, nsim)
    pose = scenario.initial_pose
    theta_prev = np.full(nsim, math.remainder(pose.theta_rad, _TWO_PI))
    theta = np.full(nsim, float(pose.theta_rad))
    lim = loop.RUNAWAY_WHEEL_SPEED_RAD_S
    vlim, wlim = loop.RUNAWAY_SPEED_M_S, loop.RUNAWAY_YAW_RATE_RAD_S
    rows = np.empty((n + 1, 13, nsim))
    failed = np.zeros(nsim, dtype=bool)
    nan = np.full(nsim, math.nan)
    nu_ref = om_ref = nan
    u_r = u_l = np.zeros(nsim)
    report = max(1, n // 200)
    reported = 0
    # A failure is detected conservatively (any non-finite sensor value or current, a runaway
    # speed, a MuJoCo warning, a tilt): the simulation is then rerun alone, which gives its
    # exact outcome, so detecting more than the sequential loop would costs time, not truth.
    with np.errstate(all="ignore"):
        for k in range(n + 1):
            t = k * ts
            sv = sd[:, cols].T                       # (11, nsim)
            cur = ps[:, st].T                        # (2, nsim)
            x, y, qw, qx, qy, qz, ws_r, ws_l, vx, vy, w = sv
            yaw = _atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            theta = theta + _remainder(yaw - theta_prev)
            theta_prev = yaw
            failed |= ~(np.isfinite(sv).all(axis=0) & np.isfinite(cur).all(axis=0)
                        & (np.abs(sv[6:8]) <= lim).all(axis=0))
            if k < n:
                if controller is not None:
                    u_r, u_l = controller.update(t, x, y, theta, ws_r, ws_l, cur[0], cur[1])
                    nu_ref, om_ref = controller.nu_ref, controller.omega_ref
                else:
                    v0, v1 = loop._profile_voltage(scenario, t)
                    u_r, u_l = np.full(nsim, float(v0)), np.full(nsim, float(v1))
                u_r = np.clip(u_r, -supply, supply)   # the scalar clip, NaN included
                u_l = np.clip(u_l, -supply, supply)
                ctrl[:, act_r] = u_r
                ctrl[:, act_l] = u_l
            v = math_map(math.cos, yaw) * vx + math_map(math.sin, yaw) * vy
            failed |= ~((np.abs(v) <= vlim) & (np.abs(w) <= wlim))
            r = rows[k]
            r[0:2] = sv[0:2]
            r[2] = theta
            r[3:5] = sv[6:8]
            r[5:7] = cur
            r[7], r[8], r[9], r[10], r[11], r[12] = v, w, nu_ref, om_ref, u_r, u_l
            if k < n:
                some = failed.any()
                if some and failed.all():
                    break
                try:
                    batch.step(np.flatnonzero(~failed) if some else None, nstep=steps)
                except mjbatch.SimulationError as exc:    # MuJoCo raised in some simulations
                    failed[np.asarray(exc.ids)] = True
                counts = warn[:, _INSTABILITY, 1]
                if counts.any():
                    failed |= counts.any(axis=1)
                qxx, qyy = qpos[:, tilt + 1], qpos[:, tilt + 2]
                failed |= ~(1.0 - 2.0 * (qxx * qxx + qyy * qyy) >= _COS_TIP)
            if on_progress is not None and (k % report == 0 or k == n):
                alive = int(np.count_nonzero(~failed))   # the failed ones count when rerun
                on_progress(alive * (k + 1 - reported) / (n + 1))
                reported = k + 1
    return rows, failed


def _atan2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``math.atan2`` elementwise (NumPy's may differ in the last bit); never raises."""
    return np.fromiter(map(math.atan2, a.tolist(), b.tolist()), dtype=float, count=a.size)


def _remainder(d: np.ndarray) -> np.ndarray:
    """``math.remainder(d, 2π)`` elementwise: ``d`` itself where |d| <= π (exactly what the
    IEEE remainder gives there), ``math.remainder`` for the rest (a heading wrap, NaN)."""
    wide = ~(np.abs(d) <= math.pi)
    if wide.any():
        d = d.copy()
        idx = np.flatnonzero(wide)
        d[idx] = [math.remainder(v, _TWO_PI) for v in d[idx].tolist()]
    return d


def _outcome(scenario: Scenario, spec: UncertaintySpec, k: int | None, rows: np.ndarray,
             n: int, ts: float, timestep_s: float, series_rate_hz: float | None,
             wall: float) -> SampleOutcome:
    """The outcome of one simulation from its rows (n+1, 13), as ``run_sample`` makes it."""
    store = loop._Store(n + 1, measured=False)
    store.scalars[0:3] = rows[:, 0:3].T
    store.scalars[3:7] = rows[:, 7:11].T
    store.pairs["ws"][:] = rows[:, 3:5]
    store.pairs["i"][:] = rows[:, 5:7]
    store.pairs["u"][:] = rows[:, 11:13]
    store.k = n + 1
    sample_params = None if k is None else spec.sample_params(scenario.params, k)
    result = loop._result(scenario, _Plant(timestep_s), store, n, ts, wall, scenario.params,
                          sample_params, {"actuator": "plugin"}, ())
    m = scenario_metrics(scenario, result)
    m.pop("wall_time_s", None)
    series = _series(result, series_rate_hz) if series_rate_hz else None
    factors = {} if k is None else spec.factors(k)
    return SampleOutcome(index=k, factors=factors, stable=is_stable(scenario, spec, m),
                         diverged=False, error=None, metrics=m, series=series,
                         wall_time_s=wall)
