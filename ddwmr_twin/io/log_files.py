"""A robot log by its path: CSV (``.csv``), a ROS 2 bag (``.mcap``, ``.db3``, or a rosbag2
folder), read and written through :mod:`ddwmr_twin.io.log_csv` and
:mod:`ddwmr_twin.io.log_bag`, or WPILib SysId drivetrain data (``.json``, one log per test:
``data.json`` for every test, ``data.json:fast-forward,slow-forward`` for some;
:mod:`ddwmr_twin.io.log_sysid`)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ddwmr_twin.errors import LogError
from ddwmr_twin.io.log_bag import BagTopics, read_bag_log
from ddwmr_twin.io.log_csv import read_csv_log
from ddwmr_twin.io.robot_log import RobotLog

__all__ = ["read_log", "read_logs", "LOG_KINDS", "LogSet"]

LOG_KINDS = ("a .csv file, a ROS 2 bag (.mcap or .db3 file, or a rosbag2 folder), a WPILib "
             "SysId .json (PATH.json or PATH.json:TEST,TEST)")


@dataclass(frozen=True)
class LogSet:
    """The logs one argument names, with what was read (one line each) and what the file
    says of the robot (a SysId file: its wheel radius [m])."""

    logs: tuple[RobotLog, ...]
    notes: tuple[str, ...]
    wheel_radius_m: float | None = None


def _split_tests(spec: str) -> tuple[str, tuple[str, ...] | None]:
    head, sep, tail = spec.rpartition(":")
    if sep and head.lower().endswith(".json") and tail and "/" not in tail:
        return head, tuple(t.strip() for t in tail.split(",") if t.strip())
    return spec, None


def read_logs(spec: str, *, topics: BagTopics | None = None) -> LogSet:
    """The logs of one command-line argument: a CSV file or a bag (one log), or a SysId JSON
    (one log per test, all of them or ``PATH.json:TEST,TEST``)."""
    path, tests = _split_tests(spec)
    if Path(path).suffix.lower() == ".json":
        from ddwmr_twin.io.log_sysid import read_sysid  # lazy: only for SysId files

        data = read_sysid(path, tests)
        return LogSet(tuple(data.runs.values()), (data.description,), data.wheel_radius_m)
    log = read_log(spec, topics=topics)
    return LogSet((log,), (f"read {Path(spec).name}: {log.describe()}",))


def read_log(path: str | os.PathLike[str], *, topics: BagTopics | None = None) -> RobotLog:
    """Read the log at ``path`` (its ending or a folder chooses the format); LogError naming
    the path and the accepted kinds otherwise."""
    p = Path(path)
    if p.suffix.lower() == ".csv":
        return read_csv_log(p)
    if p.suffix in (".mcap", ".db3") or p.is_dir():
        return read_bag_log(p, topics=topics)
    if p.suffix.lower() == ".json" or ".json:" in str(path):
        logs = read_logs(str(path)).logs
        if len(logs) != 1:
            raise LogError(f"log {str(p)!r} holds {len(logs)} SysId tests; name one: "
                           f"{p!s}:TEST (e.g. :fast-backward)")
        return logs[0]
    if not p.exists():
        raise LogError(f"log {str(p)!r} does not exist")
    raise LogError(f"log {str(p)!r}: unknown kind of file; accepted: {LOG_KINDS}")
