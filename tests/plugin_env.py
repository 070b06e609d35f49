"""Subprocesses for the plugin tests: this checkout's package, with none of the user's plugin
settings (the fallback switch, a library named by path) leaking in."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from ddwmr_twin.plants.mujoco.plugin.library import FALLBACK_ENV, LIBRARY_ENV

REPO = Path(__file__).resolve().parent.parent


def child_env(**extra: str) -> dict[str, str]:
    """The environment of a child Python: ours without the plugin settings, this repository
    first on ``PYTHONPATH``, then ``extra``."""
    env = {k: v for k, v in os.environ.items() if k not in (FALLBACK_ENV, LIBRARY_ENV)}
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def run_python(code: str, **env: str) -> subprocess.CompletedProcess:
    """``python -c code`` in the repository with :func:`child_env` (text output captured)."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, env=child_env(**env), timeout=300)
