"""Tuning a controller's gains over the uncertainty set, and checking them on samples the
tuning never saw.

:func:`tune` runs, for one scenario:

1. the controller's declared tunables (:mod:`ddwmr_twin.controllers.tunables`), optionally a
   subset;
2. the starting gains' study over N seeded plant samples (the evaluation every candidate is
   compared with), then the search (:mod:`~ddwmr_twin.tuning.search`, CMA-ES), each candidate
   one study of the same N samples (:mod:`~ddwmr_twin.tuning.evaluate`);
3. **held-out validation**: the starting and the tuned gains on M plant samples drawn with
   another seed (:func:`~ddwmr_twin.tuning.evaluate.holdout_spec`), with the inner loop's
   stability margins on each (:mod:`ddwmr_twin.controllers.margins`);
4. the verdict (:func:`verdict`): the tuned gains are accepted only if their objective on the
   held-out samples is lower than the starting gains', every held-out run is stable, and the
   inner loop is stable (spectral radius < 1) on every held-out plant.

Everything is journaled (:mod:`ddwmr_twin.tuning.journal`): a tuning that is interrupted and
resumed gives the result of an uninterrupted one, bit for bit.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ddwmr_twin.controllers import registry
from ddwmr_twin.controllers.cascaded import InnerLoop
from ddwmr_twin.controllers.margins import InnerLoopModel, inner_loop_margins
from ddwmr_twin.controllers.tunables import TuningSpace, space_of
from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.studies.journal import scenario_fingerprint
from ddwmr_twin.studies.runner import process_executor
from ddwmr_twin.tuning.evaluate import (
    Evaluation,
    build_controller,
    candidate_scenario,
    evaluate,
    holdout_spec,
    infeasible_reason,
)
from ddwmr_twin.tuning.journal import (
    TuneJournal,
    study_journal_path,
    tune_header,
    tune_journal_path,
)
from ddwmr_twin.tuning.objective import Objective, summary_of
from ddwmr_twin.tuning.search import SearchResult, SearchSettings, search

__all__ = ["TuneSettings", "TuneResult", "tune", "tuning_space", "verdict", "holdout_seed",
           "DEFAULT_HOLDOUT_SAMPLES", "remove_journals"]

DEFAULT_HOLDOUT_SAMPLES = 50


def holdout_seed(seed: int) -> int:
    """The default seed of the held-out samples for tuning seed ``seed``: drawn from
    (seed, a constant), never ``seed`` itself."""
    h = int(np.random.SeedSequence([seed, 0x5EED]).generate_state(1, dtype=np.uint64)[0]
            >> np.uint64(1))
    return h if h != seed else h + 1


@dataclass(frozen=True, kw_only=True)
class TuneSettings:
    """What a tuning does.

    Attributes:
        spec: the tuning samples' uncertainty (``samples`` N, ``seed``).
        objective: the objective (:class:`~ddwmr_twin.tuning.objective.Objective`).
        search: the search settings.
        holdout_samples: M, the held-out samples.
        holdout_seed: their seed (``None``: :func:`holdout_seed` of the tuning seed).
        tune: the tunables to tune, by key or name (``None``: all the controller declares).
        plant: plant override (``"mujoco"``/``"analytic"``).
        workers: worker processes.
    """

    spec: UncertaintySpec
    objective: Objective
    search: SearchSettings
    holdout_samples: int = DEFAULT_HOLDOUT_SAMPLES
    holdout_seed: int | None = None
    tune: tuple[str, ...] | None = None
    plant: str | None = None
    workers: int = 1

    @property
    def held_out(self) -> UncertaintySpec:
        """The held-out samples' uncertainty."""
        seed = holdout_seed(self.spec.seed) if self.holdout_seed is None else self.holdout_seed
        return holdout_spec(self.spec, samples=self.holdout_samples, seed=seed)


@dataclass(frozen=True, kw_only=True)
class TuneResult:
    """A finished tuning.

    Attributes:
        scenario: the scenario as given.
        tuned_scenario: the scenario with the tuned gains (the starting one if refused).
        space: the tunables.
        settings: the settings.
        found: the search's result.
        validation: ``{"start"|"tuned": {"nominal", "summary", "per_sample"}}``.
        accepted: whether the tuned gains passed the held-out checks.
        reasons: why they were refused (empty if accepted).
        wall_time_s: wall time of the whole tuning over every session [s].
    """

    scenario: Scenario
    tuned_scenario: Scenario
    space: TuningSpace
    settings: TuneSettings
    found: SearchResult
    validation: dict[str, dict[str, Any]]
    accepted: bool
    reasons: tuple[str, ...]
    wall_time_s: float


def tuning_space(scenario: Scenario, only: tuple[str, ...] | None = None) -> TuningSpace:
    """The tunables the scenario's controller declares (all, or those named in ``only`` by
    key, e.g. ``inner_poles``, or by name, e.g. ``outer_poles[1]``).

    Raises:
        ScenarioError: the controller declares none, or ``only`` names an unknown one.
    """
    resolved = registry.check(scenario)
    try:
        space = space_of(resolved.cls, scenario.controller)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None
    if not only:
        return space
    keys = {t.key for t in space.tunables} | {f"options.{t.key}" for t in space.tunables
                                               if t.options}
    unknown = [n for n in only if n not in keys and n not in space.names]
    if unknown:
        raise ScenarioError(f"--tune {unknown[0]!r} is not a tunable of controller "
                            f"{scenario.controller.type!r}; accepted: "
                            f"{', '.join(sorted(keys))} or one of {', '.join(space.names)}")
    kept = tuple(t for t in space.tunables if t.key in only or t.name in only
                 or (t.options and f"options.{t.key}" in only))
    return TuningSpace(kept)


def _identity(scenario: Scenario, space: TuningSpace, s: TuneSettings) -> dict[str, Any]:
    sp, ho = s.spec, s.held_out
    return {"scenario": scenario.name, "scenario_sha256": scenario_fingerprint(scenario),
            "plant": s.plant or scenario.plant.type,
            "uncertainty": {"spread": sp.spread, "distribution": sp.distribution,
                            "sampler": sp.sampler, "parameters": list(sp.parameters),
                            "chassis": sp.chassis, "payload_kg": sp.payload_kg,
                            "max_final_error_m": sp.max_final_error_m},
            "samples": sp.samples, "seed": sp.seed,
            "objective": s.objective.name, "energy_weight": s.objective.energy_weight,
            "tunables": [[t.name, t.initial, t.low, t.high, t.scale] for t in space.tunables],
            **s.search.identity(space.dimension),
            "holdout_samples": ho.samples, "holdout_seed": ho.seed}


def _margins(scenario: Scenario, space: TuningSpace, values: tuple[float, ...],
             spec: UncertaintySpec) -> list[dict[str, Any] | None]:
    """The inner loop's margins on the nominal plant and every held-out sample (``None``
    each if the controller has no inner loop of the paper's kind)."""
    ctrl = build_controller(candidate_scenario(scenario, space, values))
    inner = getattr(ctrl, "inner", None)
    if not isinstance(inner, InnerLoop):
        return [None] * (spec.samples + 1)
    model = InnerLoopModel.of(inner, scenario.controller_params)
    plants = [scenario.params] + [spec.sample_params(scenario.params, k)
                                  for k in range(spec.samples)]
    return [inner_loop_margins(model, p) for p in plants]


def _validation(objective: Objective, ev: Evaluation,
                margins: list[dict[str, Any] | None]) -> dict[str, Any]:
    rows = []
    for k, fig in enumerate(ev.samples):
        rows.append({"sample": k, "score": objective.score(fig), **fig,
                     "inner_loop": margins[k + 1]})
    return {"nominal": {**ev.nominal, "score": objective.score(ev.nominal),
                        "inner_loop": margins[0]},
            "summary": summary_of(objective, ev.samples), "per_sample": rows}


def verdict(validation: dict[str, dict[str, Any]], *, improved: bool) -> list[str]:
    """Why the tuned gains are refused (empty: accepted): no candidate beat the start, the
    held-out objective is not lower, a held-out run is not stable, or the inner loop is not
    stable on a held-out plant."""
    if not improved:
        return ["the search found no gains better than the starting ones on the tuning "
                "samples"]
    reasons = []
    st, tu = validation["start"]["summary"], validation["tuned"]["summary"]
    if not tu["objective"] < st["objective"]:
        reasons.append(f"on the held-out samples the tuned gains are not better: objective "
                       f"{tu['objective']:.6g} against {st['objective']:.6g} for the starting "
                       "gains")
    if tu["unstable_samples"]:
        reasons.append(f"held-out samples {', '.join(map(str, tu['unstable_samples'][:10]))} "
                       "are not stable with the tuned gains")
    rows = validation["tuned"]["per_sample"]
    bad = [r["sample"] for r in rows if r["inner_loop"] is not None
           and not r["inner_loop"]["spectral_radius"] < 1.0]
    if bad:
        reasons.append(f"the tuned inner loop is unstable on held-out samples "
                       f"{', '.join(map(str, bad[:10]))} (spectral radius >= 1)")
    return reasons


def tune(scenario: Scenario, settings: TuneSettings, *, out: str | Path | None = None,
         resume: bool = False, progress: bool | str | None = False,
         note: Callable[[str], None] | None = None) -> TuneResult:
    """Tune ``scenario``'s controller (module doc).

    Args:
        out: the tuned scenario's path; its journals are kept beside it
            (``OUT.tune.jsonl``, ``OUT.candidate.samples.jsonl``) and left in place: the
            caller removes them once its outputs are written (:func:`remove_journals`).
            ``None``: no journal.
        resume: continue the tuning of the journal beside ``out``.
        progress: the studies' progress (``"bar"``, ``"lines"`` or none).
        note: called with a line per generation and phase (``None``: silent).

    Raises:
        ScenarioError: not a tracking scenario, a controller without tunables, gains that
            cannot be designed, an unphysical spread.
        JournalError: as :meth:`TuneJournal.open`.
        StudyInterrupted: interrupted (what finished is journaled).
    """
    if scenario.mode != "tracking":
        raise ScenarioError(f"tuning needs a tracking scenario; {scenario.name!r} is "
                            f"{scenario.mode}")
    space = tuning_space(scenario, settings.tune)
    start_values = space.initial()
    why = infeasible_reason(scenario, space, start_values)
    if why is not None:
        raise ScenarioError(f"the starting gains cannot be designed: {why}")
    spec, held = settings.spec, settings.held_out
    for sp in (spec, held):
        for k in range(sp.samples):     # an unphysical spread: refused before any run
            sp.sample_params(scenario.params, k)
    say = note or (lambda text: None)
    header = tune_header(**_identity(scenario, space, settings))
    jr = TuneJournal.open(tune_journal_path(out), header, resume=resume) if out else None
    study_jr = study_journal_path(out) if out else None
    before = jr.elapsed_s if jr is not None else 0.0
    t0 = time.perf_counter()
    walls: list[float] = []
    seen: dict[tuple[float, ...], Evaluation] = {}     # candidates of this session

    def elapsed() -> float:
        return before + time.perf_counter() - t0

    try:
        with process_executor(settings.workers) as pool:
            def run(values: tuple[float, ...], sp: UncertaintySpec, kind: str,
                    which: str | None) -> Evaluation:
                cache = (jr.candidates.get(values) if kind == "candidate" else
                         jr.validations.get(which or "")) if jr is not None else None
                if cache is not None and tuple(cache["values"]) == values:
                    walls.append(float(cache["wall_time_s"]))
                    return Evaluation.of_record(cache)
                if kind == "candidate" and values in seen:
                    return seen[values]
                ev = evaluate(scenario, space, values, spec=sp, executor=pool,
                              workers=settings.workers, plant=settings.plant,
                              journal=study_jr, progress=progress)
                walls.append(ev.wall_time_s)
                if jr is not None:
                    jr.append(ev.record(kind=kind, which=which, elapsed_s=elapsed()))
                if kind == "candidate":
                    seen[values] = ev
                return ev

            say(f"tuning {len(start_values)} tunables of controller "
                f"{scenario.controller.type} on {spec.samples} samples: starting gains")
            start = run(start_values, spec, "candidate", None)
            objective = settings.objective.with_reference(start.nominal)

            def report(g: dict[str, Any]) -> None:
                say(f"generation {g['generation']}: {g['evaluations']} evaluations, best "
                    f"{settings.objective.name} {g['best_objective']:.4g} {objective.unit} "
                    f"(start {g['start_objective']:.4g}), {_minutes(g['elapsed_s'])} elapsed")

            found = search(
                space, settings=settings.search, start=start,
                objective=lambda ev: objective.aggregate(ev.samples),
                evaluate=lambda v: run(v, spec, "candidate", None),
                infeasible=lambda v: infeasible_reason(scenario, space, v),
                elapsed_s=elapsed, mean_eval_s=lambda: float(np.mean(walls)),
                on_generation=report)
            improved = found.best is not found.start and found.best.values != start.values
            validation: dict[str, dict[str, Any]] = {}
            if improved:
                say(f"held-out validation on {held.samples} samples (seed {held.seed})")
                for which, values in (("start", start.values), ("tuned", found.best.values)):
                    ev = run(values, held, "validation", which)
                    validation[which] = _validation(
                        objective, ev, _margins(scenario, space, values, held))
    finally:
        if jr is not None:
            jr.close()
    reasons = verdict(validation, improved=improved)
    tuned = candidate_scenario(scenario, space, found.best.values) if not reasons else scenario
    return TuneResult(scenario=scenario, tuned_scenario=tuned, space=space,
                      settings=dataclasses.replace(settings, objective=objective),
                      found=found, validation=validation, accepted=not reasons,
                      reasons=tuple(reasons), wall_time_s=elapsed())


def remove_journals(out: str | Path) -> None:
    """Delete the journals of the tuning whose output is ``out`` (its outputs are written)."""
    for p in (tune_journal_path(out), study_journal_path(out)):
        if p.exists():
            p.unlink()


def _minutes(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 60} min {s % 60:02d} s" if s >= 60 else f"{s} s"
