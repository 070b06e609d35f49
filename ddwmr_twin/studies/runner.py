"""Monte Carlo robustness studies (paper §4.2, Fig. 12–16): N plant samples, one nominal
controller.

A study runs the nominal plant and N sampled plants (:mod:`ddwmr_twin.model.uncertainty`) of one
scenario; the controller is always designed on the scenario's design model
(``Scenario.controller_params``), only the plant gets the sample (the MuJoCo model is rebuilt
through MjSpec, the analytic plant from the same parameters). It runs through any
:class:`concurrent.futures.Executor`:

* ``executor=None``: in this process, one run after the other;
* :func:`process_executor` (``--workers N``): a local process pool that survives its workers;
* a Dask cluster: ``run_study(..., executor=client.get_executor())``.

A work unit is :func:`~ddwmr_twin.studies.sample.run_sample`, or, where the scenario allows
it (``batch=True``, the default), a batch of runs stepped together
(:func:`~ddwmr_twin.studies.batched.run_unit`: the same outcomes bit for bit, less CPU).
Results are put in sample order before any statistic, so a study's numbers do not depend on the
executor, the worker count, the order of completion, lost workers or interruptions.

Long studies (``docs/montecarlo.md``, "Long studies"):

* **journal** (``journal=PATH``): every finished run is written to a
  :mod:`~ddwmr_twin.studies.journal` as it arrives; ``resume=True`` runs only the runs not in
  it, and the result equals that of an uninterrupted study bit for bit (wall times aside);
* **lost workers**: when a worker process of a :func:`process_executor` pool dies, the pool is
  replaced and every run that was in flight is rerun alone (nothing else in flight, so a
  second death is the run's own), at most :data:`MAX_RERUNS` times; a run that still cannot
  finish is a *failed* sample (``failed_samples``) and the study goes on. On Dask the
  scheduler reruns the tasks of a lost worker itself (``distributed.scheduler.
  allowed-failures``) and a task it gives up on (``KilledWorker``) is a failed sample;
* **interrupts**: KeyboardInterrupt stops the workers and raises :class:`StudyInterrupted`;
  the journal keeps what finished.

Stability: a run is *unstable* if it diverges (:class:`~ddwmr_twin.errors.SimulationError`),
or, in closed loop, if its final position error exceeds ``spec.max_final_error_m`` (by default
the scenario's ``metrics.max_final_error_m``, 0.1 m) or its position error after the settling
time ever exceeds the run's ``max_tracking_error_m`` (the single run's ``tracking`` test,
:mod:`ddwmr_twin.sim.metrics`).
JSON keys: ``docs/montecarlo.md``.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ddwmr_twin.errors import ScenarioError, StudyError
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.studies.batched import run_unit, units_for
from ddwmr_twin.studies.journal import Journal
from ddwmr_twin.studies.progress import Progress
from ddwmr_twin.studies.sample import DEFAULT_SERIES_RATE_HZ, SampleOutcome, run_sample, spec_for
from ddwmr_twin.studies.summary import summarize

__all__ = ["StudyResult", "StudyInterrupted", "ProcessPool", "run_study", "process_executor",
           "MAX_RERUNS"]

MAX_RERUNS = 2
"""A run whose worker process died is rerun at most this many times; then it is failed."""
MAX_LOSSES_IN_A_ROW = 10
"""Worker deaths with no run finished in between after which the study stops
(:class:`~ddwmr_twin.errors.StudyError`): the workers die whatever they run."""


@dataclass(frozen=True, kw_only=True, eq=False)
class StudyResult:
    """A finished study: the nominal run and every sample, in sample order.

    Attributes:
        scenario: the scenario (its design model is the controller's).
        plant: plant name.
        spec: the uncertainty of the study (``samples`` and ``seed`` as run).
        nominal: the nominal run.
        outcomes: sample k at position k (``failed`` if its workers kept dying).
        wall_time_s: wall-clock time of the whole study [s], over every session of a
            resumed study.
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


class StudyInterrupted(KeyboardInterrupt):
    """The study was interrupted; the runs that finished are in its journal, if it has one.

    Attributes:
        finished: runs finished (journaled, earlier sessions included), the nominal counted.
        total: runs of the study (N + 1).
        journal: the journal's path, or ``None``.
    """

    def __init__(self, *, finished: int, total: int, journal: Path | None) -> None:
        super().__init__(f"study interrupted after {finished} of {total} runs")
        self.finished = finished
        self.total = total
        self.journal = journal


ORPHAN_CHECK_INTERVAL_S = 1.0
"""How often a worker checks that the process that started it is still there [s]."""


def _exit_when_orphaned(parent: int) -> None:
    while True:
        time.sleep(ORPHAN_CHECK_INTERVAL_S)
        if os.getppid() != parent:  # the study was killed outright: its runs are lost anyway
            os._exit(1)


def _worker_init() -> None:
    """Worker initializer: Ctrl-C is handled by the parent (which stops the study), SIGTERM
    ends the worker (a forked worker must not inherit the parent's handler), and a worker
    whose parent was killed outright (SIGKILL) exits instead of waiting forever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_exit_when_orphaned, args=(os.getppid(),), daemon=True,
                     name="ddwmr-twin orphan check").start()


_TERMINATE_GRACE_S = 2.0
"""How long a terminated worker has to exit before it is killed [s]."""


class ProcessPool(cf.Executor):
    """A local process pool of ``workers`` processes that can be replaced when one dies.

    Start method: ``fork`` when this process has a single thread when the pool is made
    (workers start at once with the twin already imported; the CLI's case), else
    ``forkserver`` with the twin preloaded (forking a multi-threaded process is unsafe), else
    ``spawn``; a replacement pool uses the same.

    Attributes:
        workers: the number of worker processes.
        replacements: how many times the pool was replaced after a worker died.
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.replacements = 0
        methods = multiprocessing.get_all_start_methods()
        if "fork" in methods and threading.active_count() == 1:
            method = "fork"
        else:
            method = "forkserver" if "forkserver" in methods else "spawn"
        self._ctx = multiprocessing.get_context(method)
        if method == "forkserver":
            self._ctx.set_forkserver_preload(["ddwmr_twin.studies.runner",
                                              "ddwmr_twin.sim.loop",
                                              "ddwmr_twin.plants.mujoco.plant"])
        self._pool = self._start()

    def _start(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx,
                                      initializer=_worker_init)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        return self._pool.submit(fn, *args, **kwargs)

    def replace(self) -> None:
        """Stop the (broken) pool, its futures all settled, and start a fresh one.

        The surviving workers are terminated, not waited for: a worker that died holding the
        pool's call-queue lock leaves the others blocked on it for ever, and a plain
        ``shutdown(wait=True)`` (Python < 3.12 does not terminate them itself) then hangs.
        Their runs are lost either way: a broken pool has failed all its futures."""
        self.terminate()
        self._pool = self._start()
        self.replacements += 1

    def terminate(self) -> None:
        """Stop the workers now (their runs are lost) and shut the pool down."""
        pool = self._pool
        # the pool's own table of processes (Python >= 3.14 has terminate_workers(), which
        # sends SIGTERM only): SIGTERM, then SIGKILL for one that is still there after 2 s,
        # so that the shutdown below never waits on a worker that cannot exit
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.join(_TERMINATE_GRACE_S)
                if proc.is_alive():
                    proc.kill()
        pool.shutdown(wait=True, cancel_futures=True)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


@contextlib.contextmanager
def process_executor(workers: int) -> Iterator[ProcessPool | None]:
    """A local :class:`ProcessPool` of ``workers`` processes (``None`` for 1: run
    in-process). On exit, pending work is cancelled and the workers are joined."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ScenarioError(f"workers must be a whole number >= 1, got {workers!r}")
    if workers == 1:
        yield None
        return
    pool = ProcessPool(workers)
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _name(k: Any) -> str:
    """A run (sample index, ``None``: nominal) or a batched unit of runs, for messages."""
    if isinstance(k, tuple):
        shown = ", ".join(_name(j) for j in k[:3]) + (", ..." if len(k) > 3 else "")
        return f"the batch of {len(k)} runs ({shown})"
    return "the nominal run" if k is None else f"sample {k}"


def _order(k: Any) -> int:
    """Sort key of a run or a unit: the nominal run first, then by sample index."""
    if isinstance(k, tuple):
        return _order(k[0]) if k else -1
    return -1 if k is None else k


def _is_killed_worker(exc: BaseException) -> bool:
    """Dask's verdict on a task whose workers kept dying (without importing distributed)."""
    return type(exc).__name__ == "KilledWorker" and \
        type(exc).__module__.split(".")[0] == "distributed"


def _run_on(executor: cf.Executor, jobs: list[int | None],
            submit: Callable[[int | None], cf.Future],
            finish: Callable[[int | None, SampleOutcome], None],
            fail: Callable[[int | None, str], None], note: Callable[[str], None]) -> None:
    """Run ``jobs`` through ``executor``, surviving lost workers (see the module doc).

    A :class:`ProcessPool` gets at most two runs per worker in flight (one running, one
    queued, so no worker waits for the parent to write the journal); when a worker dies the
    pool breaks and fails every run in flight, so all of them are charged the death and rerun,
    each alone (a second death is then that run's own), in a fresh pool. Other executors get
    every job at once.
    """
    pool = executor if isinstance(executor, ProcessPool) else None
    limit = 2 * pool.workers if pool is not None else max(1, len(jobs))
    queue = collections.deque(jobs)
    alone: collections.deque[int | None] = collections.deque()
    deaths: collections.Counter[int | None] = collections.Counter()
    inflight: dict[cf.Future, int | None] = {}
    losses_in_a_row = 0

    def settle(fut: cf.Future, k: int | None, lost: list[int | None]) -> None:
        nonlocal losses_in_a_row
        exc = fut.exception() if fut.done() and not fut.cancelled() else BrokenProcessPool()
        if exc is None:
            finish(k, fut.result())
            losses_in_a_row = 0
        elif isinstance(exc, BrokenProcessPool):
            lost.append(k)
        elif _is_killed_worker(exc):
            first = (str(exc).splitlines() or [""])[0].split(". ")[0]
            fail(k, f"the Dask workers running it kept dying (KilledWorker: {first})")
        else:
            raise exc

    def launch(k: int | None, source: collections.deque[int | None]) -> bool:
        try:
            inflight[submit(k)] = k
            return True
        except BrokenProcessPool:  # the pool broke (a worker died) since the last wait
            if pool is None:
                raise StudyError("a worker process died and this executor cannot replace "
                                 "it; use process_executor() or --workers for a pool that "
                                 "survives lost workers") from None
            source.appendleft(k)
            return False

    try:
        while queue or alone or inflight:
            usable = True
            if alone and not inflight:
                usable = launch(alone.popleft(), alone)
            while usable and not alone and queue and len(inflight) < limit:
                usable = launch(queue.popleft(), queue)
            lost: list[int | None] = []
            if inflight:
                ready, _ = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
                for fut in ready:
                    settle(fut, inflight.pop(fut), lost)
            if not lost and usable:
                continue
            if pool is None:
                raise StudyError(f"a worker process died running {_name(lost[0])} and this "
                                 f"executor cannot replace it; use process_executor() or "
                                 f"--workers for a pool that survives lost workers")
            pool.replace()  # the broken pool has settled every future it had
            for fut, k in list(inflight.items()):
                settle(fut, k, lost)
            inflight.clear()
            losses_in_a_row += 1
            lost.sort(key=_order)
            runs = ", ".join(_name(k) for k in lost) or "no run"
            if losses_in_a_row > MAX_LOSSES_IN_A_ROW:
                raise StudyError(f"worker processes died {losses_in_a_row} times in a row with "
                                 f"no run finished in between (last running {runs}); the "
                                 f"study stops")
            again = "" if not lost else \
                f", rerunning {'it' if len(lost) == 1 else 'them'} alone"
            note(f"a worker process died running {runs}; pool replaced{again}")
            for k in lost:
                deaths[k] += 1
                if deaths[k] > MAX_RERUNS:
                    fail(k, f"the worker process running it died {deaths[k]} times")
                else:
                    alone.append(k)
    except BaseException:
        for fut in inflight:
            fut.cancel()
        raise


def _failed(spec: UncertaintySpec, k: int | None, reason: str) -> SampleOutcome:
    return SampleOutcome(index=k, factors={} if k is None else spec.factors(k), stable=False,
                         diverged=False, error=reason, metrics=None, series=None,
                         wall_time_s=math.nan, failed=True)


def run_study(scenario: Scenario, *, spec: UncertaintySpec | None = None,
              samples: int | None = None, seed: int | None = None,
              executor: cf.Executor | None = None, plant: str | None = None,
              series_rate_hz: float | None = DEFAULT_SERIES_RATE_HZ,
              progress: bool | str | None = False, workers: int | None = None,
              journal: str | os.PathLike[str] | Journal | None = None,
              resume: bool = False, batch: bool = True) -> StudyResult:
    """Run the nominal plant and N sampled plants of ``scenario``.

    Args:
        scenario: the scenario; its ``params`` are the nominal (controller) parameters.
        spec: the uncertainty (default: the scenario's ``[uncertainty]`` table, else the
            paper's ±10 % on the eight drive parameters per side).
        samples: N, overriding ``spec.samples``.
        seed: overriding ``spec.seed``.
        executor: any :class:`concurrent.futures.Executor` (a :func:`process_executor` pool,
            Dask's ``client.get_executor()``); ``None``: in this process, sequentially.
        plant: plant override (``"mujoco"``/``"analytic"``; default the scenario's).
        series_rate_hz: rate of the decimated per-sample series [Hz] (``None``: none; saves
            memory when no recording or chart is wanted).
        progress: ``True`` or ``"bar"``: a tqdm bar on stderr; ``"lines"``: a line on stderr
            at most every :data:`~ddwmr_twin.studies.progress.LINE_INTERVAL_S` (logs);
            ``False``/``None``: none.
        workers: the executor's worker count, for the report only.
        journal: a path: write every finished run to this journal
            (:mod:`~ddwmr_twin.studies.journal`; it is left in place, the caller removes it
            once its outputs are written); or an open :class:`~ddwmr_twin.studies.journal.
            Journal` of this study (the caller closes it).
        resume: continue the study of ``journal`` (it must exist and be this study's):
            only the runs not in it are run.
        batch: step the runs together in batches where the scenario allows it
            (:mod:`~ddwmr_twin.studies.batched`: the same outcomes bit for bit, less CPU);
            ``False``: one run per work unit, always.

    Raises:
        ParameterError: a sample is not a physical robot (checked for every sample before
            anything runs).
        JournalError: the journal is missing (resume), already there (a new study), of
            another study, malformed or in use.
        StudyError: worker processes keep dying, or an executor other than a
            :class:`ProcessPool` lost one.
        StudyInterrupted: KeyboardInterrupt during the study.
    """
    sp = spec_for(scenario, spec, samples=samples, seed=seed)
    n = sp.samples
    for k in range(n):  # cheap: refuse an unphysical spread before any simulation
        sp.sample_params(scenario.params, k)
    plant_name = plant or scenario.plant.type
    if resume and journal is None:
        raise ScenarioError("resume=True needs the study's journal")
    owned = journal is not None and not isinstance(journal, Journal)
    if isinstance(journal, Journal):
        jr: Journal | None = journal
        jr.check(scenario=scenario, spec=sp, plant=plant_name, series_rate_hz=series_rate_hz)
    elif journal is not None:
        jr = Journal.open(journal, scenario=scenario, spec=sp, plant=plant_name,
                          series_rate_hz=series_rate_hz, resume=resume)
    else:
        jr = None
    done: dict[int | None, SampleOutcome] = dict(jr.done) if jr is not None else {}
    before_s = jr.elapsed_s if jr is not None else 0.0
    failed: dict[int | None, str] = {}
    jobs = [k for k in [None, *range(n)] if k not in done]
    t0 = time.perf_counter()
    mode = "bar" if progress is True else (progress or None)
    parallel = executor.workers if isinstance(executor, ProcessPool) else \
        (1 if executor is None else workers or 1)
    bar = Progress(mode, total=n + 1, initial=n + 1 - len(jobs),
                   desc=f"{scenario.name}: nominal + {n} samples", workers=parallel)

    def finish(k: int | None, outcome: SampleOutcome) -> None:
        if jr is not None:
            jr.append(outcome, elapsed_s=before_s + time.perf_counter() - t0)
        done[k] = outcome
        bar.update(run_time_s=outcome.wall_time_s)

    def fail(k: int | None, reason: str) -> None:
        failed[k] = reason
        bar.update(failed=True)

    units = units_for(scenario, jobs, plant=plant, workers=parallel) if batch else None
    work = run_sample if units is None else run_unit   # a run, or a unit of runs (batched)

    def submit(job: Any) -> cf.Future:
        return executor.submit(work, scenario, sp, job, plant=plant,  # type: ignore[union-attr]
                               series_rate_hz=series_rate_hz)

    def finish_job(job: Any, got: Any) -> None:
        for k, outcome in (zip(job, got, strict=True) if units else ((job, got),)):
            finish(k, outcome)

    def fail_job(job: Any, reason: str) -> None:
        for k in (job if units else (job,)):
            fail(k, reason)

    try:
        if executor is None:
            for job in units or jobs:
                finish_job(job, work(scenario, sp, job, plant=plant,
                                     series_rate_hz=series_rate_hz))
        else:
            _run_on(executor, units or jobs, submit, finish_job, fail_job, bar.note)
    except KeyboardInterrupt:
        if isinstance(executor, ProcessPool):
            executor.terminate()
        raise StudyInterrupted(finished=jr.records if jr is not None else len(done),
                               total=n + 1, journal=jr.path if jr is not None else None) from None
    finally:
        bar.close()
        if owned and jr is not None:
            jr.close()
    for k, reason in failed.items():
        done[k] = _failed(sp, k, reason)
    wall = before_s + time.perf_counter() - t0
    return StudyResult(scenario=scenario, plant=plant_name, spec=sp, nominal=done[None],
                       outcomes=tuple(done[k] for k in range(n)), wall_time_s=wall,
                       workers=workers)
