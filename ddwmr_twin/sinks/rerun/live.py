"""Live streaming of runs to Rerun viewers while they are simulated."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import rerun as rr

from ddwmr_twin.sim.loop import reference_series
from ddwmr_twin.sim.result import PlantTrace, SimulationResult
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
    log_robot_geometry,
    log_robot_poses,
    log_world,
    view_of,
)

__all__ = ["LiveStream"]


def _no_rows(names: tuple[str, ...] = ("chassis",)) -> PlantTrace:
    """An empty trace: the run to come will carry one (for the blueprint's titles)."""
    e = np.zeros(0)
    return PlantTrace(sample_index=np.zeros(0, int), time_s=e, body_names=names,
                      body_pos_m=np.zeros((0, 1, 3)), body_quat_wxyz=np.zeros((0, 1, 4)),
                      wheel_angle_rad=np.zeros((0, 2)), contact_names=(),
                      contact_point_m=np.zeros((0, 0, 3)), contact_force_n=np.zeros((0, 0, 3)),
                      contact_normal_force_n=np.zeros((0, 0)),
                      wheel_slip_velocity_m_s=np.zeros((0, 2, 3)))


def _preview_result(scenario: Scenario, plant: str, duration_s: float,
                    traced: bool) -> SimulationResult:
    """A result that holds only what is known before a run: the time grid, the reference
    and the start pose (for the static scene and the blueprint of a live stream);
    ``traced``: the run will carry MuJoCo's trace."""

    ts = scenario.controller.period_s
    n = round(duration_s / ts)
    t = np.arange(n + 1, dtype=float) * ts
    x_ref, y_ref, th_ref = reference_series(scenario, t, scenario.initial_pose.theta_rad)
    pose = scenario.initial_pose
    one = np.ones_like(t)
    two = np.zeros((t.size, 2))
    nan = np.full_like(t, np.nan)
    return SimulationResult(
        scenario=scenario.name, plant=plant, mode=scenario.mode, time_s=t,
        x_m=pose.x_m * one, y_m=pose.y_m * one, theta_rad=pose.theta_rad * one,
        x_ref_m=x_ref, y_ref_m=y_ref, theta_ref_rad=th_ref, nu_m_s=nan, omega_rad_s=nan,
        nu_ref_m_s=nan, omega_ref_rad_s=nan, voltage_v=two, current_a=two,
        wheel_speed_rad_s=two, back_emf_v=two, physics_timestep_s=math.nan,
        control_rate_hz=scenario.controller.rate_hz, wall_time_s=math.nan,
        info={"params": scenario.params}, trace=_no_rows() if traced else None)

class LiveStream:
    """Streams runs to live Rerun viewers *while they are simulated* (``--spawn``,
    ``--connect``).

    Give :meth:`observer` to :func:`ddwmr_twin.sim.loop.run` as its ``observer``: every
    observer period (0.2 s of simulated time by default) the new samples are sent with
    ``send_columns``, so the viewer fills in as the simulation goes; the static scene and
    the blueprint go first, the metrics and events last (:meth:`finish`). Only new samples
    are sent each time: the stream grows linearly with the run.

    Args:
        scenario: the scenario about to run.
        plants: the plants that will run, in order (``["mujoco"]``, or both with compare).
        spawn: start a viewer on the default port and stream to it.
        connect: stream to a running viewer at this URL (see :func:`viewer_url`) or ``None``.
        log_rate_hz: logging rate [Hz].
        duration_s: simulated time of the runs [s] (default: the scenario's).
        traced: the MuJoCo runs will carry MuJoCo's trace (``run(capture_rate_hz=…)``, as
            the CLI asks for): the 3D view and the contact plots are laid out for it.

    Raises:
        ViewerConnectionError: no viewer could be reached (before anything is simulated).
    """

    def __init__(self, scenario: Scenario, *, plants: Sequence[str], spawn: bool = False,
                 connect: str | None = None, log_rate_hz: float = DEFAULT_LOG_RATE_HZ,
                 duration_s: float | None = None, traced: bool = True) -> None:

        live, problems = viewer_urls(spawn=spawn, connect=connect)
        if not live:
            raise ViewerConnectionError("; ".join(problems) or "no live viewer asked for")
        self.urls = live
        self.scenario = scenario
        self.log_rate_hz = float(log_rate_hz)
        duration = scenario.duration_s if duration_s is None else float(duration_s)
        previews = [_preview_result(scenario, p, duration, traced and p == "mujoco")
                    for p in plants]
        self._plants = list(plants)
        self._multi = len(previews) > 1
        self._widths = stacked_widths(self._plants) if self._multi else \
            {p: SERIES_WIDTH for p in self._plants}
        self._rec = rr.RecordingStream(APPLICATION_ID)
        self._rec.set_sinks(*[rr.GrpcSink(u) for u in live])
        self._rec.send_blueprint(build_blueprint(previews, **view_of(scenario)),
                                 make_active=True, make_default=True)
        rec = self._rec
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        full_idx = decimation_indices(previews[0].n_samples, previews[0].control_rate_hz,
                                      self.log_rate_hz)
        log_world(rec, scenario, previews, full_idx)
        log_reference_series(rec, previews[0], full_idx)
        self._stride = int(full_idx[1] - full_idx[0]) if full_idx.size > 1 else 1
        self._robots: dict[str, tuple[Any, Any]] = {}
        self._last: dict[str, int] = {}

    def observer(self, plant: str):
        """The observer for the run on ``plant``: call it with each growing prefix."""
        k = self._plants.index(plant)

        def observe(prefix: SimulationResult) -> None:
            self._send(prefix, k)

        return observe

    def _send(self, prefix: SimulationResult, k: int) -> None:
        rec = self._rec
        plant = prefix.plant
        if plant not in self._robots:
            ghost = self._multi and plant == "analytic"
            self._robots[plant] = log_robot_geometry(rec, self.scenario, prefix, ghost=ghost)
            self._last[plant] = -1
        last = self._last[plant]
        n = prefix.n_samples
        first = last + self._stride if last >= 0 else 0
        new = np.arange(first, n, self._stride)
        if new.size == 0:
            return
        model, logger = self._robots[plant]
        log_robot_poses(rec, model, logger, prefix, new, since=last)
        # the trail joins the previous logged sample to the new ones
        with_prev = np.concatenate([[last], new]) if last >= 0 else new
        log_paths(rec, prefix, with_prev, k, multi=self._multi)
        log_series(rec, prefix, new, k, self._multi, width=self._widths[plant])
        if prefix.trace is not None:
            log_trace_series(rec, plant_path(plant), prefix.trace,
                             trace_rows(prefix.trace, new, last), k,
                             f" · {plant}" if self._multi else "")
        self._last[plant] = int(new[-1])

    def finish(self, results: Sequence[SimulationResult],
               metrics: dict[str, Any] | None = None) -> None:
        """Send what is known at the end (events, metrics, scenario), flush and close."""

        rec = self._rec
        try:
            both = pair(results)
            if both is not None:
                log_agreement_series(rec, *both, decimation_indices(
                    both[0].n_samples, both[0].control_rate_hz, self.log_rate_hz))
            log_events(rec, results)
            effective = results[0].control_rate_hz / self._stride if results else math.nan
            rec.log("/info/metrics", rr.TextDocument(metrics_markdown(metrics, results),
                                                     media_type=rr.MediaType.MARKDOWN),
                    static=True)
            rec.log("/info/scenario",
                    rr.TextDocument(scenario_markdown(self.scenario, results, effective),
                                    media_type=rr.MediaType.MARKDOWN), static=True)
            rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            raise ViewerConnectionError(
                f"streaming to {', '.join(self.urls)} failed: {exc}") from None
        finally:
            rec.disconnect()
