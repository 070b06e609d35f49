"""The deployable controller's constants as JSON: ``tune --export gains.json``.

Layout: ``{"ddwmr_twin": {"version", "generated_by", "scenario"}, "controller": "paper" |
"kanayama", "rate_hz", "period_s", "outer": {...} | "kanayama": {...}, "limits": {...}
(paper), "inner": {...}}``, the keys of :func:`~ddwmr_twin.controllers.deploy.deployment`
(matrices as lists of rows, SI units as their names say; an unbounded limit is ``null``).
"""

from __future__ import annotations

import os
from typing import Any

from ddwmr_twin.io.json_out import write_json

__all__ = ["write_gains_json"]


def write_gains_json(path: str | os.PathLike[str], dep: dict[str, Any], *,
                     about: dict[str, Any]) -> None:
    """Write ``dep`` with ``about`` (who made it, from what) to ``path`` atomically."""
    write_json(path, {"ddwmr_twin": about, **dep})
