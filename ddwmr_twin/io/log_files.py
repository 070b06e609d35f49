"""A robot log by its path: CSV (``.csv``) or a ROS 2 bag (``.mcap``, ``.db3``, or a rosbag2
folder), read and written through :mod:`ddwmr_twin.io.log_csv` and
:mod:`ddwmr_twin.io.log_bag`."""

from __future__ import annotations

import os
from pathlib import Path

from ddwmr_twin.errors import LogError
from ddwmr_twin.io.log_bag import BagTopics, read_bag_log
from ddwmr_twin.io.log_csv import read_csv_log
from ddwmr_twin.io.robot_log import RobotLog

__all__ = ["read_log", "LOG_KINDS"]

LOG_KINDS = "a .csv file, a ROS 2 bag (.mcap or .db3 file, or a rosbag2 folder)"


def read_log(path: str | os.PathLike[str], *, topics: BagTopics | None = None) -> RobotLog:
    """Read the log at ``path`` (its ending or a folder chooses the format); LogError naming
    the path and the accepted kinds otherwise."""
    p = Path(path)
    if p.suffix.lower() == ".csv":
        return read_csv_log(p)
    if p.suffix in (".mcap", ".db3") or p.is_dir():
        return read_bag_log(p, topics=topics)
    if not p.exists():
        raise LogError(f"log {str(p)!r} does not exist")
    raise LogError(f"log {str(p)!r}: unknown kind of file; accepted: {LOG_KINDS}")
