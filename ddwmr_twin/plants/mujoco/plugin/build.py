"""Building the DC-motor actuator plugin (``dcmotor.c``) into a per-user cache.

Why a cache built on first use rather than a build at install: the plugin must be compiled
against the MuJoCo that will load it (its headers and ``libmujoco``, both shipped in the
mujoco wheel). At first use that is exactly the installed mujoco, whatever pip resolved, and
an upgrade of mujoco simply selects (and builds) another cache entry; an install-time build
would compile against the build environment's mujoco, which pip may resolve differently. It
takes about a quarter of a second with the system C compiler, once per mujoco version.

Cache layout (``DDWMR_TWIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/ddwmr-twin``, else
``~/.cache/ddwmr-twin``)::

    plugin/mujoco-<version>-<platform>/ddwmr_dcmotor-<key>.so     the library
    plugin/mujoco-<version>-<platform>/ddwmr_dcmotor-<key>.json   its manifest

where ``<key>`` hashes the C source, the compiler command and the mujoco version. The manifest
records what the library was built for; :mod:`.library` checks it before loading. Writes go to
a temporary name and are renamed, so concurrent builds (pool workers, test runs) are safe.

The library carries a version string (``ddwmr_dcmotor_abi`` in ``dcmotor.c``: the plugin's
interface version, the MuJoCo it was compiled against, the source's SHA-256), which
:mod:`.library` reads before loading any library, built here or prebuilt.

The compiler is ``$CC`` when set (it may carry arguments, e.g. ``"ccache gcc"``), else the
first of ``cc``, ``gcc``, ``clang`` on ``PATH``. Any failure to build raises
:class:`PluginUnavailable` with a one-line reason; the caller falls back to the Python layer.
"""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from ddwmr_twin.errors import PluginUnavailable

__all__ = ["PluginUnavailable", "Manifest", "SOURCE", "source_sha256", "cache_dir", "mujoco_module",
           "entry_paths", "find_compiler", "mujoco_files", "build", "MANIFEST_FORMAT"]

SOURCE = Path(__file__).with_name("dcmotor.c")
"""The plugin's C source, shipped in the package."""

MANIFEST_FORMAT = 1
"""Version of the manifest's layout."""

_FLAGS = ("-O2", "-std=c11", "-fPIC", "-ffp-contract=off", "-fno-fast-math")
"""Compiler flags: no contraction into fused multiply-adds and no fast-math, so the plugin's
arithmetic is the Python layer's, operation for operation (IEEE double)."""

_BUILD_TIMEOUT_S = 120.0


def mujoco_module() -> ModuleType:
    """The mujoco module. Imported on first use, not with this module: ``import mujoco`` runs
    the package's plugin entry point (:mod:`.entry`), which imports this module, so importing
    mujoco from here at import time would leave this module half-initialised for it."""
    import mujoco  # lazy: see the docstring (import order with mujoco's entry point)

    return mujoco


@dataclass(frozen=True, kw_only=True)
class Manifest:
    """What a cached library was built from and for.

    Attributes:
        format: :data:`MANIFEST_FORMAT`.
        mujoco_version: ``mujoco.mj_versionString()`` of the build.
        mj_version: ``mujoco.mj_version()`` of the build (the header's mjVERSION_HEADER).
        libmujoco: the libmujoco it was linked against.
        source_sha256: SHA-256 of ``dcmotor.c``.
        compiler: the compiler command.
        flags: the compiler flags.
        platform: ``sysconfig.get_platform()``.
    """

    format: int
    mujoco_version: str
    mj_version: int
    libmujoco: str
    source_sha256: str
    compiler: tuple[str, ...]
    flags: tuple[str, ...]
    platform: str

    def to_json(self) -> str:
        d = dataclasses.asdict(self)
        d["compiler"] = list(self.compiler)
        d["flags"] = list(self.flags)
        return json.dumps(d, indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_file(cls, path: Path) -> Manifest:
        """Read a manifest; ValueError if it is not one."""
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
            return cls(format=int(d["format"]), mujoco_version=str(d["mujoco_version"]),
                       mj_version=int(d["mj_version"]), libmujoco=str(d["libmujoco"]),
                       source_sha256=str(d["source_sha256"]),
                       compiler=tuple(str(c) for c in d["compiler"]),
                       flags=tuple(str(f) for f in d["flags"]),
                       platform=str(d["platform"]))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path} is not a plugin manifest: {exc}") from None


def source_sha256() -> str:
    """SHA-256 (hex) of the shipped C source."""
    return hashlib.sha256(SOURCE.read_bytes()).hexdigest()


def cache_dir() -> Path:
    """The cache folder of this mujoco version and platform (not created)."""
    root = os.environ.get("DDWMR_TWIN_CACHE_DIR")
    if root:
        base = Path(root)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "ddwmr-twin"
    version = mujoco_module().mj_versionString()
    return base / "plugin" / f"mujoco-{version}-{sysconfig.get_platform()}"


def _suffix() -> str:
    return ".dylib" if sys.platform == "darwin" else ".so"


def entry_paths(compiler: tuple[str, ...]) -> tuple[Path, Path]:
    """(library, manifest) paths of the cache entry for this source, compiler and mujoco."""
    mj = mujoco_module()
    key = hashlib.sha256("\0".join(
        (source_sha256(), *compiler, *_FLAGS, mj.mj_versionString(),
         str(mj.mj_version()))).encode()).hexdigest()[:16]
    folder = cache_dir()
    return folder / f"ddwmr_dcmotor-{key}{_suffix()}", folder / f"ddwmr_dcmotor-{key}.json"


def find_compiler() -> tuple[str, ...]:
    """The C compiler command: ``$CC`` (split like a shell word list) or cc/gcc/clang on PATH.

    Raises:
        PluginUnavailable: none found, or ``$CC`` names no executable.
    """
    cc = os.environ.get("CC")
    if cc is not None and cc.strip():
        words = tuple(shlex.split(cc))
        exe = shutil.which(words[0])
        if exe is None:
            raise PluginUnavailable(f"the C compiler CC={cc!r} is not an executable")
        return (exe, *words[1:])
    for name in ("cc", "gcc", "clang"):
        exe = shutil.which(name)
        if exe is not None:
            return (exe,)
    raise PluginUnavailable("no C compiler found (none of cc, gcc, clang on PATH, CC unset)")


def mujoco_files() -> tuple[Path, Path]:
    """(include folder, libmujoco file) of the installed mujoco wheel.

    Raises:
        PluginUnavailable: the wheel has no headers or no libmujoco (e.g. a mujoco built
            without them).
    """
    root = Path(mujoco_module().__file__).resolve().parent
    include = root / "include"
    if not (include / "mujoco" / "mujoco.h").is_file():
        raise PluginUnavailable(f"the mujoco package at {root} ships no C headers "
                                "(include/mujoco/mujoco.h)")
    version = mujoco_module().mj_versionString()
    patterns = ([f"libmujoco.{version}.dylib", "libmujoco*.dylib"] if sys.platform == "darwin"
                else [f"libmujoco.so.{version}", "libmujoco.so*"])
    for pattern in patterns:
        found = sorted(glob.glob(str(root / pattern)))
        if found:
            return include, Path(found[0])
    raise PluginUnavailable(f"the mujoco package at {root} ships no libmujoco library")


def _command(compiler: tuple[str, ...], include: Path, lib: Path, out: Path,
             extra: tuple[str, ...]) -> list[str]:
    if sys.platform == "darwin":
        link = ["-dynamiclib", str(lib), f"-Wl,-rpath,{lib.parent}"]
    else:
        link = ["-shared", str(lib), f"-Wl,-rpath,{lib.parent}", "-lm"]
    sha = f'-DDDWMR_SOURCE_SHA256="{source_sha256()}"'    # into the library's version string
    return [*compiler, *_FLAGS, sha, *extra, "-I", str(include), str(SOURCE), "-o", str(out),
            *link]


def build(*, force: bool = False, extra_flags: tuple[str, ...] = (),
          destination: Path | None = None) -> tuple[Path, Manifest]:
    """Build the plugin into the cache (or reuse a complete entry) and return its paths.

    Args:
        force: rebuild even if the cache entry exists.
        extra_flags: extra compiler flags (tests build deliberately wrong libraries with
            ``-DDDWMR_BUILT_FOR_MJVERSION=...``); such a build needs ``destination``.
        destination: write the library there (and its manifest next to it, ``.json``)
            instead of the cache.

    Raises:
        PluginUnavailable: no compiler, no headers or library, an unwritable cache folder, or
            the compiler failed (the first line of its message is given).
    """
    if sys.platform.startswith("win"):
        raise PluginUnavailable("building the plugin is supported on Linux and macOS only")
    if extra_flags and destination is None:
        raise ValueError("a build with extra_flags needs an explicit destination")
    compiler = find_compiler()
    include, lib = mujoco_files()
    if destination is None:
        lib_path, man_path = entry_paths(compiler)
    else:
        lib_path = Path(destination)
        man_path = lib_path.with_suffix(".json")
    mj = mujoco_module()
    manifest = Manifest(format=MANIFEST_FORMAT, mujoco_version=mj.mj_versionString(),
                        mj_version=int(mj.mj_version()), libmujoco=str(lib),
                        source_sha256=source_sha256(), compiler=compiler,
                        flags=(*_FLAGS, *extra_flags),
                        platform=sysconfig.get_platform())
    if not force and lib_path.is_file() and man_path.is_file():
        try:
            if Manifest.from_file(man_path) == manifest:
                return lib_path, manifest
        except ValueError:
            pass                                   # unreadable manifest: rebuild
    try:
        lib_path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=".build-", suffix=_suffix(),
                                        dir=lib_path.parent)
        os.close(fd)
    except OSError as exc:
        raise PluginUnavailable(f"cannot write the plugin cache {lib_path.parent}: "
                                f"{exc.strerror or exc}") from None
    tmp = Path(tmp_name)
    try:
        cmd = _command(compiler, include, lib, tmp, tuple(extra_flags))
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True,
                                  timeout=_BUILD_TIMEOUT_S, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise PluginUnavailable(f"the C compiler {compiler[0]} could not run: "
                                    f"{exc}") from None
        if proc.returncode != 0:
            lines = [ln for ln in (proc.stderr or proc.stdout).splitlines() if ln.strip()]
            first = next((ln for ln in lines if "error" in ln.lower()),
                         lines[0] if lines else "")
            raise PluginUnavailable(f"the C compiler {compiler[0]} failed (exit "
                                    f"{proc.returncode}): {first.strip()}")
        os.replace(tmp, lib_path)
        mtmp = man_path.with_name(f".{man_path.name}.{os.getpid()}.tmp")
        mtmp.write_text(manifest.to_json(), encoding="utf-8")
        os.replace(mtmp, man_path)
    except OSError as exc:
        raise PluginUnavailable(f"cannot write the plugin cache {lib_path.parent}: "
                                f"{exc.strerror or exc}") from None
    finally:
        tmp.unlink(missing_ok=True)
    return lib_path, manifest
