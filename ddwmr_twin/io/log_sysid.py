"""WPILib SysId drivetrain data (JSON) as robot logs: one :class:`RobotLog` per test.

SysId (2022–2023) saves a drivetrain characterisation as JSON::

    {"slow-forward": [[t, l_volts, r_volts, l_pos, r_pos, l_vel, r_vel, angle, rate], ...],
     "slow-backward": [...], "fast-forward": [...], "fast-backward": [...],
     "sysid": true, "test": "Drivetrain", "units": "Meters", "unitsPerRotation": 0.3192}

(slow: the quasistatic voltage ramp, fast: the dynamic step; ``"Drivetrain (Angular)"`` spins
the robot on the spot with the same columns). Positions and velocities are in ``units`` of
the wheel; ``unitsPerRotation`` is how many of them one wheel turn is, so a wheel speed is
ω = 2π · velocity / unitsPerRotation [rad/s] whatever the unit (Meters, Feet, Inches,
Rotations, Radians, Degrees), and for a length unit the wheel radius is
unitsPerRotation · (metres per unit) / 2π. Read: the time, both voltages and both
velocities (right first, as every log of the twin); the positions, gyro angle and rate are
not used (a gyro heading alone is no pose). A test is a run that starts where the test
starts (the file's own time origin).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddwmr_twin.errors import LogError
from ddwmr_twin.io.robot_log import RobotLog

__all__ = ["SysIdData", "read_sysid", "TESTS", "UNITS_M", "DRIVETRAIN_TESTS"]

TESTS = ("slow-forward", "slow-backward", "fast-forward", "fast-backward")
"""The tests of a SysId file, in their usual order."""
DRIVETRAIN_TESTS = ("Drivetrain", "Drivetrain (Angular)")
UNITS_M = {"Meters": 1.0, "Feet": 0.3048, "Inches": 0.0254, "Rotations": None,
           "Radians": None, "Degrees": None}
"""SysId's units: metres per unit for a length (``None``: an angle of the wheel)."""
_COLUMNS = 9


@dataclass(frozen=True)
class SysIdData:
    """The runs read from a SysId file.

    Attributes:
        runs: test name → its log.
        wheel_radius_m: the wheel radius the file implies (a length unit), else ``None``.
        description: one line: which runs and columns were read, and the conversion.
    """

    runs: dict[str, RobotLog]
    wheel_radius_m: float | None
    description: str


def read_sysid(path: str | os.PathLike[str], tests: tuple[str, ...] | None = None) -> SysIdData:
    """Read the SysId drivetrain JSON at ``path``: the ``tests`` given (default every one of
    :data:`TESTS` in the file).

    Raises:
        LogError: not JSON, not a SysId drivetrain file, units unknown, a test missing, a
            row of the wrong length, a value that is not a finite number (test and row
            named), time not strictly increasing.
    """
    p = Path(path)
    where = f"SysId file {str(p)!r}"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LogError(f"{where} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LogError(f"cannot read {where}: {exc}") from None
    if not isinstance(data, dict) or data.get("sysid") is not True:
        raise LogError(f"{where} is not WPILib SysId data (no \"sysid\": true); accepted: a "
                       "SysId drivetrain JSON (frc-characterization files: convert them with "
                       "SysId's JSON converter first)")
    kind = data.get("test")
    if kind not in DRIVETRAIN_TESTS:
        raise LogError(f"{where}: test {kind!r} is not a drivetrain; accepted: "
                       f"{', '.join(DRIVETRAIN_TESTS)}")
    units = data.get("units")
    if units not in UNITS_M:
        raise LogError(f"{where}: units {units!r} unknown; accepted: {', '.join(UNITS_M)}")
    per_rot = data.get("unitsPerRotation")
    if not isinstance(per_rot, (int, float)) or not (math.isfinite(per_rot) and per_rot > 0):
        raise LogError(f"{where}: unitsPerRotation must be a positive number, got {per_rot!r}")
    present = tuple(t for t in TESTS if t in data)
    wanted = present if tests is None else tuple(tests)
    unknown = [t for t in wanted if t not in TESTS]
    if unknown:
        raise LogError(f"{where}: unknown test {unknown[0]!r}; accepted: {', '.join(TESTS)}")
    missing = [t for t in wanted if t not in data]
    if missing or not wanted:
        raise LogError(f"{where} has no test {missing[0] if missing else 'at all'!r}; it has: "
                       f"{', '.join(present) or 'none'} (expected: {', '.join(TESTS)})")
    runs = {t: _run(where, t, data[t], per_rot, str(p)) for t in wanted}
    scale = UNITS_M[units]
    radius = per_rot * scale / (2.0 * math.pi) if scale is not None else None
    rows = ", ".join(f"{t} ({log.n_samples} rows, {log.duration_s:.2f} s)"
                     for t, log in runs.items())
    conv = f"wheel speed = 2π·velocity/{per_rot:g} {units.lower()} per turn"
    if radius is not None:
        conv += f" (wheel radius {radius:.4g} m)"
    desc = (f"read {p.name} (WPILib SysId, {kind}, {units}): runs {rows}; columns timestamp, "
            f"l/r voltage, l/r velocity ({conv}); not used: l/r position, angle, angular rate")
    return SysIdData(runs=runs, wheel_radius_m=radius, description=desc)


def _run(where: str, test: str, rows: object, per_rot: float, source: str) -> RobotLog:
    if not isinstance(rows, list) or not rows:
        raise LogError(f"{where}: test {test!r} has no rows")
    for k, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != _COLUMNS:
            raise LogError(f"{where}: test {test!r} row {k + 1} has "
                           f"{len(row) if isinstance(row, list) else 'no'} values, expected "
                           f"{_COLUMNS} (timestamp, l/r voltage, l/r position, l/r velocity, "
                           "angle, angular rate)")
    try:
        a = np.array(rows, dtype=float)
    except (TypeError, ValueError):
        raise LogError(f"{where}: test {test!r} has a value that is not a number") from None
    used = a[:, [0, 1, 2, 5, 6]]
    bad = np.argwhere(~np.isfinite(used))
    if bad.size:
        k, c = bad[0]
        name = ("timestamp", "l voltage", "r voltage", "l velocity", "r velocity")[c]
        raise LogError(f"{where}: test {test!r} row {k + 1}: {name} is "
                       f"{float(used[k, c])!r}; every value must be a finite number")
    w = 2.0 * math.pi / per_rot
    return RobotLog(time_s=a[:, 0], voltage_v=a[:, [2, 1]],
                    wheel_speed_rad_s=w * a[:, [6, 5]], source=f"{source}:{test}")
