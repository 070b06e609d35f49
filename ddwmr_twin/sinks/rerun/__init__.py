"""Rerun recordings of runs and studies, and live streams: ``record`` (every sink at once),
``live`` (streaming while simulating), ``world`` (3D and top view), ``series`` (time series),
``blueprint`` (the dashboard), ``documents`` (metrics and scenario), ``viewer`` (URLs),
``style`` (timeline, paths, colours), ``study`` (a Monte Carlo study).

May import: rerun, rerun-loader-mjcf, mujoco (geometry), ``sim``, ``studies``, ``io``.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.sinks.rerun.live import LiveStream as LiveStream
    from ddwmr_twin.sinks.rerun.record import log_results as log_results
    from ddwmr_twin.sinks.rerun.record import record_results as record_results
    from ddwmr_twin.sinks.rerun.record import send_to_sinks as send_to_sinks
    from ddwmr_twin.sinks.rerun.study import record_study as record_study
    from ddwmr_twin.sinks.rerun.viewer import ViewerConnectionError as ViewerConnectionError
    from ddwmr_twin.sinks.rerun.viewer import viewer_url as viewer_url

__all__, __getattr__, __dir__ = exports(__name__, {
    "record": ("record_results", "log_results", "send_to_sinks"),
    "live": ("LiveStream",),
    "study": ("record_study",),
    "viewer": ("viewer_url", "ViewerConnectionError"),
})
