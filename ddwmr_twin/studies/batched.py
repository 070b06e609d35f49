"""The fast path of a study: its runs stepped together (:mod:`ddwmr_twin.sim.batch_loop`).

A study whose scenario :func:`unsupported_reason` accepts (MuJoCo plant, plugin actuator,
ideal sensors, no faults, the paper's controller or an open-loop profile) runs its N + 1 runs
as a few *units*: each unit is a batch of runs in one process, all stepped together a control
period at a time (physics in C, the controller in NumPy over the unit's runs), and is the work
unit that :func:`ddwmr_twin.studies.runner.run_study` sends to its executor in place of
single runs (:func:`run_unit`: picklable arguments, outcomes back). Everything else about a
study stays: every outcome goes to the journal as its unit finishes, ``resume`` runs only
the runs the journal lacks, a unit whose worker died is rerun alone, Ctrl-C stops the workers
and keeps what finished, progress counts runs.

Each outcome equals :func:`~ddwmr_twin.studies.sample.run_sample`'s bit for bit (its
``wall_time_s`` aside: a unit's wall time shared among its runs); a run that fails a check of
the batch is run again alone by ``run_sample`` inside the unit, which gives its exact outcome.
So a study's figures do not depend on the path, the unit sizes or the worker count.

Unit sizes (:func:`plan_units`): the per-tick Python cost of a unit is nearly independent of
its size, so few large units are cheapest: one per worker, cut further so that a unit's
stored time series stay under :data:`MEMORY_BUDGET_BYTES`. The price is the journal's grain:
a unit's runs finish together (an interrupted study loses the units under way).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.studies.sample import SampleOutcome, outcome_of, run_sample

__all__ = ["unsupported_reason", "run_unit", "plan_units", "units_for", "MEMORY_BUDGET_BYTES",
           "MAX_UNIT_RUNS"]

MEMORY_BUDGET_BYTES = 192 * 2**20
"""Bound on the time series one unit stores while it runs [bytes] (15 float64 per control
tick and run: a 30 s run at 500 Hz takes 1.8 MB, so a unit of the eight holds up to 107
runs)."""

MAX_UNIT_RUNS = 128
"""Most runs in one unit, whatever the memory budget allows."""


def unsupported_reason(scenario: Scenario, *, plant: str | None = None) -> str | None:
    """Why a study of ``scenario`` runs sample by sample (``None``: it can be batched)."""
    from ddwmr_twin.sim.batch_loop import unsupported_reason as why  # lazy: mujoco

    return why(scenario, plant=plant)


def plan_units(scenario: Scenario, jobs: Sequence[int | None], *,
               workers: int) -> list[tuple[int | None, ...]]:
    """``jobs`` (sample indices, ``None``: the nominal run) cut into units: as few as give
    every worker one, each within :data:`MEMORY_BUDGET_BYTES` and :data:`MAX_UNIT_RUNS`;
    the count a multiple of ``workers`` so that they share the work evenly. Runs are dealt
    out in turn (like runs in every unit), in sample order within a unit."""
    from ddwmr_twin.sim.batch_loop import ROW_FLOATS

    if not jobs:
        return []
    ts = scenario.controller.period_s
    ticks = round(scenario.duration_s / ts) + 1
    per_run = ticks * ROW_FLOATS * 8
    size = max(1, min(MAX_UNIT_RUNS, MEMORY_BUDGET_BYTES // per_run))
    w = max(1, int(workers))
    count = max(w, math.ceil(len(jobs) / size))
    count = min(len(jobs), math.ceil(count / w) * w)
    return [tuple(jobs[i::count]) for i in range(count)]


def units_for(scenario: Scenario, jobs: Sequence[int | None], *, plant: str | None,
              workers: int) -> list[tuple[int | None, ...]] | None:
    """:func:`plan_units` of ``jobs`` for ``workers`` workers, or ``None`` where the
    scenario runs sample by sample (:func:`unsupported_reason`) or nothing is left to run."""
    if not jobs or unsupported_reason(scenario, plant=plant) is not None:
        return None
    return plan_units(scenario, jobs, workers=workers)


def run_unit(scenario: Scenario, spec: UncertaintySpec, jobs: Sequence[int | None], *,
             plant: str | None = None, series_rate_hz: float | None = None,
             threads: int = 1) -> list[SampleOutcome]:
    """The outcomes of the runs ``jobs`` (sample indices, ``None``: the nominal plant),
    batched in this process: the work unit of a batched study. Equal to
    ``[run_sample(scenario, spec, k, ...) for k in jobs]`` bit for bit, wall times aside.

    Args:
        scenario: a scenario :func:`unsupported_reason` accepts (``plant`` likewise).
        spec: the uncertainty (N = ``spec.samples``).
        jobs: the runs, in the order of the outcomes returned.
        plant: plant override (``"mujoco"`` or ``None``).
        series_rate_hz: rate of the decimated series of each outcome [Hz]; ``None``: none.
        threads: threads of the MuJoCo batch.
    """
    from ddwmr_twin.sim.batch_loop import run_batch

    t0 = time.perf_counter()
    params = [None if k is None else spec.sample_params(scenario.params, k) for k in jobs]
    out: list[SampleOutcome | None] = []
    again = []
    results = run_batch(scenario, params, threads=threads)
    for i, (k, result) in enumerate(zip(jobs, results, strict=True)):
        if result is None:
            out.append(None)
            again.append(i)
        else:
            out.append(outcome_of(scenario, spec, k, result, series_rate_hz=series_rate_hz,
                                  wall_time_s=math.nan))
    share = (time.perf_counter() - t0) / max(1, len(jobs) - len(again))
    done: list[SampleOutcome] = []
    for i, k in enumerate(jobs):
        o = out[i]
        if o is None:      # failed a check of the batch: alone, it gives its exact outcome
            done.append(run_sample(scenario, spec, k, plant=plant,
                                   series_rate_hz=series_rate_hz))
        else:
            done.append(_with_wall(o, share))
    return done


def _with_wall(outcome: SampleOutcome, wall_time_s: float) -> SampleOutcome:
    import dataclasses

    return dataclasses.replace(outcome, wall_time_s=wall_time_s)
