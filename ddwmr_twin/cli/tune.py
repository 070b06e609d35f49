"""``python -m ddwmr_twin tune SCENARIO --out tuned.toml [options]``: tune the controller's
gains over seeded plant samples of the uncertainty set, check them on held-out samples, and
write them as a runnable scenario (and, with ``--export``, for deployment).

Exit codes: 0 done — the gains were accepted and written, or refused (worse on the held-out
samples, or destabilising one: the line says why and only ``--json`` is written); 2 bad input
(nothing run, nothing written); 1 the twin failed; 130/143 interrupted (the journal is kept:
the same command with ``--resume`` continues).
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import signal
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
)
from ddwmr_twin.cli.robot import ROBOT_HELP
from ddwmr_twin.errors import OutputError, ScenarioError
from ddwmr_twin.io.outputs import check_output_file

__all__ = ["tune_main", "build_parser", "EXPORT_SUFFIXES"]

COMMAND = "tune"
EXPORT_SUFFIXES = (".json", ".h")


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``tune``."""
    p = SubParser(prog=f"{PROG} {COMMAND}", description=(
        "Tune the controller's gains (the tunables it declares: the paper controller's "
        "poles or LQR weights, Kanayama's gains) over seeded plant samples of the "
        "uncertainty set with CMA-ES; check them on held-out samples and write them as a "
        "runnable scenario. Gains worse on the held-out samples, or that destabilise one, "
        "are refused (nothing but --json is written)."))
    p.add_argument("scenario", help="built-in scenario name or a scenario .toml file")
    p.add_argument("--out", required=True, metavar="TUNED.toml", help="the tuned scenario "
                   "(the input with the new gains); its journal is kept beside it while the "
                   "tuning runs")
    p.add_argument("--params", metavar="FILE.toml", help="robot parameters: the "
                   "[parameters] table of FILE (e.g. from fit --toml) over the scenario's")
    p.add_argument("--robot", metavar="PATH", help=ROBOT_HELP + "; it replaces the "
                   "scenario's robot (its [parameters] then override the design model) and is "
                   "written as the tuned file's [robot] table")
    p.add_argument("--controller", metavar="TYPE", help="tune this controller instead of the "
                   "scenario's (paper, kanayama, module:Class, file.py:Class with a "
                   "tunables classmethod)")
    p.add_argument("--tune", metavar="LIST", help="comma-separated tunables to tune, by key "
                   "(outer_poles, inner_poles, lqr_q, options.k_x, ...) or name "
                   "(outer_poles[1]); default: all the controller declares")
    g = p.add_argument_group("plant samples")
    g.add_argument("--samples", type=_positive_int, default=10, metavar="N",
                   help="tuning samples (default 10)")
    g.add_argument("--spread", type=_nonneg_float, metavar="F",
                   help="relative spread (default: the scenario's [uncertainty], else 0.10)")
    g.add_argument("--distribution", choices=("uniform", "normal"))
    g.add_argument("--sampler", choices=("random", "lhs"))
    g.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the tuning samples "
                   "and of the search (default 0)")
    g.add_argument("--validate-samples", type=_positive_int, default=50, metavar="M",
                   help="held-out samples (default 50)")
    g.add_argument("--validate-seed", type=_nonneg_int, metavar="S", help="seed of the "
                   "held-out samples (default: drawn from --seed; never --seed itself)")
    o = p.add_argument_group("objective and search")
    o.add_argument("--objective", choices=("rrmse", "rmse", "p95", "energy-weighted"),
                   default="rrmse", help="rrmse: mean (RRMSE X + Y)/2; p95: its 95th "
                   "percentile; rmse: mean position RMSE; energy-weighted: tracking and "
                   "electrical energy, normalised by the starting gains (default rrmse)")
    o.add_argument("--energy-weight", type=_nonneg_float, default=0.5, metavar="W",
                   help="weight of the energy in energy-weighted, in [0, 1] (default 0.5)")
    o.add_argument("--budget", type=_positive_float, default=30.0, metavar="MIN",
                   help="wall-clock budget of the search [min] (default 30): a generation "
                   "starts only if it is expected to end within it; the held-out validation "
                   "follows")
    o.add_argument("--generations", type=_nonneg_int, metavar="G", help="at most G "
                   "generations (the report names the count that ran: it reproduces the "
                   "result on any machine)")
    o.add_argument("--popsize", type=_positive_int, metavar="P", help="candidates per "
                   "generation (default 4 + 3 ln d)")
    p.add_argument("--plant", choices=("mujoco", "analytic"), help="plant (default: the "
                   "scenario's)")
    p.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                   help="worker processes (default 1)")
    p.add_argument("--json", metavar="PATH", help="write the report as JSON (also when the "
                   "gains are refused)")
    p.add_argument("--record", metavar="PATH.rrd", help="a Rerun recording: the starting "
                   "and the tuned gains on the nominal plant, and the search's progress")
    p.add_argument("--export", action="append", default=[], metavar="PATH.json|PATH.h",
                   help="write the tuned gains and discrete matrices for deployment: JSON, "
                   "or a C header with the controller (repeatable)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted tuning "
                   "from its journal (OUT.tune.jsonl): give the same options")
    p.add_argument("--no-progress", action="store_true", help="no progress lines or bars")
    p.add_argument("--quiet", action="store_true", help="print no table")
    return p


def _check_outputs(args: argparse.Namespace) -> None:
    check_output_file(args.out, "--out", suffix=".toml")
    if args.json:
        check_output_file(args.json, "--json")
    if args.record:
        check_output_file(args.record, "--record", suffix=".rrd")
    for path in args.export:
        if Path(path).suffix not in EXPORT_SUFFIXES:
            raise OutputError(f"--export {path!r}: the file name must end in "
                              f"{' or '.join(EXPORT_SUFFIXES)}")
        check_output_file(path, "--export")
    paths = [args.out, args.json, args.record, *args.export]
    given = [Path(p).resolve() for p in paths if p]
    if len(set(given)) != len(given):
        raise OutputError("--out, --json, --record and --export must name different files")


def _scenario(args: argparse.Namespace):
    from ddwmr_twin.cli.main import _scenario as cli_scenario  # lazy: start-up

    ns = argparse.Namespace(scenario=args.scenario, actuator=None, duration=None,
                            sensors=None, controller=args.controller, params=args.params,
                            robot=args.robot, quiet=args.quiet)
    return cli_scenario(ns, announce=True)


def _settings(args: argparse.Namespace, scenario) -> Any:
    from ddwmr_twin.cli.study import cli_spec
    from ddwmr_twin.tuning.objective import Objective
    from ddwmr_twin.tuning.search import SearchSettings
    from ddwmr_twin.tuning.tune import TuneSettings

    spec = cli_spec(args, scenario)
    if args.energy_weight > 1.0:
        raise ScenarioError(f"--energy-weight {args.energy_weight:g} must be within [0, 1]")
    if args.popsize is not None and args.popsize < 2:
        raise ScenarioError(f"--popsize {args.popsize} must be at least 2")
    if args.validate_seed is not None and args.validate_seed == args.seed:
        raise ScenarioError(f"--validate-seed {args.validate_seed} must differ from --seed "
                            f"{args.seed}: held-out samples must be ones the tuning never saw")
    only = None
    if args.tune:
        only = tuple(n.strip() for n in args.tune.split(",") if n.strip())
        if not only:
            raise ScenarioError(f"--tune {args.tune!r}: give a comma-separated list of "
                                "tunables such as outer_poles,inner_poles")
    search = SearchSettings(seed=args.seed, popsize=args.popsize,
                            generations=args.generations, budget_s=60.0 * args.budget)
    return TuneSettings(spec=spec, objective=Objective(args.objective, args.energy_weight),
                        search=search, holdout_samples=args.validate_samples,
                        holdout_seed=args.validate_seed, tune=only, plant=args.plant,
                        workers=args.workers)


def _same(a: Any, b: Any) -> bool:
    """Whether two scenarios simulate the same (names aside; a controller file named from
    either folder)."""
    from ddwmr_twin.controllers.config import parse_controller_type
    from ddwmr_twin.controllers.registry import base_dir_of
    from ddwmr_twin.studies.journal import scenario_fingerprint

    def norm(sc: Any) -> str:
        cfg = sc.controller
        parsed = parse_controller_type(cfg.type)
        if parsed.kind == "file":
            path = Path(parsed.target).expanduser()
            if not path.is_absolute():
                path = base_dir_of(sc) / path
            cfg = dataclasses.replace(cfg, type=f"{path.resolve()}:{parsed.attribute}")
        return scenario_fingerprint(sc.with_changes(name="", controller=cfg))

    return norm(a) == norm(b)


def _scenario_text(args: argparse.Namespace, start, tuned, space, comments: list[str]) -> str:
    from ddwmr_twin.io.scenario_toml import tuned_scenario_text

    keys = sorted({t.key for t in space.tunables if not t.options})
    controller = {k: getattr(tuned.controller, k) for k in keys}
    previous = {k: getattr(start.controller, k) for k in keys}
    if args.controller:
        controller["type"] = tuned.controller.type
    options = dict(tuned.controller.options) if (
        any(t.options for t in space.tunables) or args.controller) else None
    robot = None
    if args.robot:
        from ddwmr_twin.cli.robot import robot_option

        robot = robot_option(args.robot)
    return tuned_scenario_text(start.source, args.out, controller=controller,
                               previous=previous, options=options,
                               params=start.params if args.params else None,
                               robot=robot, comments=comments)


def _precheck(args: argparse.Namespace, scenario) -> None:
    """Refuse, before any run, what would fail at the end: an export of a controller that has
    none, a tuned file that would not load as the scenario from the --out folder."""
    from ddwmr_twin.io.scenario_toml import check_loads_as
    from ddwmr_twin.tuning.tune import tuning_space

    if scenario.source is None:          # pragma: no cover - the CLI always loads a file
        raise ScenarioError("tune needs a scenario file to write the tuned one from")
    if args.export and scenario.controller.type not in ("paper", "kanayama"):
        raise ScenarioError(f"--export writes the paper's or Kanayama's controller; "
                            f"{scenario.controller.type!r} has no export")
    space = tuning_space(scenario, tuple(n.strip() for n in args.tune.split(","))
                         if args.tune else None)
    check_loads_as(_scenario_text(args, scenario, scenario, space, []), args.out, scenario,
                   _same)


def _command(args: argparse.Namespace, *, resume: bool) -> str:
    argv = list(getattr(args, "argv", []))
    if resume and "--resume" not in argv:
        argv.append("--resume")
    return "python -m ddwmr_twin tune " + shlex.join(argv)


def _comments(args: argparse.Namespace, result, report: dict[str, Any]) -> list[str]:
    from ddwmr_twin import __version__

    s = report
    v = s["validation"]
    obj = s["objective"]
    line = (f"held out ({s['held_out']['samples']} samples, seed {s['held_out']['seed']}): "
            f"objective {v['start']['summary']['objective']:.4g} -> "
            f"{v['tuned']['summary']['objective']:.4g} {obj['unit']}")
    nom = [v[k]["nominal"] for k in ("start", "tuned")]
    nominal = " -> ".join(f"{n['rrmse_x']:.2f} / {n['rrmse_y']:.2f} / {n['rrmse_theta']:.2f}"
                          for n in nom)
    return [f"Gains tuned by ddwmr-twin {__version__} (tune), from scenario "
            f"{result.scenario.name!r}{' with --params ' + args.params if args.params else ''}"
            f"{' on --robot ' + args.robot if args.robot else ''}.",
            f"Objective {obj['name']}: {obj['description']}, over "
            f"{s['tuning_samples']['samples']} plant samples ({s['uncertainty']['distribution']}"
            f" ±{100 * s['uncertainty']['spread']:g} %, seed {s['tuning_samples']['seed']}).",
            f"Search: CMA-ES ({s['search']['optimiser']}), {s['search']['generations']} "
            f"generations, {s['search']['evaluations']} evaluations ({s['search']['stopped']}).",
            line + ".", f"Nominal RRMSE X / Y / theta [%]: {nominal}.",
            f"Command: {_command(args, resume=False)}", "The keys marked 'tuned' changed."]


def _print(report: dict[str, Any]) -> None:
    from ddwmr_twin.cli.tune_print import print_report

    print_report(report)


def _write(args: argparse.Namespace, result, report: dict[str, Any]) -> None:
    from ddwmr_twin.cli.report import announce
    from ddwmr_twin.io.json_out import write_json

    quiet = args.quiet
    if result.accepted:
        from ddwmr_twin.io.scenario_toml import write_checked

        text = _scenario_text(args, result.scenario, result.tuned_scenario, result.space,
                              _comments(args, result, report))
        write_checked(text, args.out, result.tuned_scenario, _same)
        announce(args.out, "tuned scenario", quiet=quiet)
        for path in args.export:
            _export(path, result, report)
            announce(path, "gains for deployment", quiet=quiet)
        if args.record:
            from ddwmr_twin.sim.loop import run
            from ddwmr_twin.sinks.rerun.tuning import record_tuning  # lazy: rerun on use

            runs = [dataclasses.replace(run(sc, plant=args.plant, capture_rate_hz=50.0),
                                        plant=label)
                    for label, sc in (("start", result.scenario),
                                      ("tuned", result.tuned_scenario))]
            record_tuning(runs, scenario=result.tuned_scenario, report=report,
                          path=Path(args.record))
            announce(args.record, "Rerun recording", quiet=quiet)
    if args.json:
        write_json(args.json, report)
        announce(args.json, "tuning report", quiet=quiet)


def _export(path: str, result, report: dict[str, Any]) -> None:
    from ddwmr_twin import __version__
    from ddwmr_twin.controllers.deploy import deployment
    from ddwmr_twin.tuning.evaluate import build_controller

    sc = result.tuned_scenario
    dep = deployment(build_controller(sc), sc.controller_params)
    about = {"version": __version__, "generated_by": "ddwmr-twin tune",
             "scenario": sc.name, "objective": report["objective"]["name"],
             "held_out_objective": report["validation"]["tuned"]["summary"]["objective"]}
    if path.endswith(".h"):
        from ddwmr_twin.io.gains_header import write_gains_header

        write_gains_header(path, dep, comments=[
            f"scenario {sc.name!r}, ddwmr-twin {__version__}; objective "
            f"{report['objective']['name']}, held-out "
            f"{about['held_out_objective']:.4g} {report['objective']['unit']}"])
    else:
        from ddwmr_twin.io.gains_json import write_gains_json

        write_gains_json(path, dep, about=about)


def _run(args: argparse.Namespace) -> int:
    _check_outputs(args)                 # every output tried before the heavy imports
    from ddwmr_twin.cli.study import _interrupts
    from ddwmr_twin.studies.runner import StudyInterrupted
    from ddwmr_twin.tuning.journal import tune_journal_path
    from ddwmr_twin.tuning.report import tune_report
    from ddwmr_twin.tuning.tune import remove_journals, tune

    check_output_file(tune_journal_path(args.out), "the tuning's journal")
    scenario = _scenario(args)
    if scenario.mode != "tracking":
        raise ScenarioError(f"{COMMAND} needs a tracking scenario; {scenario.name!r} is "
                            f"{scenario.mode}")
    settings = _settings(args, scenario)
    _precheck(args, scenario)
    show = not args.no_progress
    progress = ("bar" if sys.stderr.isatty() else None) if show else None

    def note(text: str) -> None:
        if show:
            print(f"{PROG}: {COMMAND}: {text}", file=sys.stderr, flush=True)

    with _interrupts() as got:
        try:
            result = tune(scenario, settings, out=args.out, resume=args.resume,
                          progress=progress, note=note)
            report = tune_report(result, workers=args.workers)
            if not args.quiet:           # the table, then one 'wrote' line per output
                _print(report)
                sys.stdout.flush()
            _write(args, result, report)
            remove_journals(args.out)
        except KeyboardInterrupt as exc:
            sig = got.get("signal", signal.SIGINT)
            kept = (f"the evaluations that finished are kept in "
                    f"{str(tune_journal_path(args.out))!r}; resume with: "
                    f"{_command(args, resume=True)}")
            if not isinstance(exc, StudyInterrupted) and not tune_journal_path(args.out).exists():
                kept = "nothing was kept"
            print(f"{PROG}: interrupted ({signal.Signals(sig).name}); {kept}", file=sys.stderr)
            return 128 + int(sig)
    if not result.accepted:
        print(f"{PROG}: {COMMAND}: the tuned gains were refused, nothing written but the "
              f"report: {'; '.join(result.reasons)}", file=sys.stderr)
    return 0


def tune_main(argv: list[str]) -> int:
    """Entry of ``tune`` (``cli.main.SUBCOMMANDS``); returns the exit code."""
    parser = build_parser()

    def body(args: argparse.Namespace) -> int:
        args.argv = list(argv)
        return _run(args)

    return run_guarded(f"{PROG} {COMMAND}", parser, argv, body)
