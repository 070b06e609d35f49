"""Rerun recordings of runs and studies, and live streams: ``record`` (every sink at once),
``live`` (streaming while simulating), ``world`` (3D and top view), ``series`` (time series),
``blueprint`` (the dashboard), ``documents`` (metrics and scenario), ``viewer`` (URLs),
``style`` (timeline, paths, colours), ``study`` (a Monte Carlo study).

May import: rerun, rerun-loader-mjcf, mujoco (geometry), ``sim``, ``studies``, ``io``.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "record": ("record_results", "log_results", "send_to_sinks"),
    "live": ("LiveStream",),
    "study": ("record_study",),
    "viewer": ("viewer_url", "ViewerConnectionError"),
})
