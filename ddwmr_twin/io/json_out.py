"""The one JSON writer of every output: strict JSON, non-finite numbers as ``null``.

JSON has no NaN or infinity; a metric that is undefined (a spline whose X never moves has no
RRMSE in X) is written as ``null``, never as ``NaN`` (which strict parsers refuse) and never
as a crash.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from ddwmr_twin.io.outputs import atomic_write_text

__all__ = ["jsonable", "dumps", "write_json"]


def jsonable(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` and NumPy scalars and
    tuples made plain (dicts and lists are copied, recursively)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(data: Any) -> str:
    """``data`` as indented strict JSON text (ending in a newline)."""
    return json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"


def write_json(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as strict JSON to ``path`` atomically (non-finite numbers as null)."""
    atomic_write_text(path, dumps(data))
