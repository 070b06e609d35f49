"""``python -m ddwmr_twin compare-controllers SCENARIO [options]``: one scenario under each
controller, with the same plant, sensor chain, faults and seeded plant samples; a table of
figures, and optionally JSON, a Rerun recording (one robot and trail per controller) and PNG
figures. Exit codes: 0 done; 2 bad input (nothing run, nothing written); 1 a controller
failed (raised, non-finite voltages) or a nominal run diverged (the outputs then say which).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ddwmr_twin.cli.logopts import SubParser, run_guarded
from ddwmr_twin.cli.main import (
    PROG,
    _nonneg_float,
    _nonneg_int,
    _positive_float,
    _positive_int,
    announce_controller,
)
from ddwmr_twin.cli.report import announce, announce_figures
from ddwmr_twin.cli.robot import ROBOT_HELP
from ddwmr_twin.errors import (
    ScenarioError,
)
from ddwmr_twin.io.format import format_number
from ddwmr_twin.io.outputs import check_output_dir, check_output_file, distinct_outputs

__all__ = ["compare_main", "build_parser"]

COMMAND = "compare-controllers"

_ROWS: tuple[tuple[str, str, float, int], ...] = (
    ("rmse.position_m", "position RMSE [mm]", 1e3, 2),
    ("max_error.position_m", "position max [mm]", 1e3, 1),
    ("rmse.theta_rad", "heading RMSE [rad]", 1.0, 4),
    ("max_error.theta_rad", "heading max [rad]", 1.0, 3),
    ("rrmse_percent.x", "RRMSE X [%]", 1.0, 2),
    ("rrmse_percent.y", "RRMSE Y [%]", 1.0, 2),
    ("rrmse_percent.theta", "RRMSE theta [%]", 1.0, 2),
    ("settling_time_s", "settling time [s]", 1.0, 2),
    ("steady_rmse.position_m", "steady position RMSE [mm]", 1e3, 3),
    ("steady_max.position_m", "steady position max [mm]", 1e3, 3),
    ("steady_rmse.theta_rad", "steady heading RMSE [rad]", 1.0, 4),
    ("fault_peak_position_m", "fault: peak error [mm]", 1e3, 2),
    ("fault_recovery_s", "fault: recovery [s]", 1.0, 2),
    ("electrical_energy_j", "energy int u*i dt [J]", 1.0, 1),
    ("voltage_saturation_s", "voltage saturation [s]", 1.0, 3),
    ("controller_update_s.median", "update median [us]", 1e6, 1),
    ("controller_update_s.mean", "update mean [us]", 1e6, 1),
    ("controller_update_s.max", "update max [ms]", 1e3, 2),
)
"""(dotted key, label, scale, decimals) of the printed table."""


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``compare-controllers``."""
    p = SubParser(prog=f"{PROG} {COMMAND}", description=(
        "Run one scenario under each controller — same plant, sensor chain, faults and "
        "seeded plant samples — and compare tracking, energy, saturation and compute time."))
    p.add_argument("scenario", help="built-in scenario name or a scenario .toml file")
    p.add_argument("--controllers", default="paper,kanayama,mpc", metavar="LIST",
                   help="comma-separated controllers: paper, kanayama, mpc, module:Class, "
                   "file.py:Class (paths from the current folder); default "
                   "paper,kanayama,mpc")
    p.add_argument("--plant", choices=("mujoco", "analytic"), help="plant (default: the "
                   "scenario's)")
    p.add_argument("--robot", metavar="PATH", help=ROBOT_HELP)
    p.add_argument("--duration", type=_positive_float, metavar="S", help="simulated time [s]")
    p.add_argument("--sensors", choices=("ideal", "realistic"), help="sensor chain (default: "
                   "the scenario's)")
    p.add_argument("--samples", type=_positive_int, metavar="N", help="also run N seeded "
                   "plant samples per controller (the same N for every controller)")
    p.add_argument("--spread", type=_nonneg_float, metavar="F", help="relative spread of "
                   "the samples (default 0.10)")
    p.add_argument("--distribution", choices=("uniform", "normal"))
    p.add_argument("--sampler", choices=("random", "lhs"))
    p.add_argument("--seed", type=_nonneg_int, help="seed of the samples (default 0)")
    p.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                   help="worker processes (default 1)")
    p.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    p.add_argument("--record", metavar="PATH.rrd", help="save a Rerun recording of the "
                   "nominal runs, one robot per controller")
    p.add_argument("--log-rate", type=_positive_float, default=50.0, metavar="HZ",
                   help="logging rate of the recording [Hz] (default 50)")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures to DIR")
    p.add_argument("--quiet", action="store_true", help="print no table")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _scenario(args: argparse.Namespace):
    from ddwmr_twin.cli.main import _scenario as cli_scenario  # lazy: start-up

    ns = argparse.Namespace(scenario=args.scenario, actuator=None, duration=args.duration,
                            sensors=args.sensors, controller=None, params=None,
                            robot=args.robot, quiet=args.quiet)
    return cli_scenario(ns, announce=False)


def _controllers(args: argparse.Namespace, scenario) -> list[str]:
    """The controller types to run, each resolved now (bad input: exit 2 before any run)."""
    from ddwmr_twin.cli.main import with_controller  # lazy: start-up

    names = [n.strip() for n in args.controllers.split(",")]
    if not names or any(not n for n in names):
        raise ScenarioError(f"--controllers {args.controllers!r}: give a comma-separated "
                            "list such as paper,kanayama,mpc")
    if len(set(names)) != len(names):
        raise ScenarioError(f"--controllers {args.controllers!r} names a controller twice")
    types = []
    for name in names:
        sc = with_controller(scenario, name, option="--controllers")
        announce_controller(sc, option_text=name, option="--controllers")
        types.append(sc.controller.type)
    return types


def _spec(args: argparse.Namespace, scenario):
    if args.samples is None:
        for flag in ("spread", "distribution", "sampler", "seed"):
            if getattr(args, flag) is not None:
                raise ScenarioError(f"--{flag} needs --samples N")
        return None
    from ddwmr_twin.cli.study import cli_spec  # lazy: start-up

    return cli_spec(args, scenario)


def _cell(metrics: dict[str, Any] | None, key: str, scale: float, digits: int) -> str:
    from ddwmr_twin.studies.compare import figure  # lazy: start-up

    return format_number(figure(metrics, key), digits, fixed=True, scale=scale)


def print_table(summary: dict[str, Any]) -> None:
    """Print the comparison table of ``summary`` (:meth:`ControllerComparison.summary`)."""
    ctrls = summary["controllers"]
    names = list(ctrls)
    width = max(12, *(len(n) + 2 for n in names))
    samples = summary.get("samples")
    extra = (f"; {samples} plant samples (±{100 * summary['spread']:g} %, seed "
             f"{summary['seed']}) each" if samples else "")
    print(f"Controller comparison: scenario {summary['scenario']}, plant {summary['plant']}"
          f"{extra}: {summary['wall_time_s']:.1f} s")
    print(f"  {'':<27}" + "".join(f"{n:>{width}}" for n in names))
    faults = any("faults" in ctrls[n] for n in names)
    for key, label, scale, digits in _ROWS:
        if key.startswith("fault") and not faults:
            continue
        cells = ["diverged" if ctrls[n].get("diverged") else
                 _cell(ctrls[n], key, scale, digits) for n in names]
        print(f"  {label:<27}" + "".join(f"{c:>{width}}" for c in cells))
    for n in names:
        ws = ctrls[n].get("warnings") or []
        if ws:
            print(f"  {n} warnings: " + ", ".join(
                f"{w['kind'].replace('_', ' ')} ({format_number(w['value'], 3)} {w['unit']} "
                f"at {w['time_s']:.2f} s)" for w in ws))
    if not samples:
        return
    wide = width + 8
    print("  over the samples, median [max] (stable samples only):")
    print(f"  {'':<27}" + "".join(f"{n:>{wide}}" for n in names))
    stable = [f"{round(ctrls[n]['samples']['stable_fraction'] * samples)}/{samples}"
              for n in names]
    print(f"  {'stable':<27}" + "".join(f"{c:>{wide}}" for c in stable))
    for key, label, scale, digits in _ROWS:
        if key not in ctrls[names[0]]["samples"] or (key.startswith("fault") and not faults):
            continue
        cells = []
        for n in names:
            s = ctrls[n]["samples"][key]
            med = format_number(s["median"], digits, fixed=True, scale=scale)
            mx = format_number(s["max"], digits, fixed=True, scale=scale)
            cells.append(f"{med} [{mx}]")
        print(f"  {label:<27}" + "".join(f"{c:>{wide}}" for c in cells))


def _check_outputs(args: argparse.Namespace) -> None:
    distinct_outputs({"--json": args.json, "--record": args.record, "--plots": args.plots})
    if args.json:
        check_output_file(args.json, "--json")
    if args.record:
        check_output_file(args.record, "--record", suffix=".rrd")
    if args.plots:
        check_output_dir(args.plots, "--plots")


def _run(args: argparse.Namespace) -> int:
    _check_outputs(args)      # before the heavy imports: a bad path costs nothing
    from ddwmr_twin.io.json_out import write_json  # lazy: start-up
    from ddwmr_twin.studies.compare import compare_controllers
    from ddwmr_twin.studies.runner import process_executor

    scenario = _scenario(args)
    if scenario.mode != "tracking":
        raise ScenarioError(f"{COMMAND} needs a tracking scenario; {scenario.name!r} is "
                            f"{scenario.mode}")
    types = _controllers(args, scenario)
    spec = _spec(args, scenario)
    total = len(types) * (1 + (spec.samples if spec is not None else 0))
    show = not args.no_progress and sys.stderr.isatty()
    from tqdm import tqdm  # lazy: start-up

    with tqdm(total=total, desc=f"{scenario.name} x{len(types)} controllers", unit="run",
              file=sys.stderr, disable=not show, leave=False) as bar, \
            process_executor(args.workers) as pool:
        cmp = compare_controllers(scenario, types, plant=args.plant, spec=spec, executor=pool,
                                  progress=lambda: bar.update(1),
                                  capture_rate_hz=args.log_rate if args.record else None)
    summary = cmp.summary()
    if not args.quiet:
        print_table(summary)
        sys.stdout.flush()
    if args.json:
        write_json(args.json, summary)
        announce(args.json, "comparison JSON", quiet=args.quiet)
    results = cmp.results()
    if args.record and results:
        from ddwmr_twin.sinks.rerun.controllers import record_comparison  # lazy: rerun on use

        record_comparison(cmp, summary=summary, path=Path(args.record),
                          log_rate_hz=args.log_rate)
        announce(args.record, f"Rerun recording, {len(results)} controllers", quiet=args.quiet)
    elif args.record and not args.quiet:
        print(f"wrote no recording to {args.record}: no controller finished a nominal run",
              file=sys.stderr)
    if args.plots and results:
        from ddwmr_twin.sinks.plots.compare import write_comparison_plots  # lazy: matplotlib

        announce_figures(args.plots, write_comparison_plots(cmp, Path(args.plots),
                                                            summary=summary),
                         quiet=args.quiet)
    elif args.plots and not args.quiet:
        print(f"wrote no figures into {args.plots}: no controller finished a nominal run",
              file=sys.stderr)
    failed = [(label, c["error"]) for label, c in summary["controllers"].items()
              if c.get("diverged")]
    for label, error in failed:
        print(f"{PROG}: {COMMAND}: controller {label}: {error}", file=sys.stderr)
    return 1 if failed else 0


def compare_main(argv: list[str]) -> int:
    """Entry of ``compare-controllers`` (``cli.main.SUBCOMMANDS``); returns the exit code."""
    return run_guarded(PROG, build_parser(), argv, _run)
