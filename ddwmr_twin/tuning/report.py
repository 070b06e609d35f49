"""The report of a tuning, JSON-ready (``tune --json``), and its reduction to a few lines.

Keys: ``scenario``, ``controller``, ``plant``, ``objective`` {``name``, ``unit``,
``description``, ``energy_weight``}, ``uncertainty`` {spread, distribution, sampler,
parameters, chassis, payload_kg}, ``tuning_samples`` {``samples``, ``seed``},
``held_out`` {``samples``, ``seed``}, ``tunables`` [{``name``, ``unit``, ``scale``,
``low``, ``high``, ``start``, ``tuned``}], ``search`` {``optimiser``, ``seed``,
``popsize``, ``sigma0``, ``generations``, ``evaluations``, ``stopped``, ``budget_s``,
``start_objective``, ``best_objective``, ``history``}, ``tuning`` {``start``, ``tuned``:
{``nominal``, ``summary``}} (on the tuning samples), ``validation`` {``start``, ``tuned``:
{``nominal``, ``summary``, ``per_sample``}} (on the held-out samples, each row with its
figures, score and ``inner_loop`` margins; absent when nothing beat the start),
``inner_loop`` {``start``, ``tuned``: worst margins over the held-out plants},
``accepted``, ``reasons``, ``wall_time_s``, ``workers``.
"""

from __future__ import annotations

from typing import Any

from ddwmr_twin.tuning.objective import summary_of
from ddwmr_twin.tuning.tune import TuneResult

__all__ = ["tune_report", "worst_margins"]


def worst_margins(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The worst inner-loop figures over held-out rows: largest spectral radius, smallest
    upward gain margin (``None``: at least the searched limit everywhere), largest downward
    one, smallest delay margin [s]."""
    m = [r["inner_loop"] for r in rows if r.get("inner_loop") is not None]
    if not m:
        return None
    ups = [x["gain_margin_up"] for x in m if x["gain_margin_up"] is not None]
    delays = [x["delay_margin_s"] for x in m if x["delay_margin_s"] is not None]
    return {"spectral_radius_max": max(x["spectral_radius"] for x in m),
            "gain_margin_up_min": min(ups) if ups else None,
            "gain_margin_down_max": max(x["gain_margin_down"] for x in m),
            "delay_margin_min_s": min(delays) if delays else None}


def tune_report(result: TuneResult, *, workers: int | None = None) -> dict[str, Any]:
    """The JSON report of ``result`` (module doc)."""
    s, f, space = result.settings, result.found, result.space
    obj = s.objective
    spec, held = s.spec, s.held_out
    search = s.search
    out: dict[str, Any] = {
        "scenario": result.scenario.name, "controller": result.scenario.controller.type,
        "plant": s.plant or result.scenario.plant.type,
        "objective": {"name": obj.name, "unit": obj.unit, "description": obj.describe(),
                      "energy_weight": obj.energy_weight if obj.needs_reference else None},
        "uncertainty": {"spread": spec.spread, "distribution": spec.distribution,
                        "sampler": spec.sampler, "parameters": list(spec.parameters),
                        "chassis": spec.chassis, "payload_kg": spec.payload_kg,
                        "max_final_error_m": spec.max_final_error_m},
        "tuning_samples": {"samples": spec.samples, "seed": spec.seed},
        "held_out": {"samples": held.samples, "seed": held.seed},
        "tunables": [{"name": t.name, "unit": t.unit, "scale": t.scale, "low": t.low,
                      "high": t.high, "start": a, "tuned": b}
                     for t, a, b in zip(space.tunables, f.start.values, f.best.values,
                                        strict=True)],
        "search": {**search.identity(space.dimension), "generations": f.generations,
                   "generations_cap": search.generations, "evaluations": f.evaluations,
                   "stopped": f.stopped, "budget_s": search.budget_s,
                   "start_objective": f.start_objective, "best_objective": f.best_objective,
                   "history": list(f.history)},
        "tuning": {name: {"nominal": ev.nominal, "summary": summary_of(obj, ev.samples)}
                   for name, ev in (("start", f.start), ("tuned", f.best))},
        "accepted": result.accepted, "reasons": list(result.reasons),
        "wall_time_s": result.wall_time_s, "workers": workers,
    }
    if result.validation:
        out["validation"] = result.validation
        out["inner_loop"] = {k: worst_margins(v["per_sample"])
                             for k, v in result.validation.items()}
    return out
