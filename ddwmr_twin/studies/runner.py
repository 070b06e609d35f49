"""Monte Carlo robustness studies (paper §4.2, Fig. 12–16): N plant samples, one nominal
controller.

A study runs the nominal plant and N sampled plants (:mod:`ddwmr_twin.model.uncertainty`) of one
scenario; the controller is always designed on the scenario's nominal parameters, only the
plant gets the sample (the MuJoCo model is rebuilt through MjSpec, the analytic plant from the
same parameters). It runs through any :class:`concurrent.futures.Executor`:

* ``executor=None``: in this process, one run after the other;
* :func:`process_executor` (``--workers N``): a local process pool;
* a Dask cluster: ``run_study(..., executor=client.get_executor())``.

A work unit is :func:`~ddwmr_twin.studies.sample.run_sample`. Results are put in sample
order before any statistic, so a study's numbers do not depend on the
executor, the worker count or the order of completion.

Stability: a run is *unstable* if it diverges (:class:`~ddwmr_twin.errors.SimulationError`),
or, in closed loop, if its final position error exceeds ``spec.max_final_error_m`` (0.1 m by
default) or an RRMSE is not finite. JSON keys: ``docs/montecarlo.md``.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import signal
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from ddwmr_twin.errors import ScenarioError
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.studies import batched
from ddwmr_twin.studies.sample import DEFAULT_SERIES_RATE_HZ, SampleOutcome, run_sample, spec_for
from ddwmr_twin.studies.summary import summarize

__all__ = ["StudyResult", "run_study", "process_executor"]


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
        return summarize(self, per_sample=per_sample)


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
        raise ScenarioError(f"workers must be a whole number >= 1, got {workers!r}")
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
        ctx.set_forkserver_preload(["ddwmr_twin.studies.runner", "ddwmr_twin.sim.loop",
                                    "ddwmr_twin.plants.mujoco.plant"])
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
        if (executor is None or isinstance(executor, cf.ProcessPoolExecutor)) \
                and batched.unsupported_reason(scenario, plant) is None:
            # the fast path (studies/batched.py): the samples batched in C, one batch per
            # worker process
            nominal, outcomes = batched.run_batched(
                scenario, sp, plant=plant, series_rate_hz=series_rate_hz, executor=executor,
                groups=workers or getattr(executor, "_max_workers", 1),
                on_progress=bar.update if progress else None)
            done = {None: nominal, **dict(enumerate(outcomes))}
        elif executor is None:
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
