"""The recording of a controller comparison: one robot, trail and set of time series per
controller (the nominal runs, on one time grid), the reference once, the comparison table as
the metrics document. Sent through :func:`~ddwmr_twin.sinks.rerun.record.send_to_sinks`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import rerun as rr

from ddwmr_twin.io.format import format_number
from ddwmr_twin.sinks.rerun.blueprint import build_blueprint
from ddwmr_twin.sinks.rerun.documents import scenario_markdown
from ddwmr_twin.sinks.rerun.physics import log_trace_series, trace_rows
from ddwmr_twin.sinks.rerun.record import send_to_sinks
from ddwmr_twin.sinks.rerun.series import log_reference_series, log_series
from ddwmr_twin.sinks.rerun.style import (
    DEFAULT_LOG_RATE_HZ,
    decimation_indices,
    plant_color,
    plant_path,
    stacked_widths,
)
from ddwmr_twin.sinks.rerun.world import (
    log_events,
    log_paths,
    log_robot,
    log_world,
    view_of,
)
from ddwmr_twin.studies.compare import SPREAD_FIGURES, ControllerComparison, figure

__all__ = ["record_comparison", "comparison_markdown"]


def comparison_markdown(summary: dict[str, Any]) -> str:
    """Markdown of a comparison: the table of figures per controller, then the JSON."""
    ctrls = summary["controllers"]
    names = list(ctrls)
    lines = [f"# Controller comparison: `{summary['scenario']}` on {summary['plant']}", ""]
    if summary.get("samples"):
        lines += [f"{summary['samples']} plant samples (±{100 * summary['spread']:g} %, seed "
                  f"{summary['seed']}) per controller; the table shows the nominal runs, "
                  "the JSON the spread.", ""]
    lines += ["| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for key, label in SPREAD_FIGURES:
        if key.startswith("fault") and all(figure(c, key) is None for c in ctrls.values()):
            continue
        # three digits, lengths in mm: the table fits the document's pane for 3 controllers
        scale = 1e3 if label.endswith("[m]") else 1.0
        shown = label[:-3] + "[mm]" if scale != 1.0 else label
        cells = ["diverged" if ctrls[n].get("diverged") else
                 format_number(figure(ctrls[n], key), 3, scale=scale) for n in names]
        lines.append(f"| {shown} | " + " | ".join(cells) + " |")
    lines += ["", "## All figures (JSON)", "", "```json",
              json.dumps(summary, indent=2, default=str), "```"]
    return "\n".join(lines)


def record_comparison(cmp: ControllerComparison, *, summary: dict[str, Any] | None = None,
                      path: Path | None = None, spawn: bool = False, connect: str | None = None,
                      log_rate_hz: float = DEFAULT_LOG_RATE_HZ) -> Path | None:
    """Record the nominal runs of ``cmp`` (those that did not diverge) to every sink asked
    for; each controller is drawn as its own robot under ``/plants/<controller>``.

    Raises:
        OutputError: the file cannot be written.
        ValueError: no run to record.
    """
    results = cmp.results()
    if not results:
        raise ValueError("no run to record: every controller diverged")
    table = summary if summary is not None else cmp.summary()

    def log(rec: rr.RecordingStream) -> None:
        r0 = results[0]
        idx = decimation_indices(r0.n_samples, r0.control_rate_hz, log_rate_hz)
        effective_hz = r0.control_rate_hz / max(1, round(r0.control_rate_hz / log_rate_hz))
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        log_world(rec, cmp.scenario, results, idx)
        widths = stacked_widths([r.plant for r in results])
        for k, r in enumerate(results):
            color = plant_color(r.plant, k)
            log_robot(rec, cmp.scenario, r, idx, k=k, tint=color)
            log_paths(rec, r, idx, k, multi=True)
            log_series(rec, r, idx, k, True, width=widths[r.plant])
            if r.trace is not None:
                log_trace_series(rec, plant_path(r.plant), r.trace, trace_rows(r.trace, idx),
                                 k, f" · {r.plant}")
        log_reference_series(rec, r0, idx)
        log_events(rec, results)
        rec.log("/info/metrics", rr.TextDocument(comparison_markdown(table),
                                                 media_type=rr.MediaType.MARKDOWN), static=True)
        first = next(o["result"] for o in cmp.nominal.values() if o["result"] is not None)
        rec.log("/info/scenario", rr.TextDocument(
            scenario_markdown(cmp.scenario, [first], effective_hz),
            media_type=rr.MediaType.MARKDOWN), static=True)

    return send_to_sinks(log, blueprint=build_blueprint(results,
                                                        **view_of(cmp.scenario)),
                         path=path, spawn=spawn, connect=connect)
