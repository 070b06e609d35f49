"""The recording of a tuning: the starting and the tuned gains on the nominal plant (two
robots, ``/plants/start`` and ``/plants/tuned``, on one time grid, the reference once), the
search's progress on its own timeline ``evaluation`` (each candidate's objective, the best so
far, the start's, and every tunable's value), and the report as the metrics document."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ddwmr_twin.io.format import format_number
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.sinks.rerun.blueprint import build_blueprint
from ddwmr_twin.sinks.rerun.documents import scenario_markdown
from ddwmr_twin.sinks.rerun.record import send_to_sinks
from ddwmr_twin.sinks.rerun.series import log_reference_series, log_series
from ddwmr_twin.sinks.rerun.style import (
    DEFAULT_LOG_RATE_HZ,
    decimation_indices,
    plant_color,
    stacked_widths,
)
from ddwmr_twin.sinks.rerun.world import log_events, log_paths, log_robot, log_world
from ddwmr_twin.tuning.objective import UNSTABLE_SCORE

__all__ = ["record_tuning", "tuning_markdown", "EVALUATION_TIMELINE"]

EVALUATION_TIMELINE = "evaluation"
"""Sequence timeline of the search: candidate number, the start 0."""


def tuning_markdown(report: dict[str, Any]) -> str:
    """Markdown of a tuning report: the tunables, the held-out comparison, the verdict, then
    the JSON."""
    obj = report["objective"]
    lines = [f"# Tuning: `{report['scenario']}`, controller {report['controller']}", "",
             f"Objective **{obj['name']}**: {obj['description']}. "
             f"{report['tuning_samples']['samples']} tuning samples (seed "
             f"{report['tuning_samples']['seed']}), {report['held_out']['samples']} held out "
             f"(seed {report['held_out']['seed']}). Verdict: **"
             + ("accepted" if report["accepted"] else "refused: " + "; ".join(report["reasons"]))
             + "**.", "", "| tunable | start | tuned |", "|---|---|---|"]
    lines += [f"| {t['name']} [{t['unit']}] | {t['start']:.5g} | {t['tuned']:.5g} |"
              for t in report["tunables"]]
    v = report.get("validation")
    if v:
        lines += ["", "| held out | start | tuned |", "|---|---|---|"]
        for label, key in (("objective", "objective"),):
            lines.append(f"| {label} [{obj['unit']}] | "
                         f"{format_number(v['start']['summary'][key])} | "
                         f"{format_number(v['tuned']['summary'][key])} |")
        for key, label in (("rrmse_x", "RRMSE X p95 [%]"), ("rrmse_y", "RRMSE Y p95 [%]"),
                           ("rrmse_theta", "RRMSE θ p95 [%]")):
            cells = [format_number((v[w]["summary"][key] or {}).get("p95"))
                     for w in ("start", "tuned")]
            lines.append(f"| {label} | {cells[0]} | {cells[1]} |")
    lines += ["", "## Report (JSON)", "", "```json",
              json.dumps({k: val for k, val in report.items() if k != "validation"},
                         indent=2, default=str), "```"]
    return "\n".join(lines)


def _log_search(rec: rr.RecordingStream, report: dict[str, Any]) -> None:
    hist = [h for h in report["search"]["history"] if h["objective"] is not None]
    seq = np.arange(len(hist))
    f = np.array([h["objective"] for h in hist], dtype=float)
    shown = np.where(f < UNSTABLE_SCORE, f, np.nan)     # an unstable candidate: a gap
    best = np.minimum.accumulate(f)
    start = np.full(len(hist), f[0])
    cols = np.column_stack([shown, np.where(best < UNSTABLE_SCORE, best, np.nan), start])
    rec.log("/tuning/objective", rr.SeriesLines(names=["candidate", "best so far", "start"],
                                                colors=[(120, 120, 120), (31, 119, 180),
                                                        (214, 39, 40)], widths=1.5),
            static=True)
    rec.send_columns("/tuning/objective",
                     indexes=[rr.TimeColumn(EVALUATION_TIMELINE, sequence=seq)],
                     columns=rr.Scalars.columns(scalars=cols))
    for i, t in enumerate(report["tunables"]):
        vals = np.array([h["values"][i] for h in hist], dtype=float)
        path = f"/tuning/tunables/{t['name'].replace('[', '_').replace(']', '')}"
        rec.log(path, rr.SeriesLines(names=[t["name"]], widths=1.5), static=True)
        rec.send_columns(path, indexes=[rr.TimeColumn(EVALUATION_TIMELINE, sequence=seq)],
                         columns=rr.Scalars.columns(scalars=vals))


def record_tuning(results: Sequence[SimulationResult], *, scenario: Scenario,
                  report: dict[str, Any], path: Path,
                  log_rate_hz: float = DEFAULT_LOG_RATE_HZ) -> Path | None:
    """Record the nominal runs ``results`` (their ``plant`` labels ``start`` and ``tuned``),
    the search's progress and ``report`` to ``path``.

    Raises:
        OutputError: the file cannot be written.
    """
    runs = list(results)
    unit = report["objective"]["unit"]

    def log(rec: rr.RecordingStream) -> None:
        r0 = runs[0]
        idx = decimation_indices(r0.n_samples, r0.control_rate_hz, log_rate_hz)
        effective_hz = r0.control_rate_hz / max(1, round(r0.control_rate_hz / log_rate_hz))
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        log_world(rec, scenario, runs, idx)
        # each run in its own colour (the chassis, the path, the series), the lines of the
        # one drawn first wider, so where the two coincide both stay visible
        widths = stacked_widths([r.plant for r in runs])
        for k, r in enumerate(runs):
            log_robot(rec, scenario, r, idx, k=k, tint=plant_color(r.plant, k))
            log_paths(rec, r, idx, k, multi=True)
            log_series(rec, r, idx, k, True, width=widths[r.plant])
        log_reference_series(rec, r0, idx)
        log_events(rec, runs)
        _log_search(rec, report)
        rec.log("/info/metrics", rr.TextDocument(tuning_markdown(report),
                                                 media_type=rr.MediaType.MARKDOWN), static=True)
        rec.log("/info/scenario", rr.TextDocument(scenario_markdown(scenario, [r0],
                                                                    effective_hz),
                                                  media_type=rr.MediaType.MARKDOWN),
                static=True)

    progress = rrb.Vertical(
        rrb.TimeSeriesView(name=f"Search: objective per candidate [{unit}]",
                           origin="/tuning/objective",
                           plot_legend=rrb.PlotLegend(rrb.Corner2D.RightTop)),
        rrb.TimeSeriesView(name="Search: tunables per candidate", origin="/tuning/tunables",
                           plot_legend=rrb.PlotLegend(rrb.Corner2D.RightTop)),
        name="Search")
    return send_to_sinks(log, blueprint=build_blueprint(runs, extra_tabs=[progress]),
                         path=path)
