"""The DC motor as a MuJoCo actuator plugin, ``ddwmr.dcmotor``: its C source (``dcmotor.c``),
the build into a per-user cache keyed by the mujoco version (``build``), the loader with its
version check (``library``) and the config attributes written from the parameters
(``config``). See docs/model.md §3.

May import: mujoco, ctypes, the standard library, ``model``, ``errors``.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "build": ("PluginUnavailable", "build", "cache_dir", "find_compiler", "SOURCE"),
    "config": ("PLUGIN_NAME", "ATTRIBUTES", "NSTATE", "motor_config"),
    "library": ("ensure_plugin", "load_library", "load_cached", "loaded_library",
                "plugin_available", "note_fallback"),
    "entry": ("load_for_mujoco",),
})
