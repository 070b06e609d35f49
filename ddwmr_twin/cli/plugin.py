"""``python -m ddwmr_twin plugin``: build (if needed) and load the DC-motor actuator plugin,
say where the library is and how to open ``models/ddwmr.xml`` in MuJoCo's own viewer with it.
The library is found as the twin finds it (:mod:`ddwmr_twin.plants.mujoco.plugin.library`:
``$DDWMR_TWIN_PLUGIN_LIBRARY``, else the cache, built with a C compiler or prebuilt without).

Exit codes: 0 the plugin is built and loads; 1 it cannot be built or loaded here (one line
says why); 2 bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NoReturn

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        print(f"ddwmr-twin plugin: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def main(argv: list[str]) -> int:
    """Run the ``plugin`` command with ``argv`` (the arguments after ``plugin``)."""
    p = _Parser(prog="ddwmr-twin plugin", description=(
        "Build (once per MuJoCo version, into the user cache) and load the ddwmr.dcmotor "
        "actuator plugin; print the library's path and how to open models/ddwmr.xml in "
        "MuJoCo's viewer."))
    p.add_argument("--path", action="store_true", help="print only the library's path")
    p.add_argument("--rebuild", action="store_true", help="rebuild the cache entry first")
    try:
        args = p.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    import mujoco  # lazy: start-up (mujoco loads only for this command)

    from ddwmr_twin.io.resources import model_path
    from ddwmr_twin.plants.mujoco.plugin.build import PluginUnavailable, build
    from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin, load_library

    try:
        if args.rebuild:
            lib, _ = build(force=True)
            load_library(lib)
        else:
            lib = ensure_plugin()     # $DDWMR_TWIN_PLUGIN_LIBRARY, the cache, or a build
    except PluginUnavailable as exc:
        print(f"ddwmr-twin plugin: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    try:
        _report(lib, path_only=args.path, model=model_path(),
                mujoco_version=mujoco.mj_versionString())
    except BrokenPipeError:     # `plugin | head`: the reader left
        from ddwmr_twin.cli.report import silence_stdout

        silence_stdout()
    return 0


def _report(lib: Path, *, path_only: bool, model: Path, mujoco_version: str) -> None:
    """Print the library's path (alone with ``path_only``), and how to open the model."""
    from ddwmr_twin.plants.mujoco.plugin.library import read_version

    if path_only:
        print(lib)
        return
    version = read_version(lib)
    assert version is not None          # load_library checked it
    print(f"ddwmr.dcmotor actuator plugin version {version.plugin_version} for MuJoCo "
          f"{version.mujoco_version}:")
    print(f"  {lib}")
    print(f"loaded and registered in MuJoCo {mujoco_version}.")
    print("Open the robot (with its DC motors) in MuJoCo's viewer:")
    print(f"  python -m mujoco.viewer --mjcf {model}"
          "      # after 'pip install': the plugin loads by itself")
    print(f"  python -c \"import mujoco, mujoco.viewer; mujoco.mj_loadPluginLibrary('{lib}'); "
          f"mujoco.viewer.launch_from_path('{model}')\"")
    print("or copy the library into the plugin/ folder of MuJoCo's `simulate` "
          f"{version.mujoco_version} and open the file there.")
