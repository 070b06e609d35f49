"""``python -m ddwmr_twin fit LOG``: fit the twin's parameters to a robot's log.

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
    add_log_options(p)
    p.add_argument("--fix", action="append", default=[], metavar="NAME[=VALUE]",
                   help="hold a parameter (at VALUE, SI); NAME as in [parameters]: "
                   "chassis_mass_kg, right.resistance_ohm, resistance_ohm (both sides)...; "
                   "repeatable")
    p.add_argument("--params", metavar="FILE.toml", help="starting and held values: the "
                   "[parameters] table of FILE (default: Table 2)")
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


def print_fit(result: Any) -> None:
    """The fit for people."""
    from ddwmr_twin.calibration.parameters import UNITS  # lazy: start-up

    log = result.log
    print(f"fit of {log.source or 'log'}: {log.describe()}; {result.wall_time_s:.1f} s")
    print(f"  {'parameter':<34}{'value':>12} {'unit':<10}{'95 % interval':<26}{'start':>10}"
          "  status")
    reasons: dict[str, int] = {}
    names = list(result.free) + list(result.fixed) + list(result.held)
    for n in sorted(names, key=lambda x: (x.rpartition(".")[0], x)):
        unit = UNITS.get(n.rpartition(".")[2], "")
        v = _value(result, n)
        if n in result.free:
            lo, hi = result.interval_95[n]
            iv = f"[{_f(lo)}, {_f(hi)}]"
            status = "fitted" + (" (poorly determined)" if n in result.poorly_determined else "")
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
    ref = result.refinement
    if ref is not None and not ref["accepted"]:
        print(f"  warning: not refined on the {ref['plant']} twin: {ref['reason']}; the "
              "values are the analytic model's fit")
    elif ref is not None:
        big = max(ref["correction_relative"].items(), key=lambda kv: abs(kv[1]))
        print(f"  refined on the {ref['plant']} twin ({ref['steps']} steps, "
              f"{ref['wall_time_s']:.1f} s): largest correction of the analytic model's "
              f"fit {100 * big[1]:+.2f} % ({big[0]}); the twin's residual RMS: "
              + ", ".join(f"{s} {_f(v, 3)}" for s, v in ref["twin_residual_rms"].items()))
    if result.poorly_determined:
        print(f"  warning: poorly determined by this log (95 % interval wider than ±25 %): "
              f"{', '.join(result.poorly_determined)}; excite the robot more (the excitation "
              "scenario) or fix them")


def _value(result: Any, name: str) -> float:
    from ddwmr_twin.calibration.parameters import value_of  # lazy: start-up

    return value_of(result.params, name)


def _check_inputs(args: argparse.Namespace) -> tuple[Any, Any]:
    """Every output path, the parameters, the topics, ``--fix`` and the log itself, checked
    before the fit's libraries (scipy, mujoco) load: bad input costs no more than reading
    the log. Returns (the starting parameters, the log)."""
    distinct_outputs({"--json": args.json, "--toml": args.toml, "--record": args.record})
    if args.json:
        check_output_file(args.json, "--json")
    if args.toml:
        check_output_file(args.toml, "--toml", suffix=".toml")
    if args.record:
        check_output_file(args.record, "--record", suffix=".rrd")
    check_log_path(args.log)
    from ddwmr_twin.calibration.parameters import parse_fix  # lazy: start-up

    start = load_params(args.params)
    fixed_start, _ = parse_fix(list(args.fix), start)
    from ddwmr_twin.calibration.logs import check_for_fit  # lazy: numpy, after the cheap checks
    from ddwmr_twin.io.log_files import read_log

    log = read_log(args.log, topics=bag_topics(args))
    check_for_fit(log, supply_v=fixed_start.supply_voltage_v)
    return start, log


def _body(args: argparse.Namespace) -> int:
    start, log = _check_inputs(args)
    from ddwmr_twin.calibration.refine import fit_twin  # lazy: scipy only when fitting
    from ddwmr_twin.calibration.report import fit_json, fitted_toml_table
    from ddwmr_twin.io.json_out import write_json
    from ddwmr_twin.io.params_toml import write_parameters_toml

    result = fit_twin(log, start=start, fix=tuple(args.fix),
                      plant=None if args.twin == "none" else args.twin)
    if not args.quiet:
        print_fit(result)
        sys.stdout.flush()
    if args.json:
        write_json(args.json, fit_json(result))
        announce(args.json, "fit JSON", quiet=args.quiet)
    if args.toml:
        write_parameters_toml(args.toml, fitted_toml_table(result), comments=(
            f"Fitted by ddwmr-twin fit from {Path(args.log).name}: {log.describe()}.",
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
