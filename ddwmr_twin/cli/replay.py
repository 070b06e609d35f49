"""``python -m ddwmr_twin replay LOG``: the twin driven by a log's voltages, beside the log.

Runs the twin (MuJoCo by default) open loop on the logged voltages from the logged initial
pose with the nominal parameters (Table 2, or ``--nominal FILE``) and, with ``--params
FILE`` (e.g. ``fit --toml``), the fitted ones; prints per signal the RMS and largest
difference to the log (wheel speeds also as % of their peak); ``--json`` writes them,
``--record`` puts log and twins in one Rerun recording.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ddwmr_twin.cli.logopts import (
    SubParser,
    add_log_options,
    bag_topics,
    check_log_path,
    load_params,
    run_guarded,
)
from ddwmr_twin.cli.report import announce
from ddwmr_twin.cli.robot import add_robot_option
from ddwmr_twin.io.format import format_number
from ddwmr_twin.io.outputs import check_output_file, distinct_outputs

__all__ = ["cli_replay", "build_replay_parser"]

PROG = "ddwmr-twin replay"


def build_replay_parser() -> argparse.ArgumentParser:
    p = SubParser(prog=PROG, description=(
        "Drive the twin with a log's voltages from its initial pose, with the nominal and "
        "the fitted parameters, and compare it with the log signal by signal."))
    add_log_options(p)
    p.add_argument("--params", metavar="FILE.toml", help="fitted parameters ([parameters] "
                   "table, e.g. from fit --toml)")
    p.add_argument("--nominal", metavar="FILE.toml", help="nominal parameters (default: "
                   "Table 2, or --robot's design model)")
    add_robot_option(p)
    p.add_argument("--plant", choices=("mujoco", "analytic"), default="mujoco",
                   help="plant of the twin (default mujoco)")
    p.add_argument("--json", metavar="PATH", help="write the differences as JSON")
    p.add_argument("--record", metavar="PATH.rrd", help="save log and twins in one Rerun "
                   "recording")
    p.add_argument("--log-rate", type=float, default=50.0, metavar="HZ",
                   help="logging rate of the recording [Hz] (default 50)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    return p


def print_replay(result: Any) -> None:
    """The replay's differences for people."""
    from ddwmr_twin.calibration.model import SIGNAL_UNITS  # lazy: start-up

    log = result.log
    print(f"replay of {log.source or 'log'} on the {result.scenario.plant.type} twin: "
          f"{log.describe()}")
    if not result.starts_at_rest:
        w = log.wheel_speed_rad_s[0]
        print(f"  the log starts moving (wheel speeds {w[0]:.3g}, {w[1]:.3g} rad/s): so does "
              "the twin, rolling without slip")
    labels = list(result.runs)
    units = dict(SIGNAL_UNITS, position_m="m")
    names = list(result.differences[labels[0]])
    cells: dict[str, list[str]] = {}
    for name in names:
        row = [format_number(result.peak.get(name), 4) if name in result.peak else ""]
        for lb in labels:
            d = result.differences[lb][name]
            rms = format_number(d["rms"], 4)
            if "rms_percent_of_peak" in d:
                rms += f" ({d['rms_percent_of_peak']:.2f} %)"
            row += [rms, format_number(d["max"], 4)]
        cells[name] = row
    heads = ["log peak"] + [f"{lb} {what}" for lb in labels for what in ("RMS", "max")]
    # every column as wide as its widest cell, two spaces apart: nothing runs together
    widths = [max(len(h), *(len(cells[n][j]) for n in names)) + 2 for j, h in enumerate(heads)]
    first = max(len("signal"), *(len(n) for n in names)) + 2
    print("  " + f"{'signal':<{first}}" + "".join(f"{h:>{w}}" for h, w in zip(heads, widths,
                                                                            strict=True)))
    for name in names:
        print("  " + f"{name:<{first}}" + "".join(f"{c:>{w}}" for c, w in zip(
            cells[name], widths, strict=True)) + f"  {units[name]}")


def _check_inputs(args: argparse.Namespace) -> tuple[Any, Any, Any, Any]:
    """Every output path, the parameters, the topics and the log (each parameter set's
    supply against its voltages), checked before mujoco loads (a ``--robot``'s parameters need
    it: they come last). Returns (robot or ``None``, nominal, fitted or ``None``, the log)."""
    distinct_outputs({"--json": args.json, "--record": args.record})
    if args.json:
        check_output_file(args.json, "--json")
    if args.record:
        check_output_file(args.record, "--record", suffix=".rrd")
    if not args.log_rate > 0:
        from ddwmr_twin.errors import ScenarioError

        raise ScenarioError(f"--log-rate must be > 0, got {args.log_rate!r}")
    check_log_path(args.log)
    from ddwmr_twin.cli.robot import announce_robot, robot_of_option, robot_option

    robot_option(args.robot)             # the --robot file exists, before mujoco loads
    # the parameter files read now (a --robot's own checks of them need mujoco: below)
    nominal = load_params(args.nominal, "--nominal")
    fitted = load_params(args.params) if args.params else None
    from ddwmr_twin.calibration.logs import check_supply  # lazy: numpy, after the cheap checks
    from ddwmr_twin.io.log_files import read_log

    log = read_log(args.log, topics=bag_topics(args))
    robot = None
    if args.robot is not None:           # a user's robot: its parameters need mujoco
        robot = robot_of_option(args.robot)
        announce_robot(robot, prog=PROG, quiet=args.quiet)
        nominal = load_params(args.nominal, "--nominal", robot=robot)
        fitted = load_params(args.params, robot=robot) if args.params else None
    for params in (nominal, fitted):
        if params is not None:
            check_supply(log, params.supply_voltage_v)
    return robot, nominal, fitted, log


def _body(args: argparse.Namespace) -> int:
    robot, nominal, fitted, log = _check_inputs(args)
    from ddwmr_twin.calibration.replay import replay_json, replay_log  # lazy: mujoco
    from ddwmr_twin.io.json_out import write_json

    base = "Table 2" if robot is None else f"derived from {robot.name}"
    sources = {"nominal": args.nominal or base}
    if args.params:
        sources["fitted"] = args.params
    result = replay_log(log, nominal=nominal, fitted=fitted, plant=args.plant, sources=sources,
                        robot=robot)
    if not args.quiet:
        print_replay(result)
        sys.stdout.flush()
    if args.json:
        write_json(args.json, replay_json(result))
        announce(args.json, "replay JSON", quiet=args.quiet)
    if args.record:
        from ddwmr_twin.sinks.rerun.calibration import record_replay  # lazy: rerun

        record_replay(result, path=Path(args.record), log_rate_hz=args.log_rate)
        announce(args.record, "Rerun recording of log and twins", quiet=args.quiet)
    return 0


def cli_replay(argv: list[str]) -> int:
    """Run ``replay`` with ``argv``; returns the exit code."""
    return run_guarded(PROG, build_replay_parser(), argv, _body)
