"""The one set of checks of every table and parameter the user gives (scenario tables,
uncertainty, sensors, faults, robot parameters).

Each returns the checked value or raises ``error`` (ScenarioError by default) with a one-line
message that names the key (``where``) and the accepted values.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ddwmr_twin.errors import ScenarioError

__all__ = ["number", "integer", "choice", "boolean", "string", "vector", "table"]


def _interval(low: float, high: float, low_open: bool, high_open: bool) -> str:
    lo = "(" if low_open else "["
    hi = ")" if high_open or math.isinf(high) else "]"
    return f"{lo}{low:g}, {high:g}{hi}"


def number(value: Any, where: str, *, low: float = -math.inf, high: float = math.inf,
           low_open: bool = False, high_open: bool = False,
           error: type[Exception] = ScenarioError) -> float:
    """``value`` as a finite float in the interval from ``low`` to ``high`` (open at either
    end with ``low_open`` / ``high_open``)."""
    accepted = _interval(low, high, low_open, high_open)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{where} must be a number in {accepted}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise error(f"{where} must be finite, in {accepted}; got {v!r}")
    if (v <= low if low_open else v < low) or (v >= high if high_open else v > high):
        raise error(f"{where} = {v:g} is outside {accepted}")
    return v


def integer(value: Any, where: str, *, low: int, high: int,
            error: type[Exception] = ScenarioError) -> int:
    """``value`` as a whole number in [low, high] (a bool is not one)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise error(f"{where} must be a whole number in [{low}, {high}], got {value!r}")
    v = int(value)
    if not low <= v <= high:
        raise error(f"{where} = {v} is outside [{low}, {high}]")
    return v


def choice(value: Any, where: str, choices: tuple[str, ...], *,
           error: type[Exception] = ScenarioError) -> str:
    """``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise error(f"{where} {value!r} is unknown; accepted: {', '.join(choices)}")
    return value


def boolean(value: Any, where: str, *, error: type[Exception] = ScenarioError) -> bool:
    """``value`` if it is ``true`` or ``false``."""
    if not isinstance(value, bool):
        raise error(f"{where} must be true or false, got {value!r}")
    return value


def string(value: Any, where: str, *, error: type[Exception] = ScenarioError) -> str:
    """``value`` if it is a string."""
    if not isinstance(value, str):
        raise error(f"{where} must be a string, got {value!r}")
    return value


def vector(value: Any, where: str, n: int, *, low: float = -math.inf, high: float = math.inf,
           low_open: bool = False, error: type[Exception] = ScenarioError) -> tuple[float, ...]:
    """``value`` as a list of ``n`` finite numbers, each in [low, high]."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise error(f"{where} must be a list of {n} numbers, got {value!r}")
    return tuple(number(v, f"{where}[{i}]", low=low, high=high, low_open=low_open, error=error)
                 for i, v in enumerate(value))


def table(value: Any, accepted: tuple[str, ...] | list[str], where: str, *,
          error: type[Exception] = ScenarioError) -> dict[str, Any]:
    """``value`` if it is a table whose keys are all in ``accepted``."""
    if not isinstance(value, dict):
        raise error(f"[{where}] must be a table, got {value!r}")
    for key in value:
        if key not in accepted:
            name = f"{where}.{key}" if where else key
            raise error(f"unknown key {name!r}; accepted: {', '.join(accepted)}")
    return value
