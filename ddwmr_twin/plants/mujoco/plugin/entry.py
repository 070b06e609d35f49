"""The ``mujoco.plugins`` entry point: ``import mujoco`` calls :func:`load_for_mujoco`.

It loads the DC-motor plugin if it is already built (``python -m ddwmr_twin plugin``; or the
prebuilt library of ``$DDWMR_TWIN_PLUGIN_LIBRARY``, or one built earlier in the cache: see
:func:`~.library.load_cached`), so that MuJoCo's own viewer opens ``models/ddwmr.xml`` with
its motors. This module imports nothing of
the twin at import time: ``import mujoco`` may be running because one of the twin's modules
is being imported, and the loader is then imported on demand or skipped (our own code loads
the plugin when it needs it). It never compiles, never raises and prints nothing.
"""

from __future__ import annotations

__all__ = ["load_for_mujoco"]


def load_for_mujoco() -> None:
    """Load an already-built cache entry of the plugin, if there is one; never raises."""
    try:
        # lazy: runs inside `import mujoco`, which one of the twin's modules may be running
        from ddwmr_twin.plants.mujoco.plugin.library import load_cached

        load_cached()
    except Exception:   # whatever happens, ``import mujoco`` must not break
        return
