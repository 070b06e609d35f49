"""The DC motor as a MuJoCo actuator plugin, ``ddwmr.dcmotor``: its C source (``dcmotor.c``),
the build into a per-user cache keyed by the mujoco version (``build``), the loader with its
version check and its search for a prebuilt library (``library``) and the config attributes
written from the parameters (``config``). See docs/model.md §3.

May import: mujoco, ctypes, the standard library, ``model``, ``errors``.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.plants.mujoco.plugin.build import SOURCE as SOURCE
    from ddwmr_twin.plants.mujoco.plugin.build import PluginUnavailable as PluginUnavailable
    from ddwmr_twin.plants.mujoco.plugin.build import cache_dir as cache_dir
    from ddwmr_twin.plants.mujoco.plugin.build import find_compiler as find_compiler
    from ddwmr_twin.plants.mujoco.plugin.config import ATTRIBUTES as ATTRIBUTES
    from ddwmr_twin.plants.mujoco.plugin.config import NSTATE as NSTATE
    from ddwmr_twin.plants.mujoco.plugin.config import PLUGIN_NAME as PLUGIN_NAME
    from ddwmr_twin.plants.mujoco.plugin.config import PLUGIN_VERSION as PLUGIN_VERSION
    from ddwmr_twin.plants.mujoco.plugin.config import motor_config as motor_config
    from ddwmr_twin.plants.mujoco.plugin.entry import load_for_mujoco as load_for_mujoco
    from ddwmr_twin.plants.mujoco.plugin.library import LIBRARY_ENV as LIBRARY_ENV
    from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin as ensure_plugin
    from ddwmr_twin.plants.mujoco.plugin.library import find_prebuilt as find_prebuilt
    from ddwmr_twin.plants.mujoco.plugin.library import load_cached as load_cached
    from ddwmr_twin.plants.mujoco.plugin.library import load_library as load_library
    from ddwmr_twin.plants.mujoco.plugin.library import loaded_library as loaded_library
    from ddwmr_twin.plants.mujoco.plugin.library import note_fallback as note_fallback
    from ddwmr_twin.plants.mujoco.plugin.library import plugin_available as plugin_available
    from ddwmr_twin.plants.mujoco.plugin.library import read_version as read_version

__all__, __getattr__, __dir__ = exports(__name__, {
    "build": ("PluginUnavailable", "cache_dir", "find_compiler", "SOURCE"),
    "config": ("PLUGIN_NAME", "PLUGIN_VERSION", "ATTRIBUTES", "NSTATE", "motor_config"),
    "library": ("ensure_plugin", "load_library", "load_cached", "loaded_library",
                "plugin_available", "note_fallback", "LIBRARY_ENV", "find_prebuilt",
                "read_version"),
    "entry": ("load_for_mujoco",),
})
