"""Command line: ``python -m ddwmr_twin SCENARIO [options]`` (also ``ddwmr-twin``).

The only module that parses arguments and does I/O. Exit codes: 0 success; 2 bad input (one
line on stderr naming the problem, nothing written); 1 the simulation failed: it diverged
(the time and the offending state are said; nothing written), or the robot did not track its
reference (``"tracking": false``: final position error above ``metrics.max_final_error_m``;
the outputs are written, so the run can be looked at).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from ddwmr_twin.cli.logopts import exit_for, fail
from ddwmr_twin.cli.report import (
    announce,
    announce_figures,
    print_agreement,
    print_summary_table,
    silence_stdout,
    untracked_message,
)
from ddwmr_twin.cli.robot import ROBOT_HELP, announce_robot, robot_option
from ddwmr_twin.errors import (
    OutputError,
    ParameterError,
    ScenarioError,
    TwinError,
)
from ddwmr_twin.io.outputs import check_output_dir, check_output_file, distinct_outputs

__all__ = ["main", "build_parser"]

PROG = "ddwmr-twin"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _number_type(kind: type, *, strict: bool):
    """argparse type: a finite ``kind`` (float or int) > 0 (``strict``) or >= 0."""
    word = "a number" if kind is float else "a whole number"
    bound = "> 0" if strict else ">= 0"

    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {word}, got {text!r}") from None
        if not math.isfinite(v) or (v <= 0 if strict else v < 0):
            raise argparse.ArgumentTypeError(f"expected {word} {bound}, got {text!r}")
        return v

    return parse


_positive_float = _number_type(float, strict=True)
_nonneg_float = _number_type(float, strict=False)
_positive_int = _number_type(int, strict=True)
_nonneg_int = _number_type(int, strict=False)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the CLI."""
    p = _Parser(prog=PROG, description=(
        "Digital twin of a differential-drive robot: run a scenario (a built-in name or a "
        "TOML file) on the MuJoCo twin or the paper's analytic model. Other commands: "
        "'fit LOG' (calibrate the twin from a robot's log), 'replay LOG' (the twin "
        "driven by a log), 'robot MODEL.xml' (the design model derived from your robot's "
        "MJCF file); see 'fit --help', 'replay --help', 'robot --help'."))
    p.add_argument("scenario", nargs="?", help="built-in scenario name (see --list) or a "
                   "path to a scenario .toml file")
    p.add_argument("--list", action="store_true", help="list the built-in scenarios and exit")
    p.add_argument("--plant", choices=("mujoco", "analytic"), help="plant to simulate "
                   "(default: the scenario's, normally mujoco)")
    p.add_argument("--actuator", choices=("plugin", "python", "native"), help="actuator "
                   "layer of the MuJoCo plant: plugin (ours as a MuJoCo actuator plugin, "
                   "default), python (ours in Python) or native (MuJoCo's dcmotor)")
    p.add_argument("--compare", action="store_true", help="run both plants and report their "
                   "agreement")
    p.add_argument("--controller", metavar="TYPE", help="controller: paper, kanayama, mpc, "
                   "module:Class or file.py:Class (a path from the current folder); default: "
                   "the scenario's [controller] type")
    p.add_argument("--duration", type=_positive_float, metavar="S",
                   help="simulated time [s] (default: the scenario's)")
    p.add_argument("--json", metavar="PATH", help="write the metrics as JSON to PATH")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors: no summary "
                   "table, no line per output written")
    g = p.add_argument_group("Rerun")
    g.add_argument("--record", metavar="PATH.rrd", help="save a Rerun recording")
    g.add_argument("--spawn", action="store_true", help="open the Rerun viewer and stream")
    g.add_argument("--connect", nargs="?", const="", metavar="URL",
                   help="stream to a running Rerun viewer (default URL: the local viewer)")
    g.add_argument("--log-rate", type=_positive_float, default=50.0, metavar="HZ",
                   help="logging rate of the recording [Hz] (default 50)")
    g.add_argument("--plots", metavar="DIR", help="write PNG figures (paper Fig. 6-11 style) "
                   "to DIR")
    m = p.add_argument_group("Monte Carlo (parameter uncertainty, paper §4.2)")
    m.add_argument("--samples", type=_positive_int, metavar="N",
                   help="run N parameter samples instead of one nominal run")
    m.add_argument("--spread", type=_nonneg_float, metavar="F",
                   help="relative spread of the uncertain parameters (default 0.10 = ±10 %%)")
    m.add_argument("--distribution", choices=("uniform", "normal"),
                   help="sample distribution (default uniform)")
    m.add_argument("--sampler", choices=("random", "lhs"),
                   help="plain random or Latin hypercube sampling (default random)")
    m.add_argument("--seed", type=_nonneg_int, help="random seed (default 0)")
    m.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                   help="worker processes (default 1)")
    m.add_argument("--sample", type=_nonneg_int, metavar="K",
                   help="replay sample K of the study alone (with its recording)")
    m.add_argument("--resume", action="store_true", help="continue an interrupted study from "
                   "its journal (PATH.samples.jsonl beside its --json, --record or --plots "
                   "PATH): give the same options; only the samples not in it run")
    m.add_argument("--no-progress", action="store_true", help="no progress bar or lines")
    m.add_argument("--no-batch", action="store_true", help="run the samples one at a time "
                   "(default: stepped together in batches where the study allows it; the "
                   "same results)")
    s = p.add_argument_group("Sensors")
    s.add_argument("--sensors", choices=("ideal", "realistic"),
                   help="sensor chain (default: the scenario's, normally ideal)")
    lg = p.add_argument_group("Robot logs and parameters (docs/calibration.md)")
    lg.add_argument("--log", metavar="PATH.csv", help="write the run as a robot log (CSV: "
                    "voltages, wheel speeds, currents, pose as the sensors saw them)")
    lg.add_argument("--bag", metavar="PATH.mcap", help="write the run as a ROS 2 bag (.mcap "
                    "or .db3)")
    lg.add_argument("--params", metavar="FILE.toml", help="robot parameters: the "
                    "[parameters] table of FILE (e.g. from fit --toml; or the parameters of a "
                    "fit or robot --json) over the scenario's")
    lg.add_argument("--robot", metavar="PATH", help=ROBOT_HELP + "; it replaces the "
                    "scenario's robot, whose [parameters] then override its design model")
    return p


def _fail(code: int, message: str) -> int:
    return fail(PROG, code, message)


def _list_scenarios() -> int:
    import tomllib

    from ddwmr_twin.sim.scenario import builtin_scenarios, load_scenario  # lazy: start-up

    files = builtin_scenarios()
    width = max(len(n) for n in files) + 1
    for name, path in files.items():
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        if "robot" in data:     # its robot is derived when it runs: no simulator for a list
            mode, duration = data.get("mode", "tracking"), float(data.get("duration_s", 30.0))
            desc = data.get("description", "")
        else:
            sc = load_scenario(name)
            mode, duration, desc = sc.mode, sc.duration_s, sc.description
        print(f"{name:<{width}} {mode:<10} {duration:>8.1f} s  {desc}")
    return 0


def _check_outputs(args: argparse.Namespace) -> None:
    distinct_outputs({"--json": args.json, "--log": args.log, "--bag": args.bag,
                      "--record": args.record, "--plots": args.plots})
    if args.json:
        check_output_file(args.json, "--json")
    if args.log:
        check_output_file(args.log, "--log", suffix=".csv")
    if args.bag:
        from ddwmr_twin.io.log_bag import BAG_SUFFIXES  # lazy: start-up

        if Path(args.bag).suffix not in BAG_SUFFIXES:
            raise OutputError(f"--bag {args.bag!r}: the file name must end in "
                              f"{' or '.join(BAG_SUFFIXES)}")
        check_output_file(args.bag, "--bag")
    if args.record:
        check_output_file(args.record, "--record", suffix=".rrd")
    if args.plots:
        check_output_dir(args.plots, "--plots")
    if args.connect is not None:
        from ddwmr_twin.sinks.rerun.viewer import viewer_url  # lazy: start-up

        viewer_url(args.connect)


def _scenario(args: argparse.Namespace, *, announce: bool = True):
    """The scenario of ``args`` with the command line's overrides; with ``announce`` its
    controller is resolved now and a user's file named (:func:`announce_controller`)."""
    from ddwmr_twin.sim.scenario import load_scenario  # lazy: start-up

    sc = load_scenario(args.scenario, robot=robot_option(getattr(args, "robot", None)))
    announce_robot(sc.robot, quiet=bool(getattr(args, "quiet", False)), plant=sc.plant)
    changes: dict[str, Any] = {}
    if args.params:
        from ddwmr_twin.io.params_toml import read_parameters_file  # lazy: start-up

        table = read_parameters_file(args.params)
        try:
            if sc.robot is None:
                changes["params"] = sc.params.with_overrides(table)
            else:
                from ddwmr_twin.sim.robot_table import robot_overrides  # lazy: mujoco

                changes["params"] = robot_overrides(sc.robot, sc.params, table)
        except (ParameterError, ScenarioError) as exc:
            raise ParameterError(f"--params {args.params!r}: {exc}") from None
    if args.actuator:
        changes["plant"] = dataclasses.replace(sc.plant, actuator=args.actuator)
    if args.duration is not None:
        ticks = args.duration * sc.controller.rate_hz
        if abs(ticks - round(ticks)) > 1e-6:
            raise ScenarioError(f"--duration {args.duration:g} must be a whole number of "
                                f"control periods ({sc.controller.period_s:g} s)")
        changes["duration_s"] = float(args.duration)
    if args.sensors:
        from ddwmr_twin.sim import sensors  # lazy: start-up

        changes["extra"] = {**sc.extra,
                            "sensors": sensors.preset_keeping_seed(sc, args.sensors)}
    sc = sc.with_changes(**changes) if changes else sc
    if getattr(args, "controller", None) is not None:
        if sc.mode != "tracking":
            raise ScenarioError(f"--controller: scenario {sc.name!r} is {sc.mode} (its "
                                "voltages are given); a controller runs only in tracking mode")
        sc = with_controller(sc, args.controller)
    if announce and sc.mode == "tracking":
        announce_controller(sc, option_text=getattr(args, "controller", None))
    return sc


def with_controller(scenario, type_text: str, *, option: str = "--controller"):
    """``scenario`` with the controller ``type_text`` from the command line: a relative
    file path is taken from the current folder. The scenario's own type is kept as it is
    (with its ``[controller.options]``); any other runs with its default options (the
    scenario's belong to its own controller)."""
    from ddwmr_twin.controllers.config import parse_controller_type  # lazy: start-up

    try:
        parsed = parse_controller_type(type_text, option)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None
    text = type_text
    if parsed.kind == "file" and not Path(parsed.target).expanduser().is_absolute():
        text = f"{Path.cwd() / parsed.target}:{parsed.attribute}"
    cfg = scenario.controller
    if type_text == cfg.type:       # the scenario's own (a path from the scenario's folder)
        return scenario
    return scenario.with_changes(controller=dataclasses.replace(cfg, type=text, options={}))


def announce_controller(scenario, *, option_text: str | None = None,
                        option: str = "--controller") -> None:
    """Resolve the scenario's controller before anything runs (bad type: ScenarioError,
    exit 2, naming ``option`` if the type came from it) and, for a user's module or file,
    say on stderr which file was loaded."""
    from ddwmr_twin.controllers import registry  # lazy: start-up

    try:
        resolved = registry.check(scenario)
    except ScenarioError as exc:
        if option_text is None:
            raise
        raise ScenarioError(str(exc).replace(f"controller.type {scenario.controller.type!r}",
                                             f"{option} {option_text!r}")) from None
    if not resolved.builtin:
        print(f"{PROG}: {registry.describe(resolved)}", file=sys.stderr)


def _single(args: argparse.Namespace, scenario, live) -> tuple[dict[str, Any], list]:
    from ddwmr_twin.sim.loop import run  # lazy: start-up (mujoco, python-control)
    from ddwmr_twin.sim.metrics import agreement, scenario_metrics

    plants = ["mujoco", "analytic"] if args.compare else [args.plant or scenario.plant.type]
    # a recording or a stream shows MuJoCo's own state, captured at the logging rate
    capture = args.log_rate if (args.record or live is not None) else None
    results = [run(scenario, plant=p, observer=live.observer(p) if live else None,
                   capture_rate_hz=capture) for p in plants]
    m = scenario_metrics(scenario, results[0])
    if args.compare:
        m["analytic"] = scenario_metrics(scenario, results[1])
        m["agreement"] = agreement(results[0], results[1])
    return m, results


def _live(args: argparse.Namespace, scenario):
    """A live Rerun stream (``--spawn``/``--connect``), opened before the simulation."""
    if not args.spawn and args.connect is None:
        return None
    from ddwmr_twin.sinks.rerun.live import LiveStream  # lazy: rerun loads when asked for

    plants = ["mujoco", "analytic"] if args.compare else [args.plant or scenario.plant.type]
    return LiveStream(scenario, plants=plants, spawn=args.spawn, connect=args.connect,
                      log_rate_hz=args.log_rate)


def _outputs(args: argparse.Namespace, scenario, results: list, metrics: dict[str, Any],
             live) -> None:
    """Write every output asked for; one line on stderr as each one is complete."""
    if args.json:
        from ddwmr_twin.io.json_out import write_json  # lazy: start-up (numpy)

        write_json(args.json, metrics)
        announce(args.json, "metrics JSON", quiet=args.quiet)
    if live is not None:
        live.finish(results, metrics)
        if not args.quiet:
            print(f"streamed the run to the Rerun viewer at {', '.join(live.urls)}",
                  file=sys.stderr, flush=True)
    if args.record:
        from ddwmr_twin.sinks.rerun.record import record_results  # lazy: rerun when asked for

        record_results(results, scenario=scenario, metrics=metrics, path=Path(args.record),
                       log_rate_hz=args.log_rate)
        announce(args.record, "Rerun recording", quiet=args.quiet)
    if args.plots:
        from ddwmr_twin.sinks.plots.run import write_plots  # lazy: matplotlib when asked for

        announce_figures(args.plots, write_plots(results, Path(args.plots), metrics=metrics),
                         quiet=args.quiet)
    if args.log or args.bag:
        _write_logs(args, results[0])


def _print_run(metrics: dict[str, Any]) -> None:
    print_summary_table(metrics)
    if "agreement" in metrics:
        print_summary_table(metrics["analytic"])
        print_agreement(metrics["agreement"])


def _to_stdout(print_fn: Callable[[], Any]) -> Any:
    """Run ``print_fn`` (which prints the summary) and flush; if the reader of stdout has
    gone (``… | head``), end the printing quietly and let the command finish its work."""
    try:
        out = print_fn()
        sys.stdout.flush()
        return out
    except BrokenPipeError:
        silence_stdout()
        return None


def _write_logs(args: argparse.Namespace, result) -> None:
    """The run as the robot's sensors saw it, as CSV (``--log``) and as a bag (``--bag``)."""
    from ddwmr_twin.calibration.logs import log_from_result  # lazy: start-up

    log = log_from_result(result)
    if args.log:
        from ddwmr_twin.io.log_csv import write_csv_log  # lazy: start-up

        write_csv_log(log, args.log)
        announce(args.log, f"robot log CSV, {log.n_samples} samples", quiet=args.quiet)
    if args.bag:
        from ddwmr_twin.io.log_bag import write_bag_log  # lazy: rosbags when asked for

        p = result.info["params"]
        write_bag_log(log, args.bag, wheel_radius_m=(p.right.wheel_radius_m,
                                                     p.left.wheel_radius_m),
                      half_track_m=p.half_track_m)
        announce(args.bag, f"ROS 2 bag, {log.n_samples} samples", quiet=args.quiet)


def _study(args: argparse.Namespace, scenario) -> int:
    from ddwmr_twin.cli.study import cli_study  # lazy: studies load only when asked for

    code = _to_stdout(lambda: cli_study(args, scenario, print_summary=not args.quiet))
    return 0 if code is None else int(code)  # None: stdout's reader left while printing


SUBCOMMANDS: dict[str, str] = {
    "plugin": "ddwmr_twin.cli.plugin:main",
    "fit": "ddwmr_twin.cli.fit:cli_fit",
    "replay": "ddwmr_twin.cli.replay:cli_replay",
    "compare-controllers": "ddwmr_twin.cli.compare:compare_main",
    "robot": "ddwmr_twin.cli.robot:cli_robot",
    "tune": "ddwmr_twin.cli.tune:tune_main",
}
"""Commands other than running a scenario: first argument → ``module:function``. The function
takes the remaining arguments (``list[str]``) and returns the exit code; it is imported only
when its command is given (start-up time)."""


def _subcommand(name: str, argv: list[str]) -> int:
    import importlib

    module, func = SUBCOMMANDS[name].split(":")
    return int(getattr(importlib.import_module(module), func)(argv))


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in SUBCOMMANDS:
        return _subcommand(argv[0], argv[1:])
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        return _fail(2, str(exc))
    except SystemExit as exc:   # --help
        return int(exc.code or 0)
    except BrokenPipeError:     # --help | head
        silence_stdout()
        return 0
    if args.list:
        return _to_stdout(_list_scenarios) or 0
    if not args.scenario:
        return _fail(2, "a scenario is required: a built-in name (see --list) or a .toml path")
    if args.compare and args.plant:
        return _fail(2, "--compare runs both plants; drop --plant")
    args.argv = argv  # for the command that resumes an interrupted study
    if (args.log or args.bag) and (args.samples is not None or args.sample is not None):
        return _fail(2, "--log and --bag write one run; they do not go with --samples or "
                        "--sample")
    try:
        _check_outputs(args)
        scenario = _scenario(args)
        if args.samples is not None or args.sample is not None:
            return _study(args, scenario)
        if args.resume:
            return _fail(2, "--resume continues a Monte Carlo study: give its --samples N and "
                            "its other options")
        live = _live(args, scenario)
        metrics, results = _single(args, scenario, live)
        if not args.quiet:
            _to_stdout(lambda: _print_run(metrics))
        _outputs(args, scenario, results, metrics, live)
        lost = [m for m in (metrics, metrics.get("analytic")) if m and m.get("tracking") is False]
        if lost:
            return _fail(1, untracked_message(lost[0]))
        return 0
    except (TwinError, KeyboardInterrupt) as exc:
        return exit_for(PROG, exc)


def entry() -> None:
    """Console-script entry point (the twin's warnings shown as one line each)."""
    from ddwmr_twin.cli.warnlines import install

    install()
    sys.exit(main())
