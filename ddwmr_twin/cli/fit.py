"""``python -m ddwmr_twin fit LOG [LOG …] [--validate LOG …]``: fit the twin's parameters to
one or more runs of a robot (each from its own first row), and predict held-out runs beside
the kS/kV/kA baseline fitted to the same training runs.

Prints each parameter with its 95 % interval (or why it is held), the combinations the log
determines, the residual RMS per signal; writes ``--json`` (the fit), ``--toml`` (a
``[parameters]`` table a scenario or ``--params`` can load) and ``--record`` (a Rerun
recording of log and model). Every output path is checked before the fit; bad input is
one line on stderr and exit code 2, with nothing written.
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

__all__ = ["cli_fit", "build_fit_parser"]

PROG = "ddwmr-twin fit"


def build_fit_parser() -> argparse.ArgumentParser:
    p = SubParser(prog=PROG, description=(
        "Fit the twin to a log of a differential-drive robot: per side R_a, L_a, K_e, "
        "K_t·η_G, B_m, r_W; the half-track and the chassis yaw inertia where the log "
        "determines them; with 95 %% intervals, the combinations the log determines, and "
        "the residual RMS per signal."))
    add_log_options(p, many=True)
    p.add_argument("--validate", nargs="+", default=[], metavar="LOG",
                   help="held-out runs: replayed with the fitted parameters and compared as "
                   "replay does, beside the kS/kV/kA baseline fitted to the same training runs")
    p.add_argument("--fix", action="append", default=[], metavar="NAME[=VALUE]",
                   help="hold a parameter (at VALUE, SI); NAME as in [parameters]: "
                   "chassis_mass_kg, right.resistance_ohm, resistance_ohm (both sides)...; "
                   "repeatable")
    p.add_argument("--params", metavar="FILE.toml", help="starting and held values: the "
                   "[parameters] table of FILE (default: Table 2, or --robot's design model)")
    add_robot_option(p)
    p.add_argument("--twin", choices=("mujoco", "none"), default="mujoco",
                   help="refine the analytic model's fit on the MuJoCo twin, so that the twin "
                   "reproduces the log (default), or not (none: the analytic model's fit)")
    p.add_argument("--json", metavar="PATH", help="write the fit as JSON")
    p.add_argument("--toml", metavar="PATH", help="write the fitted [parameters] table")
    p.add_argument("--record", metavar="PATH.rrd", help="save a Rerun recording of the fit")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    return p


def _f(v: float, digits: int = 5) -> str:
    return format_number(v, digits)


def print_fit(result: Any, notes: tuple[str, ...] = (),
              validation: list[dict[str, Any]] | None = None) -> None:
    """The fit for people."""
    from ddwmr_twin.calibration.parameters import UNITS  # lazy: start-up
    from ddwmr_twin.calibration.report import warning_lines

    for line in notes:
        print(line)
    log = result.log
    runs = result.logs or (log,)
    what = (f"{log.source or 'log'}: {log.describe()}" if len(runs) == 1
            else f"{len(runs)} runs ({sum(lg.n_samples for lg in runs)} samples, "
                 f"{1.0 / log.sample_interval_s:.4g} Hz)")
    print(f"fit of {what}; {result.wall_time_s:.1f} s")
    print(f"  {'parameter':<34}{'value':>12} {'unit':<10}{'95 % interval':<26}{'start':>10}"
          "  status")
    reasons: dict[str, int] = {}
    names = list(result.free) + list(result.fixed) + list(result.held)
    for n in sorted(names, key=lambda x: (x.rpartition(".")[0], x)):
        unit = UNITS.get(n.rpartition(".")[2], "")
        v = _value(result, n)
        if n in result.free:
            lo, hi = result.interval_95.get(n, (None, None))
            iv = f"[{_f(lo)}, {_f(hi)}]" if lo is not None else "(none)"
            if n in result.at_bound:
                status = f"at its {result.at_bound[n]} bound"
            else:
                status = "fitted" + (" (poorly determined)" if n in result.poorly_determined
                                     else "")
        else:
            iv = ""
            if n in result.fixed:
                status = "fixed"
            else:
                why = result.held[n]
                k = reasons.setdefault(why, len(reasons) + 1)
                status = f"held [{k}]"
        print(f"  {n:<34}{_f(v):>12} {unit:<10}{iv:<26}{_f(result.start_value(n)):>10}"
              f"  {status}")
    for why, k in reasons.items():
        print(f"  [{k}] {why}")
    if result.combinations:
        print("  what the log determines where single parameters are not:")
        for c in result.combinations:
            lo, hi = c["interval_95"]
            print(f"    {c['name']} = {_f(c['value'])} [{_f(lo)}, {_f(hi)}]")
    print("  residual RMS, analytic model − log (fitted / start):")
    from ddwmr_twin.calibration.model import SIGNAL_UNITS  # lazy: start-up

    for s, v in result.residual_rms.items():
        print(f"    {s:<26}{_f(v['fit'], 4):>12} / {_f(v['start'], 4)} {SIGNAL_UNITS[s]}")
    print(f"  wheel speeds averaged over {result.window_s * 1e3:.3f} ms before their time "
          f"(0: instantaneous; {log.sample_interval_s * 1e3:g} ms: encoder counts over one "
          "sample)")
    b = result.baseline
    if b is not None:
        print("  kS/kV/kA baseline on the same runs (per wheel rad/s): "
              + "; ".join(f"{side} kS {b.ks_v[k]:.4g} V, kV {b.kv_vs_per_rad[k]:.4g} V·s/rad, "
                          f"kA {b.ka_vs2_per_rad[k]:.4g} V·s²/rad"
                          for k, side in enumerate(("right", "left"))))
    ref = result.refinement
    if ref is not None and ref["accepted"]:
        big = max(ref["correction_relative"].items(), key=lambda kv: abs(kv[1]))
        print(f"  refined on the {ref['plant']} twin ({ref['steps']} steps, "
              f"{ref['wall_time_s']:.1f} s): largest correction of the analytic model's "
              f"fit {100 * big[1]:+.2f} % ({big[0]}); the twin's residual RMS: "
              + ", ".join(f"{s} {_f(v, 3)}" for s, v in ref["twin_residual_rms"].items()))
    for row in validation or []:
        t = row["twin"]
        line = (f"  held-out {row['run']}: wheel-speed RMS twin "
                f"{t['wheel_speed_right_rad_s']['rms']:.4g} / "
                f"{t['wheel_speed_left_rad_s']['rms']:.4g} rad/s (right / left)")
        if "baseline" in row:
            bl = row["baseline"]
            line += (f", kS/kV/kA baseline {bl['wheel_speed_right_rad_s']['rms']:.4g} / "
                     f"{bl['wheel_speed_left_rad_s']['rms']:.4g}: twin/baseline "
                     f"{row['wheel_speed_rms_ratio']:.3f}")
        print(line)
    for line in warning_lines(result):
        print(f"  warning: {line}")
    if result.poorly_determined:
        print(f"  warning: poorly determined by this log (95 % interval wider than ±25 %): "
              f"{', '.join(result.poorly_determined)}; excite the robot more (the excitation "
              "scenario) or fix them")


def _value(result: Any, name: str) -> float:
    from ddwmr_twin.calibration.parameters import value_of  # lazy: start-up

    return value_of(result.params, name)


def _read(specs: list[str], args: argparse.Namespace) -> tuple[list[Any], list[str], Any]:
    from ddwmr_twin.io.log_files import read_logs

    logs, notes, radius = [], [], None
    for spec in specs:
        got = read_logs(spec, topics=bag_topics(args))
        logs.extend(got.logs)
        notes.extend(got.notes)
        radius = radius if radius is not None else got.wheel_radius_m
    return logs, notes, radius


def _check_log_spec(spec: str) -> None:
    """``spec`` names a log that exists (a SysId ``PATH.json:TEST,…`` by its file)."""
    head, sep, _ = spec.rpartition(":")
    check_log_path(head if sep and head.lower().endswith(".json") else spec)


def _check_inputs(args: argparse.Namespace) -> tuple[Any, Any, list[Any], list[str], Any,
                                                      list[Any]]:
    """Every output path, the parameters, the topics, ``--fix`` and the logs themselves,
    checked before the fit's libraries (scipy, mujoco) load: bad input costs no more than
    reading the logs (a ``--robot``'s design model needs mujoco: it comes last). Returns
    (the robot or ``None``, the starting parameters, the training logs, the notes, the
    SysId file's wheel radius or ``None``, the held-out logs)."""
    distinct_outputs({"--json": args.json, "--toml": args.toml, "--record": args.record})
    if args.json:
        check_output_file(args.json, "--json")
    if args.toml:
        check_output_file(args.toml, "--toml", suffix=".toml")
    if args.record:
        check_output_file(args.record, "--record", suffix=".rrd")
    for spec in [*args.log, *args.validate]:
        _check_log_spec(spec)
    from ddwmr_twin.calibration.parameters import parse_fix  # lazy: start-up
    from ddwmr_twin.cli.robot import announce_robot, robot_of_option, robot_option

    robot_option(args.robot)             # the --robot file exists, before mujoco loads
    start = load_params(args.params)     # the file read (a --robot's checks of it: below)
    fixed_start, _ = parse_fix(list(args.fix), start)
    from ddwmr_twin.calibration.logs import check_for_fit, check_runs  # lazy: numpy

    logs, notes, radius = _read(args.log, args)
    held_out, more, _ = _read(args.validate, args) if args.validate else ([], [], None)
    notes += more
    if args.robot is None:               # a robot's supply is checked by the fit itself
        for log in logs:
            check_for_fit(log, supply_v=fixed_start.supply_voltage_v)
        check_runs(logs)
    robot = robot_of_option(args.robot)
    announce_robot(robot, prog=PROG, quiet=args.quiet)
    if robot is not None:
        start = load_params(args.params, robot=robot)
    return robot, start, logs, notes, radius, held_out


def _body(args: argparse.Namespace) -> int:
    robot, start, logs, notes, radius, held_out = _check_inputs(args)
    from ddwmr_twin.calibration.refine import fit_twin  # lazy: scipy only when fitting
    from ddwmr_twin.calibration.report import fit_json, fitted_toml_table
    from ddwmr_twin.calibration.validate import check_validation_runs, validate_runs
    from ddwmr_twin.io.json_out import write_json
    from ddwmr_twin.io.params_toml import write_parameters_toml

    if held_out:
        check_validation_runs(logs, held_out)
    if radius is not None and args.params is None and not any(
            f.partition("=")[0].endswith("wheel_radius_m") for f in args.fix):
        import dataclasses

        start = dataclasses.replace(
            start, right=dataclasses.replace(start.right, wheel_radius_m=radius),
            left=dataclasses.replace(start.left, wheel_radius_m=radius))
        notes.append(f"wheel radii start at the SysId file's {radius:.4g} m")
    plant = None if args.twin == "none" else args.twin
    result = fit_twin(logs, start=start, fix=tuple(args.fix), plant=plant,
                      validate=held_out, robot=robot)
    validation = validate_runs(result, held_out, plant=args.twin if plant else "analytic",
                               robot=robot) if held_out else []
    if not args.quiet:
        print_fit(result, tuple(notes), validation)
        sys.stdout.flush()
    if args.json:
        write_json(args.json, fit_json(result, validation=validation, notes=tuple(notes)))
        announce(args.json, "fit JSON", quiet=args.quiet)
    if args.toml:
        names = ", ".join(Path(a).name for a in args.log)
        write_parameters_toml(args.toml, fitted_toml_table(result), comments=(
            f"Fitted by ddwmr-twin fit from {names}: {len(logs)} run(s).",
            "Load it with --params FILE or paste it into a scenario; intervals in the JSON."))
        announce(args.toml, "fitted [parameters] table", quiet=args.quiet)
    if args.record:
        from ddwmr_twin.sinks.rerun.calibration import record_fit  # lazy: rerun when asked

        record_fit(result, path=Path(args.record))
        announce(args.record, "Rerun recording of the fit", quiet=args.quiet)
    return 0


def cli_fit(argv: list[str]) -> int:
    """Run ``fit`` with ``argv``; returns the exit code."""
    return run_guarded(PROG, build_fit_parser(), argv, _body)
