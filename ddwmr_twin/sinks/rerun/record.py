"""Recordings of finished runs: every sink at once (file, spawned viewer, running viewer).

:func:`record_results` sends one or two finished runs (the MuJoCo twin and, with
``--compare``, the analytic model) to any combination of sinks at once: an ``.rrd`` file
(written atomically), a spawned viewer, and a running viewer (gRPC). All sinks receive the
same data through one :class:`rerun.RecordingStream` with several sinks
(``RecordingStream.set_sinks``), together with a default blueprint (the dashboard layout).
:func:`send_to_sinks` is that mechanism, shared with the study recordings.

Everything is logged on the duration timeline ``sim_time`` [s], decimated from the control
rate by a whole stride to ``log_rate_hz`` (the last sample is always kept), and batched with
``send_columns``: one call per entity for all samples, so the cost is linear in the run length.
Entity layout and choices: ``docs/recording.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import rerun as rr
import rerun.blueprint as rrb

from ddwmr_twin.errors import OutputError
from ddwmr_twin.io.outputs import atomic_path, set_default_mode
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.sinks.rerun.blueprint import build_blueprint
from ddwmr_twin.sinks.rerun.compare import log_agreement_series, pair
from ddwmr_twin.sinks.rerun.documents import metrics_markdown, scenario_markdown
from ddwmr_twin.sinks.rerun.physics import log_trace_series, trace_rows
from ddwmr_twin.sinks.rerun.series import log_reference_series, log_series
from ddwmr_twin.sinks.rerun.style import (
    APPLICATION_ID,
    DEFAULT_LOG_RATE_HZ,
    FLUSH_TIMEOUT_S,
    SERIES_WIDTH,
    decimation_indices,
    plant_path,
    stacked_widths,
)
from ddwmr_twin.sinks.rerun.viewer import ViewerConnectionError, viewer_urls
from ddwmr_twin.sinks.rerun.world import (
    log_events,
    log_paths,
    log_robot,
    log_world,
    view_of,
)

__all__ = ["log_results", "record_results", "send_to_sinks"]


def log_results(rec: rr.RecordingStream, results: Sequence[SimulationResult], *,
                scenario: Scenario, metrics: dict[str, Any] | None = None,
                log_rate_hz: float = DEFAULT_LOG_RATE_HZ) -> None:
    """Log ``results`` (one or several plants of one scenario) to the stream ``rec``.

    Args:
        rec: an open recording stream (sinks already set).
        results: the runs; all on the same time grid, one per plant.
        scenario: the scenario they ran.
        metrics: the metrics dict (``api.scenario_metrics``; with ``--compare`` it holds the
            analytic one under ``"analytic"``), attached as a text document.
        log_rate_hz: logging rate [Hz].
    """

    if not results:
        raise ValueError("record_results needs at least one result")
    plants = [r.plant for r in results]
    if len(set(plants)) != len(plants):
        raise ValueError(f"one result per plant, got plants {plants}")
    r0 = results[0]
    idx = decimation_indices(r0.n_samples, r0.control_rate_hz, log_rate_hz)
    for r in results[1:]:
        if r.n_samples != r0.n_samples:
            raise ValueError("the results to record must share one time grid")
    effective_hz = r0.control_rate_hz / max(1, round(r0.control_rate_hz / log_rate_hz))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    # the top view: 2D has its y axis pointing down on screen; a static mirror puts y up
    # (the logged values stay the true x, y [m])
    rec.log("/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    log_world(rec, scenario, results, idx)
    multi = len(results) > 1
    widths = stacked_widths(plants) if multi else {r0.plant: SERIES_WIDTH}
    for k, r in enumerate(results):
        log_robot(rec, scenario, r, idx, ghost=multi and r.plant == "analytic")
        log_paths(rec, r, idx, k, multi=multi)
        log_series(rec, r, idx, k, multi, width=widths[r.plant])
        if r.trace is not None:
            log_trace_series(rec, plant_path(r.plant), r.trace, trace_rows(r.trace, idx), k,
                             f" · {r.plant}" if multi else "")
    both = pair(results)
    if both is not None:
        log_agreement_series(rec, *both, idx)
    log_reference_series(rec, r0, idx)
    log_events(rec, results)
    rec.log("/info/metrics", rr.TextDocument(metrics_markdown(metrics, results),
                                             media_type=rr.MediaType.MARKDOWN), static=True)
    rec.log("/info/scenario", rr.TextDocument(scenario_markdown(scenario, results, effective_hz),
                                              media_type=rr.MediaType.MARKDOWN), static=True)

def send_to_sinks(log: Callable[[rr.RecordingStream], None], *, blueprint: rrb.Blueprint,
                  path: Path | None = None, spawn: bool = False, connect: str | None = None,
                  application_id: str = APPLICATION_ID) -> Path | None:
    """Open one recording stream on every sink asked for, send ``blueprint`` and what ``log``
    logs, flush and close. The mechanism of every recording (runs and studies).

    Args:
        log: logs the content to the open stream.
        blueprint: the default layout.
        path: ``.rrd`` file to write (atomically: a temporary file renamed when complete).
        spawn: start a Rerun viewer on the default port and stream to it.
        connect: stream to a running viewer at this gRPC URL (``""``: the local default
            ``rerun+http://127.0.0.1:9876/proxy``); ``None``: no connection.
        application_id: Rerun application id of the recording.

    Returns:
        The recording path if one was written, else ``None``.

    Raises:
        OutputError: the file cannot be written.
        ViewerConnectionError: a live viewer could not be reached (the file, if any, has
            been written completely).
    """
    if path is None and not spawn and connect is None:
        return None
    live, problems = viewer_urls(spawn=spawn, connect=connect)

    def stream(tmp: Path | None) -> None:
        sinks: list[Any] = [rr.GrpcSink(u) for u in live]
        if tmp is not None:
            sinks.append(rr.FileSink(str(tmp)))
        if not sinks:
            return
        rec = rr.RecordingStream(application_id)
        rec.set_sinks(*sinks)
        rec.send_blueprint(blueprint, make_active=True, make_default=True)
        log(rec)
        try:
            rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        except RuntimeError as exc:  # a gRPC sink that never connected, a file that failed
            if not live:
                raise OutputError(f"recording {str(path)!r}: {exc}") from None
            problems.append(f"streaming to {', '.join(live)} failed: {exc}")
        finally:
            rec.disconnect()

    if path is None:
        stream(None)
    else:
        try:
            with atomic_path(path) as tmp:
                stream(tmp)
                if not tmp.is_file() or tmp.stat().st_size == 0:
                    raise OutputError(f"recording {str(path)!r}: Rerun wrote no data")
                set_default_mode(tmp)  # Rerun's file sink may have made the file anew
        except OSError as exc:
            if isinstance(exc, OutputError):
                raise
            raise OutputError(f"recording {str(path)!r}: {exc}") from None
    if problems:
        done = f"; the recording {str(path)!r} was written" if path is not None else ""
        raise ViewerConnectionError("; ".join(problems) + done)
    return Path(path) if path is not None else None


def record_results(results: Sequence[SimulationResult], *, scenario: Scenario,
                   metrics: dict[str, Any] | None = None, path: Path | None = None,
                   spawn: bool = False, connect: str | None = None,
                   log_rate_hz: float = DEFAULT_LOG_RATE_HZ) -> Path | None:
    """Send ``results`` to every sink asked for, all at once, with the default blueprint.

    Args:
        results: one result, or ``[twin, analytic]`` (``--compare``): both plants land in
            one recording under ``/plants/<plant>``.
        scenario: the scenario they ran (its TOML text is attached).
        metrics: the metrics dict, attached as a markdown document.
        path, spawn, connect: the sinks (see :func:`send_to_sinks`).
        log_rate_hz: logging rate [Hz] (the results are decimated by a whole stride).

    Returns:
        The recording path if one was written, else ``None``.

    Raises:
        OutputError: the file cannot be written.
        ViewerConnectionError: a live viewer could not be reached (the file, if any, has
            been written).
    """
    results = list(results)
    if path is None and not spawn and connect is None:
        return None
    return send_to_sinks(
        lambda rec: log_results(rec, results, scenario=scenario, metrics=metrics,
                                log_rate_hz=log_rate_hz),
        blueprint=build_blueprint(results, **view_of(scenario)), path=path,
        spawn=spawn, connect=connect)
