"""Loading the DC-motor actuator plugin into this process, with its version check.

:func:`ensure_plugin` builds the library into the cache if needed (:mod:`.build`), loads it
once per process and checks that the plugin ``ddwmr.dcmotor`` is registered in the libmujoco
this process uses; on any failure it raises :class:`~.build.PluginUnavailable` with a one-line
reason, and remembers it (no second attempt in the same process).

Two checks stand between a library and a libmujoco it was not built for:

- before loading, its manifest (``.json`` next to it) must name this mujoco version and the
  shipped source (a cache entry that does not is rebuilt; a library given by path is refused);
- when loaded, the library itself compares ``mj_version()`` with the header version it was
  compiled against and registers nothing on a mismatch; :func:`load_library` then reads its
  ``ddwmr_dcmotor_status()`` and refuses it with that message.

:func:`load_cached` loads an already-built cache entry without compiling; the
``mujoco.plugins`` entry point (:mod:`.entry`, called by ``import mujoco``) uses it so that
MuJoCo's own viewer (``python -m mujoco.viewer --mjcf models/ddwmr.xml``) finds the plugin.
"""

from __future__ import annotations

import ctypes
import os
import sys
from pathlib import Path

from ddwmr_twin.plants.mujoco.plugin.build import (
    Manifest,
    PluginUnavailable,
    build,
    entry_paths,
    find_compiler,
    mujoco_files,
    mujoco_module,
    source_sha256,
)
from ddwmr_twin.plants.mujoco.plugin.config import PLUGIN_NAME

__all__ = ["ensure_plugin", "load_library", "load_cached", "loaded_library",
           "plugin_available", "note_fallback", "period_function", "FALLBACK_ENV"]

FALLBACK_ENV = "DDWMR_TWIN_PLUGIN_FALLBACK_NOTED"
"""Set once the fallback line was printed, so that worker processes do not repeat it."""

_state: dict[str, object] = {}
"""``path`` and ``handle`` of the loaded library, or ``error``: why the plugin is unavailable."""


def _registered() -> bool:
    """Whether this process's libmujoco has a plugin called ``ddwmr.dcmotor``."""
    _, lib = mujoco_files()
    mj = ctypes.CDLL(str(lib))       # the loaded libmujoco (same file: same handle)
    get = mj.mjp_getPlugin
    get.restype = ctypes.c_void_p
    get.argtypes = [ctypes.c_char_p, ctypes.c_void_p]
    return bool(get(PLUGIN_NAME.encode(), None))


def _check_manifest(path: Path) -> None:
    man = path.with_suffix(".json")
    if not man.is_file():
        return                              # no manifest: the library's own check decides
    try:
        m = Manifest.from_file(man)
    except ValueError as exc:
        raise PluginUnavailable(str(exc)) from None
    mujoco = mujoco_module()
    if m.mujoco_version != mujoco.mj_versionString() or m.mj_version != mujoco.mj_version():
        raise PluginUnavailable(
            f"plugin library {path} was built for MuJoCo {m.mujoco_version} but this is "
            f"MuJoCo {mujoco.mj_versionString()}: refused (rebuild it with "
            "'python -m ddwmr_twin plugin --rebuild')")
    if m.source_sha256 != source_sha256():
        raise PluginUnavailable(f"plugin library {path} was built from another version of "
                                "dcmotor.c: refused")


def load_library(path: str | os.PathLike[str]) -> Path:
    """Load the plugin library at ``path`` into this process and check it registered.

    Returns the library's path. Loading the library already loaded is a no-op.

    Raises:
        PluginUnavailable: another plugin library is loaded already, the manifest names
            another MuJoCo, the library does not load, or it refused to register (it was
            built for another MuJoCo; its own message is given).
    """
    p = Path(path).resolve()
    loaded = _state.get("path")
    if loaded is not None:
        if loaded == p:
            return p
        raise PluginUnavailable(f"the plugin library {loaded} is loaded already; cannot load "
                                f"{p} into the same process")
    _check_manifest(p)
    try:
        handle = ctypes.CDLL(str(p), mode=os.RTLD_NOW | os.RTLD_LOCAL)
    except OSError as exc:
        raise PluginUnavailable(f"plugin library {p} does not load: "
                                f"{' '.join(str(exc).split())}") from None
    try:
        status_fn = handle.ddwmr_dcmotor_status
    except AttributeError:
        raise PluginUnavailable(f"{p} is not the ddwmr.dcmotor plugin library") from None
    status_fn.restype = ctypes.c_char_p
    status = (status_fn() or b"").decode(errors="replace")
    if status:
        raise PluginUnavailable(f"plugin library {p}: {status}")
    if not _registered():
        raise PluginUnavailable(f"plugin library {p} loaded, but {PLUGIN_NAME} is not "
                                "registered in this process's MuJoCo")
    _state["path"] = p
    _state["handle"] = handle
    return p


def ensure_plugin() -> Path:
    """Build (if needed) and load the plugin; returns the library's path.

    Raises:
        PluginUnavailable: it cannot be built or loaded here (the same reason again on later
            calls in this process).
    """
    path = _state.get("path")
    if path is not None:
        return path  # type: ignore[return-value]
    if "error" in _state:
        raise PluginUnavailable(str(_state["error"]))
    try:
        lib, _ = build()
        return load_library(lib)
    except PluginUnavailable as exc:
        _state["error"] = str(exc)
        raise


def loaded_library() -> Path | None:
    """Path of the plugin library loaded in this process, if any."""
    return _state.get("path")  # type: ignore[return-value]


def period_function():
    """The library's ``ddwmr_period(model, data, nstep, tilt_adr, cos_tip, wheel_adr, slide)
    -> int`` (a control period of the MuJoCo plant in one call, ``dcmotor.c``) as a ctypes
    function: arguments ``ctypes.c_void_p`` of ``MjModel._address`` and ``MjData._address``,
    two Python ints, a ``ctypes.c_double``, ``(ctypes.c_int * 4)`` and ``(ctypes.c_double * 3)``
    arrays; it releases the GIL while it runs. Loads the plugin first (ensure_plugin).

    The function has no ``argtypes``: the per-tick call then passes its ctypes objects as they
    are (1.0 µs a call against 2.4 µs through ``argtypes`` converters), so the arguments must
    be of exactly those types (a Python float for ``cos_tip`` raises ``ctypes.ArgumentError``).
    """
    fn = _state.get("period")
    if fn is None:
        ensure_plugin()
        fn = _state["handle"]["ddwmr_period"]  # type: ignore[index]  # its own, uncached
        fn.restype = ctypes.c_int
        _state["period"] = fn
    return fn


def plugin_available() -> tuple[bool, str]:
    """(whether the plugin is usable here, the reason when it is not), building it if needed."""
    try:
        ensure_plugin()
    except PluginUnavailable as exc:
        return False, str(exc)
    return True, ""


def note_fallback(reason: str) -> None:
    """Say once per process tree, in one line on stderr, that the Python layer runs instead."""
    if os.environ.get(FALLBACK_ENV):
        return
    os.environ[FALLBACK_ENV] = "1"
    line = " ".join(f"ddwmr-twin: the DC-motor plugin is unavailable ({reason}); using the "
                    "Python actuator layer ('python') instead".split())
    print(line, file=sys.stderr)


def load_cached() -> Path | None:
    """Load the cache entry of the plugin for this MuJoCo if it is built; never compiles.

    Returns the library's path, or ``None`` when there is no complete cache entry.

    Raises:
        PluginUnavailable: the entry is there but refused (another MuJoCo) or does not load.
    """
    lib, man = entry_paths(find_compiler())
    if lib.is_file() and man.is_file():
        return load_library(lib)
    return None
