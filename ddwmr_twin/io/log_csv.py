"""Robot logs as CSV: a header row of column names, then one row per sample, SI units.

Columns (:data:`ddwmr_twin.io.robot_log.COLUMNS`): required ``time_s, voltage_right_v,
voltage_left_v, wheel_speed_right_rad_s, wheel_speed_left_rad_s``; optional
``current_right_a, current_left_a`` (both) and ``x_m, y_m, theta_rad`` (all three). Columns
may come in any order; an unknown or repeated column is refused (a misspelt optional column
would otherwise be ignored silently). Numbers are written with Python's shortest round-trip
representation, so a log written and read back has the same samples bit for bit.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from ddwmr_twin.errors import LogError
from ddwmr_twin.io.outputs import atomic_path
from ddwmr_twin.io.robot_log import COLUMNS, RobotLog

__all__ = ["read_csv_log", "write_csv_log"]


def read_csv_log(path: str | os.PathLike[str]) -> RobotLog:
    """Read and validate a CSV log.

    Raises:
        LogError: the file cannot be read, has no header, an unknown / missing / repeated
            column, a row of the wrong length, a cell that is not a number (line and column
            named), or fails :class:`RobotLog`'s checks.
    """
    p = Path(path)
    where = f"log {str(p)!r}"
    try:
        with open(p, encoding="utf-8", newline="") as f:
            rows = list(csv.reader(f))
    except FileNotFoundError:
        raise LogError(f"{where} does not exist") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise LogError(f"cannot read {where}: {exc}") from None
    while rows and not any(cell.strip() for cell in rows[-1]):
        rows.pop()                                   # trailing blank lines
    if not rows:
        raise LogError(f"{where} is empty; expected a header row ({', '.join(COLUMNS[:5])}, "
                       "...) and data rows")
    header = [c.strip() for c in rows[0]]
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise LogError(f"{where}: column {name!r} appears twice in the header")
        seen.add(name)
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        line = i + 2
        if len(row) != len(header):
            raise LogError(f"{where}: line {line} has {len(row)} fields, the header has "
                           f"{len(header)}")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise LogError(f"{where}: line {line}, column {header[j]}: {cell.strip()!r} is "
                               "not a number") from None
    columns = {name: data[:, j] for j, name in enumerate(header)}
    return RobotLog.from_columns(columns, source=str(p))


def write_csv_log(log: RobotLog, path: str | os.PathLike[str]) -> None:
    """Write ``log`` as CSV to ``path`` atomically (a temporary file renamed when complete)."""
    cols = log.columns()
    names = list(cols)
    table = np.column_stack([cols[n] for n in names])
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(names) + "\n")
        for row in table.tolist():                   # Python floats: repr round-trips
            f.write(",".join(map(repr, row)) + "\n")
