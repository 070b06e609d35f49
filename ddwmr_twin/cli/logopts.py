"""Options shared by the log commands (``fit``, ``replay``): where a bag's signals are, the
starting parameters, and the one-line error handling of a subcommand."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ddwmr_twin.errors import (
    JournalError,
    LogError,
    OutputError,
    ParameterError,
    ScenarioError,
    SimulationError,
    TwinError,
)

__all__ = ["add_log_options", "bag_topics", "load_params", "run_guarded", "SubParser",
           "fail", "exit_for"]

BAD_INPUT_ERRORS = (ScenarioError, ParameterError, OutputError, JournalError, LogError)
"""The errors that mean bad input (exit 2)."""


def fail(prog: str, code: int, message: str) -> int:
    """Print ``message`` as one line ``PROG: error: …`` on stderr; returns ``code``."""
    import sys

    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return code


def exit_for(prog: str, exc: TwinError | KeyboardInterrupt) -> int:
    """The one mapping of an error to its line and exit code, for every command: 2 bad input,
    1 the simulation (or another part of the twin) failed, 130 interrupted."""
    if isinstance(exc, KeyboardInterrupt):
        return fail(prog, 130, "interrupted; no output written")
    if isinstance(exc, BAD_INPUT_ERRORS):
        return fail(prog, 2, str(exc))
    if isinstance(exc, SimulationError):
        return fail(prog, 1, f"simulation failed: {exc}")
    return fail(prog, 1, str(exc))


class _UsageError(Exception):
    pass


class SubParser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2 through :func:`run_guarded`)."""

    def error(self, message: str) -> Any:
        raise _UsageError(message)


def add_log_options(p: argparse.ArgumentParser, *, many: bool = False) -> None:
    """``LOG`` (``LOG [LOG …]`` with ``many``), ``--topic KEY=TOPIC`` and ``--joints
    RIGHT,LEFT``."""
    kinds = ("a .csv file, a ROS 2 bag (.mcap, .db3, or a rosbag2 folder) or a WPILib SysId "
             ".json (every test, or PATH.json:TEST,TEST)")
    if many:
        p.add_argument("log", nargs="+", help=f"the runs to fit together: each {kinds}")
    else:
        p.add_argument("log", help=f"the log: {kinds} (a SysId file: PATH.json:TEST)")
    g = p.add_argument_group("ROS 2 bags (defaults in docs/calibration.md)")
    g.add_argument("--topic", action="append", default=[], metavar="KEY=TOPIC",
                   help="topic of joint_states (wheel speeds), voltages, currents or pose "
                   "(nav_msgs/Odometry or /tf); repeatable")
    g.add_argument("--joints", metavar="RIGHT,LEFT",
                   help="wheel joint names in the JointState (default right_wheel,left_wheel)")


def bag_topics(args: argparse.Namespace) -> Any:
    """The :class:`~ddwmr_twin.io.log_bag.BagTopics` of ``--topic`` and ``--joints``."""
    from ddwmr_twin.io.log_bag import BagTopics  # lazy: start-up

    overrides: dict[str, str] = {}
    for item in args.topic:
        key, eq, topic = item.partition("=")
        if not eq:
            raise LogError(f"--topic {item!r}: expected KEY=TOPIC, e.g. voltages=/cmd_volts")
        overrides[key.strip()] = topic.strip()
    topics = BagTopics().with_overrides(overrides)
    if args.joints:
        names = [n.strip() for n in args.joints.split(",")]
        if len(names) != 2 or not all(names):
            raise LogError(f"--joints {args.joints!r}: expected RIGHT,LEFT joint names")
        import dataclasses

        topics = dataclasses.replace(topics, right_joint=names[0], left_joint=names[1])
    return topics


def load_params(path: str | None, option: str = "--params", *, robot: Any = None) -> Any:
    """The base parameters (Table 2, or ``robot``'s derived design model) overridden by the
    ``[parameters]`` table of ``path`` (``None``: none)."""
    from ddwmr_twin.io.params_toml import read_parameters_file  # lazy: start-up
    from ddwmr_twin.model.params import PAPER_PARAMS

    base = PAPER_PARAMS if robot is None else robot.params
    if path is None:
        return base
    table = read_parameters_file(path, option)
    try:
        if robot is None:
            return base.with_overrides(table)
        from ddwmr_twin.sim.robot_table import robot_overrides  # lazy: mujoco

        return robot_overrides(robot, base, table)
    except (ParameterError, ScenarioError) as exc:
        raise ParameterError(f"{option} {path!r}: {exc}") from None


def run_guarded(prog: str, parser: argparse.ArgumentParser, argv: list[str],
                body: Callable[[argparse.Namespace], int]) -> int:
    """Parse ``argv`` and run ``body``; errors become one line on stderr and an exit code
    (2 bad input, 1 the simulation failed, 130 interrupted)."""
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        return fail(prog, 2, str(exc))
    except SystemExit as exc:        # --help
        return int(exc.code or 0)
    try:
        return body(args)
    except (TwinError, KeyboardInterrupt) as exc:
        return exit_for(prog, exc)


def check_log_path(path: str) -> Path:
    """``path`` exists (a file or a bag folder); LogError otherwise."""
    p = Path(path)
    if not p.exists():
        raise LogError(f"log {path!r} does not exist")
    return p
