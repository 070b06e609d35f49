"""The one number formatter of tables for people (the CLI summaries, the recording's
metrics documents): ``n/a`` for a missing or non-finite value."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["format_number", "format_si", "format_bytes"]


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


_PREFIXES = ((1.0, ""), (1e-3, "m"), (1e-6, "µ"), (1e-9, "n"), (1e-12, "p"))


def format_si(v: Any, unit: str, digits: int = 3) -> str:
    """``v`` [``unit``] with the SI prefix (none, m, µ, n, p) that shows ``digits``
    significant digits, so a small value never reads as zero: ``3.09e-5, "m"`` →
    ``"30.9 µm"``, ``1.65e-10, "m"`` → ``"0.165 nm"`` (below 0.1 pm: ``"1.2e-14 m"``).
    ``0`` → ``"0 m"``; ``None`` or non-finite → ``"n/a"``; values ≥ 1 keep the bare unit."""
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)):
        return "n/a" if v is None else str(v)
    x = float(v)
    if not math.isfinite(x):
        return "n/a"
    if x == 0.0:
        return f"0 {unit}"
    a = abs(x)
    for factor, prefix in _PREFIXES:
        if a >= 0.1 * factor:  # from 0.1 of a prefix on: 0.165 nm rather than 165 pm
            return f"{x / factor:.{digits}g} {prefix}{unit}"
    return f"{x:.{max(1, digits - 1)}e} {unit}"


def format_bytes(n: int) -> str:
    """A file size for people, in SI units (1 kB = 1000 B): ``1823004`` → ``"1.82 MB"``."""
    for factor, unit in ((1e9, "GB"), (1e6, "MB"), (1e3, "kB")):
        if n >= factor:
            return f"{n / factor:.3g} {unit}"
    return f"{int(n)} B"
