"""The search over a controller's tunables: CMA-ES (``cma``, Hansen's pycma) on the unit cube
of the :class:`~ddwmr_twin.controllers.tunables.TuningSpace`.

Why CMA-ES: the objective is a Monte Carlo study — expensive (a study per candidate), without
gradients, not smooth (the controller's bounds switch on and off) and with a few to a dozen
coordinates of very different sensitivity. CMA-ES is the standard derivative-free method for
that: it uses only the ranks of the candidates (so the penalty of an unstable sample only has
to be large), learns the scaling and correlations of the coordinates itself, and evaluates a
whole generation of candidates between two updates. scipy has no CMA-ES; its
``differential_evolution`` needs 15·d candidates per generation (far too many studies) and
Nelder–Mead stalls on such plateaus and is sequential. pycma is pure Python over NumPy,
maintained, and takes a random-number source, which makes the search reproducible.

Determinism: the search draws its normal deviates from its own ``numpy`` generator seeded by
``SearchSettings.seed`` (never NumPy's global state), each candidate is rounded
(:data:`~ddwmr_twin.controllers.tunables.SIGNIFICANT_DIGITS`) and evaluated on the same plant
samples, so the same inputs and seed give the same candidates, the same figures and the same
tuned gains, bit for bit. The wall-clock budget only decides *when* the search stops (at a
generation boundary): the report says how many generations ran, and ``generations`` set to
that number reproduces the result exactly on any machine. A candidate whose design fails (see
:func:`~ddwmr_twin.tuning.evaluate.infeasible_reason`) is redrawn, as pycma's own
``ask_and_eval`` does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin.controllers.tunables import TuningSpace
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.tuning.evaluate import Evaluation
from ddwmr_twin.tuning.objective import UNSTABLE_SCORE

__all__ = ["SearchSettings", "SearchResult", "search", "default_popsize", "optimiser_version",
           "INFEASIBLE_SCORE", "MAX_REDRAWS"]

INFEASIBLE_SCORE = 10.0 * UNSTABLE_SCORE
"""Objective of a candidate whose design fails even after :data:`MAX_REDRAWS` redraws."""
MAX_REDRAWS = 20
"""Redraws of a candidate whose design fails, before it is given :data:`INFEASIBLE_SCORE`."""


def default_popsize(dimension: int) -> int:
    """CMA-ES's default population size, 4 + ⌊3 ln d⌋."""
    return 4 + int(3.0 * math.log(dimension))


def optimiser_version() -> str:
    """``cma <version>``: the optimiser, for reports and the journal's identity."""
    import cma  # lazy: only a tuning needs it

    return f"cma {cma.__version__}"


@dataclass(frozen=True, kw_only=True)
class SearchSettings:
    """How the search runs.

    Attributes:
        seed: seed of the search's random numbers (≥ 0).
        popsize: candidates per generation (``None``: :func:`default_popsize`).
        sigma0: initial step size on the unit cube [-] (0.1: a tenth of each range).
        generations: most generations after the start (``None``: no cap).
        budget_s: wall-clock budget of the search [s] (``None``: none): a generation
            starts only if it is expected to end within it (and the time ``reserve_s``
            keeps for afterwards).
        tolx: the search has converged when its steps on the unit cube are below this.
    """

    seed: int
    popsize: int | None = None
    sigma0: float = 0.1
    generations: int | None = None
    budget_s: float | None = None
    tolx: float = 1e-3

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"the search seed must be a whole number >= 0, got "
                                 f"{self.seed!r}")
        if self.popsize is not None and (not isinstance(self.popsize, int)
                                         or self.popsize < 2):
            raise ParameterError(f"popsize must be a whole number >= 2, got {self.popsize!r}")
        if not 0.0 < self.sigma0 <= 0.5:
            raise ParameterError(f"sigma0 must be in (0, 0.5], got {self.sigma0!r}")
        if self.generations is not None and self.generations < 0:
            raise ParameterError(f"generations must be >= 0, got {self.generations!r}")

    def identity(self, dimension: int) -> dict[str, Any]:
        """What of these settings decides the result (the journal compares it)."""
        return {"optimiser": optimiser_version(), "search_seed": self.seed,
                "popsize": self.popsize or default_popsize(dimension),
                "sigma0": self.sigma0, "tolx": self.tolx}


@dataclass(frozen=True, kw_only=True)
class SearchResult:
    """What the search found.

    Attributes:
        start: the starting gains' evaluation.
        best: the best evaluation (the start if nothing beat it).
        best_objective, start_objective: their objectives.
        history: one row per candidate: generation (0: the start), values, objective,
            ``infeasible`` (the reason, or ``None``), stable samples.
        generations: generations run after the start.
        evaluations: candidates evaluated (the start counted; redrawn ones not).
        stopped: why the search stopped (``"converged: ..."``, ``"generations"``,
            ``"budget"``).
    """

    start: Evaluation
    best: Evaluation
    start_objective: float
    best_objective: float
    history: tuple[dict[str, Any], ...]
    generations: int
    evaluations: int
    stopped: str


def search(space: TuningSpace, *, settings: SearchSettings, start: Evaluation,
           objective: Callable[[Evaluation], float],
           evaluate: Callable[[tuple[float, ...]], Evaluation],
           infeasible: Callable[[tuple[float, ...]], str | None],
           elapsed_s: Callable[[], float], mean_eval_s: Callable[[], float],
           reserve_s: Callable[[float], float] = lambda per_eval: 0.0,
           on_generation: Callable[[dict[str, Any]], None] | None = None) -> SearchResult:
    """Minimise ``objective(evaluate(values))`` over ``space`` from ``start`` (module doc).

    Args:
        start: the evaluation of the starting gains (generation 0).
        objective: the figure to minimise of an evaluation.
        evaluate: runs (or takes from a journal) the evaluation of some values.
        infeasible: why some values cannot run, or ``None``.
        elapsed_s: the tuning's wall time so far [s] (all sessions).
        mean_eval_s: the mean wall time of one evaluation so far [s].
        reserve_s: the time to keep for after the search [s], given ``mean_eval_s()``.
        on_generation: called after each generation with its summary (progress).
    """
    import cma  # lazy: only a tuning needs it

    d = space.dimension
    lam = settings.popsize or default_popsize(d)
    rng = np.random.default_rng(np.random.SeedSequence([settings.seed, d, lam]))

    def randn(*shape: int) -> np.ndarray:
        return rng.standard_normal(shape)

    opts = {"bounds": [0.0, 1.0], "popsize": lam, "randn": randn, "seed": math.nan,
            "verbose": -9, "verb_log": 0, "verb_disp": 0, "tolx": settings.tolx,
            "maxiter": 10**9, "maxfevals": math.inf}
    x0 = [min(1.0, max(0.0, u)) for u in space.initial_unit()]
    es = cma.CMAEvolutionStrategy(x0, settings.sigma0, opts)
    f_start = objective(start)
    best, f_best = start, f_start
    history: list[dict[str, Any]] = [_row(0, start, f_start, None)]
    gen, stopped = 0, ""
    while True:
        if settings.generations is not None and gen >= settings.generations:
            stopped = "generations"
            break
        stop = es.stop()
        if stop:
            stopped = "converged: " + ", ".join(f"{k} {v:g}" if isinstance(v, float) else k
                                                for k, v in stop.items())
            break
        if settings.budget_s is not None:
            per = mean_eval_s()
            if elapsed_s() + lam * per + reserve_s(per) > settings.budget_s:
                stopped = "budget"
                break
        gen += 1
        xs = es.ask()
        fs = []
        for i in range(lam):
            x = np.asarray(xs[i], dtype=float)
            values = space.values(x)
            why = infeasible(values)
            redraws = 0
            while why is not None and redraws < MAX_REDRAWS:
                x = np.asarray(es.ask(1)[0], dtype=float)
                values = space.values(x)
                why = infeasible(values)
                redraws += 1
            xs[i] = x
            if why is not None:
                fs.append(INFEASIBLE_SCORE)
                history.append({"generation": gen, "values": list(values),
                                "objective": None, "infeasible": why, "stable": None})
                continue
            ev = evaluate(values)
            f = objective(ev)
            fs.append(f)
            history.append(_row(gen, ev, f, None))
            if f < f_best:
                best, f_best = ev, f
        es.tell(xs, fs)
        if on_generation is not None:
            on_generation({"generation": gen, "best_objective": f_best,
                           "start_objective": f_start, "evaluations": _count(history),
                           "elapsed_s": elapsed_s(), "generation_best": min(fs)})
    return SearchResult(start=start, best=best, start_objective=f_start,
                        best_objective=f_best, history=tuple(history), generations=gen,
                        evaluations=_count(history), stopped=stopped)


def _row(gen: int, ev: Evaluation, f: float, why: str | None) -> dict[str, Any]:
    return {"generation": gen, "values": list(ev.values), "objective": f, "infeasible": why,
            "stable": sum(1 for s in ev.samples if s.get("stable"))}


def _count(history: list[dict[str, Any]]) -> int:
    return sum(1 for h in history if h["infeasible"] is None)
