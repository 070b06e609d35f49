"""Where the shipped data files are: the MJCF model and the built-in scenarios.

In an installed wheel they live inside the package (``ddwmr_twin/models``,
``ddwmr_twin/scenarios``); in a source checkout (editable install or a plain run from the
repository) they are the top-level ``models/`` and ``scenarios/`` folders.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["model_path", "scenario_dir"]

_PACKAGE = Path(__file__).resolve().parent.parent


def _data_dir(name: str) -> Path:
    for candidate in (_PACKAGE / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"ddwmr_twin data folder {name!r} not found next to {_PACKAGE}")


def model_path() -> Path:
    """Path of the robot's MJCF file ``ddwmr.xml``."""
    return _data_dir("models") / "ddwmr.xml"


def scenario_dir() -> Path:
    """Folder of the built-in scenario TOML files."""
    return _data_dir("scenarios")
