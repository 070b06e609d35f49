"""The command line's face: what it loads to start, the line it prints per output written,
and a quiet end when its reader goes away (``| head``)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ddwmr_twin.cli.main import main

HEAVY = ("mujoco", "control", "scipy", "rerun", "matplotlib")


def _loaded_by(argv: list[str]) -> set[str]:
    """Top-level modules among HEAVY + numpy loaded by ``python -m ddwmr_twin *argv``."""
    code = ("import atexit, sys, runpy\n"
            "names = " + repr((*HEAVY, "numpy")) + "\n"
            "atexit.register(lambda: sys.__stderr__.write("
            "'LOADED:' + ','.join(n for n in names if n in sys.modules) + '\\n'))\n"
            "sys.argv = ['ddwmr_twin', *" + repr(argv) + "]\n"
            "runpy.run_module('ddwmr_twin', run_name='__main__')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    line = [ln for ln in out.stderr.splitlines() if ln.startswith("LOADED:")]
    assert line, out.stderr
    return {n for n in line[-1][7:].split(",") if n}


def test_help_loads_no_heavy_library():
    assert _loaded_by(["--help"]) == set()  # not even numpy


def test_list_loads_no_simulator_or_sink():
    assert not _loaded_by(["--list"]) & set(HEAVY)
