"""Command line: ``python -m ddwmr_twin SCENARIO [options]`` (also ``ddwmr-twin``).

The only module that parses arguments and does I/O. Exit codes: 0 success; 2 bad input (one
line on stderr naming the problem, nothing written); 1 the simulation failed (diverged: the
time and the offending state are said).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, NoReturn

from ddwmr_twin.errors import OutputError, ParameterError, ScenarioError, SimulationError, TwinError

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
        "TOML file) on the MuJoCo twin or the paper's analytic model."))
    p.add_argument("scenario", nargs="?", help="built-in scenario name (see --list) or a "
                   "path to a scenario .toml file")
    p.add_argument("--list", action="store_true", help="list the built-in scenarios and exit")
    p.add_argument("--plant", choices=("mujoco", "analytic"), help="plant to simulate "
                   "(default: the scenario's, normally mujoco)")
    p.add_argument("--actuator", choices=("python", "native"), help="actuator layer of the "
                   "MuJoCo plant: python (ours, default) or native (MuJoCo's dcmotor)")
    p.add_argument("--compare", action="store_true", help="run both plants and report their "
                   "agreement")
    p.add_argument("--duration", type=_positive_float, metavar="S",
                   help="simulated time [s] (default: the scenario's)")
    p.add_argument("--json", metavar="PATH", help="write the metrics as JSON to PATH")
    p.add_argument("--quiet", action="store_true", help="print no summary table")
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
    m.add_argument("--no-progress", action="store_true", help="no progress bar")
    s = p.add_argument_group("Sensors")
    s.add_argument("--sensors", choices=("ideal", "realistic"),
                   help="sensor chain (default: the scenario's, normally ideal)")
    return p


def _fail(code: int, message: str) -> int:
    one_line = " ".join(str(message).split())
    print(f"{PROG}: error: {one_line}", file=sys.stderr)
    return code


def _list_scenarios() -> int:
    from ddwmr_twin.scenario import builtin_scenarios, load_scenario

    names = list(builtin_scenarios())
    width = max(len(n) for n in names) + 1
    for name in names:
        sc = load_scenario(name)
        print(f"{name:<{width}} {sc.mode:<10} {sc.duration_s:>8.1f} s  {sc.description}")
    return 0


def _fmt(v: Any, unit: str = "", scale: float = 1.0, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v * scale:.{digits}f}{unit}"


def _print_summary(m: dict[str, Any]) -> None:
    print(f"scenario {m['scenario']}  plant {m['plant']}  {m['sim_time_s']:.1f} s simulated "
          f"in {m['wall_time_s']:.2f} s")
    if "rrmse_percent" in m:
        r = m["rrmse_percent"]
        print(f"  {'':<22}{'X':>9}{'Y':>9}{'theta':>9}")
        print(f"  {'RRMSE [%]':<22}{_fmt(r['x']):>9}{_fmt(r['y']):>9}{_fmt(r['theta']):>9}")
        e = m["rmse"]
        print(f"  {'RMSE [m, m, rad]':<22}{_fmt(e['x_m'], digits=4):>9}"
              f"{_fmt(e['y_m'], digits=4):>9}{_fmt(e['theta_rad'], digits=4):>9}")
        s = m["steady_rmse"]
        print(f"  steady-state RMSE after {s['window_start_s']:g} s: position "
              f"{_fmt(s['position_m'], ' mm', 1e3)}, heading {_fmt(s['theta_rad'], ' rad', 1, 4)}")
        print(f"  settling time (1 cm band): {_fmt(m['settling_time_s'], ' s')}")
    if "step_response" in m:
        sr = m["step_response"]
        print(f"  step {sr['step_voltage_v']:g} V, per volt: v peak {sr['v_peak']:.4f} m/s, "
              f"v final {sr['v_final']:.4f} m/s, omega peak {sr['omega_peak']:.4f} rad/s, "
              f"omega final {sr['omega_final']:.4f} rad/s")
    print(f"  max |u| {m['max_abs_voltage_v']:.2f} V, max |i| {m['max_abs_current_a']:.2f} A, "
          f"electrical energy {m['electrical_energy_j']:.1f} J")


def _check_outputs(args: argparse.Namespace) -> None:
    from ddwmr_twin.outputs import check_output_dir, check_output_file

    if args.json:
        check_output_file(args.json, "--json")
    if args.record:
        check_output_file(args.record, "--record", suffix=".rrd")
    if args.plots:
        check_output_dir(args.plots, "--plots")
    if args.connect is not None:
        from ddwmr_twin.recording import viewer_url

        viewer_url(args.connect)


def _json_ready(value: Any) -> Any:
    """Metrics with non-finite numbers as null (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: str, data: dict[str, Any]) -> None:
    """Write ``data`` as JSON to ``path`` atomically, non-finite numbers as null."""
    from ddwmr_twin.outputs import atomic_write_text

    atomic_write_text(path, json.dumps(_json_ready(data), indent=2, allow_nan=False) + "\n")


def _scenario(args: argparse.Namespace):
    from ddwmr_twin.scenario import load_scenario

    sc = load_scenario(args.scenario)
    changes: dict[str, Any] = {}
    if args.actuator:
        import dataclasses

        changes["plant"] = dataclasses.replace(sc.plant, actuator=args.actuator)
    if args.duration is not None:
        ticks = args.duration * sc.controller.rate_hz
        if abs(ticks - round(ticks)) > 1e-6:
            raise ScenarioError(f"--duration {args.duration:g} must be a whole number of "
                                f"control periods ({sc.controller.period_s:g} s)")
        changes["duration_s"] = float(args.duration)
    if args.sensors:
        from ddwmr_twin import sensors

        changes = sensors.apply_cli_choice(sc, args.sensors, changes)
    return sc.with_changes(**changes) if changes else sc


def _single(args: argparse.Namespace, scenario, live) -> tuple[dict[str, Any], list]:
    from ddwmr_twin.api import scenario_metrics
    from ddwmr_twin.metrics import agreement
    from ddwmr_twin.simulation import run

    plants = ["mujoco", "analytic"] if args.compare else [args.plant or scenario.plant.type]
    results = [run(scenario, plant=p, observer=live.observer(p) if live else None)
               for p in plants]
    m = scenario_metrics(scenario, results[0])
    if args.compare:
        m["analytic"] = scenario_metrics(scenario, results[1])
        m["agreement"] = agreement(results[0], results[1])
    return m, results


def _live(args: argparse.Namespace, scenario):
    """A live Rerun stream (``--spawn``/``--connect``), opened before the simulation."""
    if not args.spawn and args.connect is None:
        return None
    from ddwmr_twin.recording import LiveStream

    plants = ["mujoco", "analytic"] if args.compare else [args.plant or scenario.plant.type]
    return LiveStream(scenario, plants=plants, spawn=args.spawn, connect=args.connect,
                      log_rate_hz=args.log_rate)


def _sinks(args: argparse.Namespace, scenario, results: list, metrics: dict[str, Any],
           live) -> None:
    if live is not None:
        live.finish(results, metrics)
    if args.record:
        from ddwmr_twin.recording import record_results

        record_results(results, scenario=scenario, metrics=metrics, path=Path(args.record),
                       log_rate_hz=args.log_rate)
    if args.plots:
        from ddwmr_twin.plots import write_plots

        write_plots(results, Path(args.plots), metrics=metrics)


def _study(args: argparse.Namespace, scenario) -> int:
    from ddwmr_twin.montecarlo import cli_study

    return cli_study(args, scenario, print_summary=not args.quiet)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        return _fail(2, str(exc))
    except SystemExit as exc:   # --help
        return int(exc.code or 0)
    if args.list:
        return _list_scenarios()
    if not args.scenario:
        return _fail(2, "a scenario is required: a built-in name (see --list) or a .toml path")
    if args.compare and args.plant:
        return _fail(2, "--compare runs both plants; drop --plant")
    try:
        _check_outputs(args)
        scenario = _scenario(args)
        if args.samples is not None or args.sample is not None:
            return _study(args, scenario)
        live = _live(args, scenario)
        metrics, results = _single(args, scenario, live)
        if args.json:
            write_json(args.json, metrics)
        _sinks(args, scenario, results, metrics, live)
        if not args.quiet:
            _print_summary(metrics)
            if "agreement" in metrics:
                _print_summary(metrics["analytic"])
                a = metrics["agreement"]
                print(f"agreement twin vs analytic: position RMS {a['position_rms_m'] * 1e3:.2f}"
                      f" mm (max {a['position_max_m'] * 1e3:.2f} mm), heading RMS "
                      f"{a['theta_rms_rad']:.4f} rad")
        return 0
    except (ScenarioError, ParameterError, OutputError) as exc:
        return _fail(2, str(exc))
    except SimulationError as exc:
        return _fail(1, f"simulation failed: {exc}")
    except TwinError as exc:
        return _fail(1, str(exc))
    except KeyboardInterrupt:
        return _fail(130, "interrupted; no output written")


def entry() -> None:
    """Console-script entry point."""
    sys.exit(main())
