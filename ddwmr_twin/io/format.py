"""The one number formatter of tables for people (the CLI summaries, the recording's
metrics documents): ``n/a`` for a missing or non-finite value."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["format_number"]


def format_number(v: Any, digits: int = 4, *, fixed: bool = False, scale: float = 1.0,
                  unit: str = "") -> str:
    """``v`` for a table.

    Args:
        v: a number (or ``None``; anything else is printed as ``str(v)``).
        digits: significant digits, or decimals with ``fixed``.
        fixed: fixed-point (``digits`` decimals) instead of significant digits.
        scale: factor applied first (e.g. 1e3 to show metres as millimetres).
        unit: text appended (e.g. ``" mm"``).
    """
    if v is None or isinstance(v, bool):
        return "n/a" if v is None else str(v)
    if isinstance(v, (int, float)):
        x = float(v) * scale
        if not math.isfinite(x):
            return "n/a"
        if isinstance(v, int) and not fixed and scale == 1.0:
            return f"{v}{unit}"
        return f"{x:.{digits}f}{unit}" if fixed else f"{x:.{digits}g}{unit}"
    return str(v)
