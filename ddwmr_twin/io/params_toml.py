"""A ``[parameters]`` table as a TOML file: written by ``fit --toml``, read by ``--params``.

The file holds one ``[parameters]`` table in the layout of a scenario's (chassis keys, then
``[parameters.right]``, ``[parameters.left]``, ``[parameters.contact]``); a scenario file can
be given too (its ``[parameters]`` table is used). Numbers are written with Python's
shortest round-trip representation, so the values read back are the values written. A key
whose value is ``None`` (no current limit) is left out: TOML has no null.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.io.outputs import atomic_write_text

__all__ = ["parameters_toml", "write_parameters_toml", "read_parameters_file"]


def _value(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        x = float(v)
        if not math.isfinite(x):
            raise ParameterError(f"{where} = {x!r} cannot be written to TOML")
        return repr(x) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise ParameterError(f"{where}: {type(v).__name__} cannot be written to TOML")


def parameters_toml(table: dict[str, Any], *, comments: tuple[str, ...] = ()) -> str:
    """``table`` (scalars and one level of sub-tables) as ``[parameters]`` TOML text."""
    lines = [f"# {c}" for c in comments]
    lines.append("[parameters]")
    subs = []
    for key, v in table.items():
        if isinstance(v, dict):
            subs.append((key, v))
        elif v is not None:
            lines.append(f"{key} = {_value(v, key)}")
    for key, sub in subs:
        lines += ["", f"[parameters.{key}]"]
        lines += [f"{k} = {_value(v, f'{key}.{k}')}" for k, v in sub.items() if v is not None]
    return "\n".join(lines) + "\n"


def write_parameters_toml(path: str | os.PathLike[str], table: dict[str, Any], *,
                          comments: tuple[str, ...] = ()) -> None:
    """Write :func:`parameters_toml` to ``path`` atomically."""
    atomic_write_text(path, parameters_toml(table, comments=comments))


def read_parameters_file(path: str | os.PathLike[str], option: str = "--params") -> dict:
    """The ``[parameters]`` table of a TOML file, or the ``parameters`` object of a JSON file
    (``fit --json``, ``robot --json``: the same layout, ``null`` for an unset current limit);
    ParameterError naming the file if it is missing, not TOML (JSON), or has no such table."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError(f"{option} {str(p)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{option} {str(p)!r} cannot be read: {exc}") from None
    if p.suffix.lower() == ".json":
        try:
            table = json.loads(text).get("parameters")
        except (ValueError, AttributeError) as exc:
            raise ParameterError(f"{option} {str(p)!r} is not a JSON object: {exc}") from None
        if not isinstance(table, dict):
            raise ParameterError(f"{option} {str(p)!r} has no \"parameters\" object")
        return table
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{option} {str(p)!r} is not valid TOML: {exc}") from None
    table = data.get("parameters")
    if not isinstance(table, dict):
        raise ParameterError(f"{option} {str(p)!r} has no [parameters] table")
    return table
