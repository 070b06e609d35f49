"""Loading the DC-motor actuator plugin into this process, with its version check.

:func:`ensure_plugin` finds a library, loads it once per process and checks that the plugin
``ddwmr.dcmotor`` is registered in the libmujoco this process uses; on any failure it raises
:class:`~ddwmr_twin.errors.PluginUnavailable` with a one-line reason, and remembers it (no
second attempt in the same process). The library it loads, first found:

1. ``$DDWMR_TWIN_PLUGIN_LIBRARY`` (:data:`LIBRARY_ENV`), a prebuilt library named by path
   (e.g. shipped with an installation that has no C compiler). Refused (another plugin
   version or MuJoCo, not loadable) with a C compiler present, it is ignored with a
   :class:`~ddwmr_twin.errors.PluginWarning` and the cache entry below is built instead;
   without one, the refusal is the reason the plugin is unavailable.
2. With a C compiler: the cache entry of this source, compiler and MuJoCo, built if missing
   or stale (:func:`~.build.build`).
3. Without one: the newest cache entry built earlier (by any compiler) for this MuJoCo,
   platform and source whose version string matches (:func:`find_prebuilt`).

Three checks stand between a library and a libmujoco it was not built for, or a Python side
it does not match:

- its manifest (``.json`` next to it), if any, must name this mujoco version and the shipped
  source (a cache entry that does not is rebuilt; a library given by path is refused);
- its version string (``ddwmr_dcmotor_abi`` in ``dcmotor.c``), read from the file before it
  is loaded, must name :data:`~.config.PLUGIN_VERSION`, this MuJoCo and
  :data:`~.config.NSTATE` state values: a mismatch is refused in one line naming both
  versions, and no code of the library runs;
- when loaded, the library itself compares ``mj_version()`` with the header version it was
  compiled against and registers nothing on a mismatch; :func:`load_library` then reads its
  ``ddwmr_dcmotor_status()`` and refuses it with that message.

:func:`load_cached` loads an already-built library (1 or a cache entry) without compiling;
the ``mujoco.plugins`` entry point (:mod:`.entry`, called by ``import mujoco``) uses it so
that MuJoCo's own viewer (``python -m mujoco.viewer --mjcf models/ddwmr.xml``) finds the
plugin. Warnings go through :func:`warnings.warn` (:class:`~ddwmr_twin.errors.PluginWarning`).
"""

from __future__ import annotations

import ctypes
import os
import re
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

from ddwmr_twin.errors import PluginWarning
from ddwmr_twin.plants.mujoco.plugin.build import (
    Manifest,
    PluginUnavailable,
    build,
    cache_dir,
    entry_paths,
    find_compiler,
    mujoco_files,
    mujoco_module,
    source_sha256,
)
from ddwmr_twin.plants.mujoco.plugin.config import NSTATE, PLUGIN_NAME, PLUGIN_VERSION

__all__ = ["ensure_plugin", "load_library", "load_cached", "loaded_library",
           "plugin_available", "note_fallback", "period_function", "FALLBACK_ENV",
           "LIBRARY_ENV", "LibraryVersion", "read_version", "check_version", "find_prebuilt"]

FALLBACK_ENV = "DDWMR_TWIN_PLUGIN_FALLBACK_NOTED"
"""Set once the fallback warning was emitted, so that worker processes do not repeat it."""

LIBRARY_ENV = "DDWMR_TWIN_PLUGIN_LIBRARY"
"""Path of a prebuilt plugin library to use (checked like any other)."""

_QUIET_ENV = "DDWMR_TWIN_QUIET_LOAD"
"""Set while this loader loads a library: its own refusal line on stderr is then left out
(the loader raises with the same reason)."""

_MARKER = b"@(#)ddwmr.dcmotor "
_FIELDS = re.compile(rb"plugin_version=(-?\d+) mujoco=(\d+) nstate=(\d+) "
                     rb"source_sha256=([0-9a-f]{64}|unknown);")


@dataclass(frozen=True)
class LibraryVersion:
    """A plugin library's version string (``ddwmr_dcmotor_abi`` in ``dcmotor.c``).

    Attributes:
        plugin_version: its ``DDWMR_PLUGIN_VERSION`` (the Python side expects
            :data:`~.config.PLUGIN_VERSION`).
        mj_version: the MuJoCo header version it was compiled against (``mj_version()``
            form: 4002000 for 4.2.0).
        nstate: its plugin state values per instance.
        source_sha256: the SHA-256 of its source as the builder passed it ("unknown": built
            by hand).
    """

    plugin_version: int
    mj_version: int
    nstate: int
    source_sha256: str

    @property
    def mujoco_version(self) -> str:
        """The MuJoCo version as text ("4.2.0")."""
        v = self.mj_version
        return f"{v // 1000000}.{v // 1000 % 1000}.{v % 1000}"


def read_version(path: str | os.PathLike[str]) -> LibraryVersion | None:
    """The version string in the file at ``path``, read without loading it; ``None`` when it
    has none (not the plugin library, or one built before version strings).

    Raises:
        PluginUnavailable: the file cannot be read.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise PluginUnavailable(f"plugin library {path} cannot be read: "
                                f"{exc.strerror or exc}") from None
    at = data.find(_MARKER)
    if at < 0:
        return None
    m = _FIELDS.match(data, at + len(_MARKER))
    if m is None:
        return None
    return LibraryVersion(plugin_version=int(m[1]), mj_version=int(m[2]), nstate=int(m[3]),
                          source_sha256=m[4].decode())


def check_version(path: str | os.PathLike[str]) -> LibraryVersion:
    """The library's version string, checked against this Python side and this MuJoCo.

    Raises:
        PluginUnavailable: no version string, another plugin version, another MuJoCo or
            another state size (one line naming both).
    """
    mujoco = mujoco_module()
    here = f"plugin version {PLUGIN_VERSION} for MuJoCo {mujoco.mj_versionString()}"
    v = read_version(path)
    if v is None:
        raise PluginUnavailable(
            f"plugin library {path} carries no ddwmr.dcmotor version string (this ddwmr-twin "
            f"expects {here}): refused; it is another file or a library built before version "
            "strings (rebuild it with 'python -m ddwmr_twin plugin --rebuild')")
    if v.plugin_version != PLUGIN_VERSION or v.nstate != NSTATE:
        raise PluginUnavailable(
            f"plugin library {path} is ddwmr.dcmotor plugin version {v.plugin_version} "
            f"({v.nstate} state values) but this ddwmr-twin expects plugin version "
            f"{PLUGIN_VERSION} ({NSTATE} state values): refused (rebuild it with "
            "'python -m ddwmr_twin plugin --rebuild')")
    if v.mj_version != mujoco.mj_version():
        raise PluginUnavailable(
            f"plugin library {path} was built for MuJoCo {v.mujoco_version} but this is "
            f"MuJoCo {mujoco.mj_versionString()}: refused (rebuild it with "
            "'python -m ddwmr_twin plugin --rebuild')")
    return v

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
            another MuJoCo, the version string another plugin version or MuJoCo
            (:func:`check_version`), the library does not load, or it refused to register
            (it was built for another MuJoCo; its own message is given).
    """
    p = Path(path).resolve()
    loaded = _state.get("path")
    if loaded is not None:
        if loaded == p:
            return p
        raise PluginUnavailable(f"the plugin library {loaded} is loaded already; cannot load "
                                f"{p} into the same process")
    _check_manifest(p)
    check_version(p)
    quiet = os.environ.get(_QUIET_ENV)
    os.environ[_QUIET_ENV] = "1"
    try:
        handle = ctypes.CDLL(str(p), mode=os.RTLD_NOW | os.RTLD_LOCAL)
    except OSError as exc:
        raise PluginUnavailable(f"plugin library {p} does not load: "
                                f"{' '.join(str(exc).split())}") from None
    finally:
        if quiet is None:
            os.environ.pop(_QUIET_ENV, None)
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
        return _find_and_load()
    except PluginUnavailable as exc:
        _state["error"] = str(exc)
        raise


def _have_compiler() -> bool:
    try:
        find_compiler()
    except PluginUnavailable:
        return False
    return True


def _find_and_load() -> Path:
    """The library of the module docstring's order, loaded."""
    explicit = os.environ.get(LIBRARY_ENV, "").strip()
    if explicit:
        try:
            return load_library(explicit)
        except PluginUnavailable as exc:
            if not _have_compiler():
                raise PluginUnavailable(f"{LIBRARY_ENV}: {exc}") from None
            warnings.warn(" ".join(f"ddwmr-twin: {LIBRARY_ENV} ignored: {exc}; building the "
                                   "plugin instead".split()), PluginWarning, stacklevel=4)
    try:
        find_compiler()
    except PluginUnavailable as no_compiler:
        found = find_prebuilt()
        if found is None:
            raise PluginUnavailable(
                f"{no_compiler}, and no prebuilt plugin library for MuJoCo "
                f"{mujoco_module().mj_versionString()} in {cache_dir()} (build one there "
                f"where a compiler is, or name one with {LIBRARY_ENV})") from None
        return load_library(found)
    lib, _ = build()
    return load_library(lib)


def find_prebuilt() -> Path | None:
    """The newest library in this MuJoCo's cache folder whose manifest names this MuJoCo,
    platform and source and whose version string passes :func:`check_version` (built earlier
    by any compiler); ``None`` if there is none. Never compiles, never loads."""
    mujoco = mujoco_module()
    folder = cache_dir()
    found: list[tuple[int, Path]] = []
    for man in folder.glob("ddwmr_dcmotor-*.json"):
        lib = man.with_suffix(_library_suffix())
        try:
            m = Manifest.from_file(man)
            if (m.mujoco_version != mujoco.mj_versionString()
                    or m.mj_version != mujoco.mj_version()
                    or m.source_sha256 != source_sha256() or not lib.is_file()):
                continue
            check_version(lib)
            found.append((lib.stat().st_mtime_ns, lib))
        except (ValueError, OSError, PluginUnavailable):
            continue
    return max(found)[1] if found else None


def _library_suffix() -> str:
    return ".dylib" if sys.platform == "darwin" else ".so"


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
    """Warn once per process tree (:class:`~ddwmr_twin.errors.PluginWarning`, one line) that
    the Python layer runs instead of the plugin, saying why."""
    if os.environ.get(FALLBACK_ENV):
        return
    os.environ[FALLBACK_ENV] = "1"
    line = " ".join(f"ddwmr-twin: the DC-motor plugin is unavailable ({reason}); using the "
                    "Python actuator layer ('python') instead".split())
    warnings.warn(line, PluginWarning, stacklevel=3)


def load_cached() -> Path | None:
    """Load an already-built plugin library if there is one; never compiles, never warns.

    The library of ``$DDWMR_TWIN_PLUGIN_LIBRARY``, else this compiler's cache entry, else
    :func:`find_prebuilt`'s. Returns the library's path, or ``None`` when there is none.

    Raises:
        PluginUnavailable: the one found is refused (another MuJoCo or plugin version) or
            does not load.
    """
    explicit = os.environ.get(LIBRARY_ENV, "").strip()
    if explicit:
        return load_library(explicit)
    if _have_compiler():
        lib, man = entry_paths(find_compiler())
        if lib.is_file() and man.is_file():
            return load_library(lib)
    found = find_prebuilt()
    return None if found is None else load_library(found)
