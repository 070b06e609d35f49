"""One candidate's gains evaluated over the plant samples: a Monte Carlo study of the scenario
with those gains, run by :func:`~ddwmr_twin.studies.runner.run_study` (batched where the
scenario allows it, on the executor's workers, journaled), so the objective over N samples
costs what a study of N samples costs.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ddwmr_twin.controllers import registry
from ddwmr_twin.controllers.tunables import TuningSpace
from ddwmr_twin.errors import JournalError, ParameterError, ScenarioError
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.sim.sensors import config_of
from ddwmr_twin.studies.journal import Journal
from ddwmr_twin.studies.runner import run_study
from ddwmr_twin.tuning.objective import run_figures

__all__ = ["Evaluation", "candidate_scenario", "infeasible_reason", "evaluate",
           "build_controller", "holdout_spec"]


@dataclass(frozen=True, kw_only=True)
class Evaluation:
    """The figures of one set of gains on the nominal plant and on every sample.

    Attributes:
        values: the tunables' values.
        nominal: the nominal run's figures (:func:`~ddwmr_twin.tuning.objective.run_figures`).
        samples: sample k's figures at position k.
        wall_time_s: wall-clock time of its study [s] (0 when taken from a journal).
    """

    values: tuple[float, ...]
    nominal: dict[str, Any]
    samples: tuple[dict[str, Any], ...]
    wall_time_s: float

    def record(self, *, kind: str, which: str | None, elapsed_s: float) -> dict[str, Any]:
        """The journal record of this evaluation (:mod:`ddwmr_twin.tuning.journal`)."""
        return {"kind": kind, "values": list(self.values), "which": which,
                "nominal": self.nominal, "samples": list(self.samples),
                "wall_time_s": self.wall_time_s, "elapsed_s": elapsed_s}

    @classmethod
    def of_record(cls, rec: dict[str, Any]) -> Evaluation:
        """The evaluation of a journal record."""
        return cls(values=tuple(rec["values"]), nominal=rec["nominal"],
                   samples=tuple(rec["samples"]), wall_time_s=0.0)


def candidate_scenario(scenario: Scenario, space: TuningSpace,
                       values: Sequence[float]) -> Scenario:
    """``scenario`` with its controller's tunables set to ``values``.

    Raises:
        ParameterError: the settings are not valid.
    """
    return scenario.with_changes(controller=space.apply(scenario.controller, values))


def build_controller(scenario: Scenario) -> Any:
    """The scenario's controller, designed on its design model, with the sensor chain's
    latency compensated as the simulation loop builds it."""
    latency = config_of(scenario).latency_periods
    return registry.build(scenario, latency_periods=latency)[0]


def infeasible_reason(scenario: Scenario, space: TuningSpace,
                      values: Sequence[float]) -> str | None:
    """Why these gains cannot run (settings refused, the design failed: poles that cannot be
    placed, an inner loop unstable on the design model, an LQR too fast for the rate), or
    ``None``: they can. Cheap: nothing is simulated."""
    try:
        build_controller(candidate_scenario(scenario, space, values))
    except (ParameterError, ScenarioError) as exc:
        return str(exc)
    return None


def evaluate(scenario: Scenario, space: TuningSpace, values: Sequence[float], *,
             spec: UncertaintySpec, executor: cf.Executor | None, workers: int,
             plant: str | None, journal: Path | None = None,
             progress: bool | str | None = False) -> Evaluation:
    """Run the study of ``scenario`` with the gains ``values`` on the nominal plant and the
    ``spec.samples`` samples of ``spec``; its figures.

    Args:
        journal: the study journal of this evaluation: continued if it is this study's,
            replaced if it is another's (an evaluation that finished and was journaled
            elsewhere), removed once the study is done; ``None``: none.
        progress: the study's progress display (:func:`run_study`).
    """
    sc = candidate_scenario(scenario, space, values)
    jr = None
    if journal is not None:
        plant_name = plant or sc.plant.type
        try:
            jr = Journal.open(journal, scenario=sc, spec=spec, plant=plant_name,
                              series_rate_hz=None, resume=journal.exists())
        except JournalError:
            if not journal.exists():
                raise
            journal.unlink()      # our own temporary file, of another candidate
            jr = Journal.open(journal, scenario=sc, spec=spec, plant=plant_name,
                              series_rate_hz=None, resume=False)
    t0 = time.perf_counter()
    try:
        study = run_study(sc, spec=spec, executor=executor, plant=plant, series_rate_hz=None,
                          workers=workers, journal=jr, progress=progress)
    finally:
        if jr is not None:
            jr.close()
    out = Evaluation(values=tuple(float(v) for v in values),
                     nominal=run_figures(study.nominal),
                     samples=tuple(run_figures(o) for o in study.outcomes),
                     wall_time_s=time.perf_counter() - t0)
    if jr is not None:
        with contextlib.suppress(FileNotFoundError):
            journal.unlink()   # type: ignore[union-attr]
    return out


def holdout_spec(spec: UncertaintySpec, *, samples: int, seed: int) -> UncertaintySpec:
    """The held-out samples: ``spec`` with another seed and sample count.

    Raises:
        ScenarioError: ``seed`` is the tuning's own (those samples are not held out).
    """
    if seed == spec.seed:
        raise ScenarioError(f"the held-out seed must differ from the tuning's seed {seed}: "
                            "held-out samples must be ones the tuning never saw")
    return dataclasses.replace(spec, samples=samples, seed=seed)
