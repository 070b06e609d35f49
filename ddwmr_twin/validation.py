"""Checks shared by the scenario-table parsers (scenario, uncertainty, sensors, faults).

Each raises ``error`` (ScenarioError by default) with a one-line message that names the key
(``where``) and the accepted values.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddwmr_twin.errors import ScenarioError

__all__ = ["number", "choice"]


def number(value: Any, where: str, *, low: float = -math.inf, high: float = math.inf,
           low_open: bool = False, error: type[Exception] = ScenarioError) -> float:
    """``value`` as a finite float in [low, high] (``(low, high]`` with ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{where} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise error(f"{where} must be finite, got {v!r}")
    if (v <= low if low_open else v < low) or v > high:
        lo = "(" if low_open else "["
        raise error(f"{where} = {v:g} is outside {lo}{low:g}, {high:g}]")
    return v


def choice(value: Any, where: str, choices: tuple[str, ...], *,
           error: type[Exception] = ScenarioError) -> str:
    """``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise error(f"{where} {value!r} is unknown; accepted: {', '.join(choices)}")
    return value
