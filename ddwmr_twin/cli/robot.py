"""A user's robot on the command line: ``--robot PATH`` for every command that runs the twin,
and ``python -m ddwmr_twin robot SCENARIO|MODEL.xml [--json PATH] [--toml PATH]``, which
prints the design model derived from the robot's MJCF file (each figure with the element of
the file it came from) and writes it as ``parameters`` in the layout of ``[parameters]``
(every key), which ``--params`` and ``fit --params`` read back.

``--robot PATH``: an MJCF file (``.xml``; its chassis and wheels found by shape) or a TOML
file with a ``[robot]`` table (its names honoured, its ``model`` relative to it).
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path
from typing import Any

from ddwmr_twin.cli.logopts import SubParser, run_guarded
from ddwmr_twin.errors import ScenarioError
from ddwmr_twin.io.format import format_number
from ddwmr_twin.io.outputs import check_output_file

__all__ = ["ROBOT_HELP", "robot_option", "robot_of_option", "announce_robot", "cli_robot",
           "build_robot_parser", "add_robot_option"]

PROG = "ddwmr-twin robot"

ROBOT_HELP = ("your robot: an MJCF file (.xml; chassis and wheels found by shape) or a TOML "
              "file with a [robot] table (docs/robots.md)")


def add_robot_option(p: argparse.ArgumentParser) -> None:
    """``--robot PATH`` of the log commands: the twin of a user's robot, whose derived design
    model is their starting (nominal) parameters."""
    p.add_argument("--robot", metavar="PATH", help=ROBOT_HELP + "; its derived design model "
                   "is the starting (nominal) parameters")


def robot_option(text: str | None) -> dict[str, Any] | None:
    """The ``[robot]`` table of ``--robot TEXT`` (``None``: no option), its model path made
    absolute."""
    if text is None:
        return None
    path = Path(text).expanduser()
    if path.suffix.lower() == ".toml":
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ScenarioError(f"--robot {text!r} does not exist") from None
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ScenarioError(f"--robot {text!r} cannot be read: {exc}") from None
        table = data.get("robot")
        if not isinstance(table, dict) or not isinstance(table.get("model"), str):
            raise ScenarioError(f"--robot {text!r} has no [robot] table with model = "
                                "\"PATH.xml\"")
        table = dict(table)
        model = Path(table["model"]).expanduser()
        table["model"] = str(model if model.is_absolute() else path.parent / model)
        return table
    if not path.is_file():
        raise ScenarioError(f"--robot {text!r} does not exist (give an MJCF .xml file or a "
                            ".toml file with a [robot] table)")
    return {"model": str(path.resolve())}


def robot_of_option(text: str | None) -> Any:
    """The :class:`~ddwmr_twin.plants.mujoco.robot.records.RobotModel` of ``--robot TEXT``
    (``None``: none)."""
    table = robot_option(text)
    if table is None:
        return None
    from ddwmr_twin.sim.robot_table import parse_robot  # lazy: mujoco

    return parse_robot(table, base_dir=None)


def announce_robot(robot: Any, *, prog: str = "ddwmr-twin", quiet: bool = False,
                   plant: Any = None) -> None:
    """One line on stderr per thing a user should know about how the twin took the robot:
    what was found by shape, what drove the wheels and was removed, a flipped wheel axis, the
    file's timestep and integrator where the scenario's ``plant`` runs others, the file's
    notes."""
    if robot is None or quiet:
        return
    name = robot.name
    lines = []
    if robot.by_shape:
        src = robot.source
        lines.append(f"robot {name}: found by shape: chassis {src.chassis!r}, wheels right "
                     f"{src.wheels[0]!r}, left {src.wheels[1]!r}")
    if robot.removed:
        lines.append(f"robot {name}: removed what drove the wheels (the twin's DC motors "
                     f"drive them now): {'; '.join(robot.removed)}")
    flipped = [w.joint for w in robot.wheels if w.flipped]
    if flipped:
        lines.append(f"robot {name}: axis of wheel joint {', '.join(flipped)} points right: "
                     "negated, so a positive wheel speed drives forward")
    if plant is not None and (plant.timestep_s != robot.file_timestep_s
                              or plant.integrator != robot.file_integrator):
        lines.append(f"robot {name}: runs at the scenario's timestep {plant.timestep_s:g} s "
                     f"({plant.integrator}), not the file's {robot.file_timestep_s:g} s "
                     f"({robot.file_integrator}): the motor model and the control rate are "
                     "set for the scenario's ([plant] timestep_s, integrator)")
    lines += [f"robot {name}: {note}" for note in robot.notes]
    for line in lines:
        print(f"{prog}: {line}", file=sys.stderr)


def build_robot_parser() -> argparse.ArgumentParser:
    p = SubParser(prog=PROG, description=(
        "Print the design model the twin derives from a robot's MJCF file (each figure with "
        "the element of the file it comes from) and write it in the layout of [parameters]."))
    p.add_argument("source", help="a scenario (.toml, or a built-in name) with a [robot] "
                   "table, or an MJCF file (.xml: chassis and wheels found by shape)")
    p.add_argument("--json", metavar="PATH", help="write the robot and its parameters as JSON "
                   "(parameters: every key of [parameters]; --params reads it)")
    p.add_argument("--toml", metavar="PATH", help="write the parameters as a [parameters] "
                   "TOML table")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    return p


def _source(text: str) -> tuple[Any, Any, str]:
    """(robot, parameters, where the parameters came from) of ``robot SOURCE``."""
    if Path(text).suffix.lower() == ".xml":
        robot = robot_of_option(text)
        return robot, robot.params, "the file (motors, gearbox, supply: Table 2)"
    from ddwmr_twin.sim.scenario import load_scenario  # lazy: start-up

    sc = load_scenario(text)
    if sc.robot is None:
        raise ScenarioError(f"scenario {sc.name!r} has no [robot] table: it runs the paper's "
                            "robot (models/ddwmr.xml); give a scenario with [robot] or an "
                            "MJCF .xml file")
    return sc.robot, sc.params, f"the file and the [parameters] of scenario {sc.name}"


def _follows_gearbox(robot: Any, params: Any, side: str, value: float) -> bool:
    """Whether ``side``'s dry friction ``value`` is its wheel joint's frictionloss through
    ``params``' gearbox (the file's friction, another gearbox)."""
    from ddwmr_twin.plants.mujoco.robot.figures import motor_friction_nm  # lazy: mujoco

    wheel = robot.wheels[0 if side == "right" else 1]
    return value == motor_friction_nm(wheel.frictionloss_nm, params.side(side))


def _rows(robot: Any, params: Any) -> list[tuple[str, float, str, str]]:
    from ddwmr_twin.calibration.parameters import value_of  # lazy: start-up

    out = []
    for d in robot.derived:
        head, _, key = d.key.partition(".")
        now = getattr(params.contact, key) if head == "contact" else value_of(params, d.key)
        was = "Table 2" if d.source.startswith("Table 2") else "the file"
        src = d.source if now == d.value else \
            f"the scenario's [parameters] ({was}: {d.value:g})"
        if key == "coulomb_friction_nm" and now != d.value and _follows_gearbox(
                robot, params, head, now):
            src = f"{d.source}, the gearbox of the scenario's [parameters]"
        out.append((d.key, float(now), d.unit, src))
    return out


def robot_json(robot: Any, params: Any) -> dict[str, Any]:
    """The robot and its parameters, JSON-ready (layout: docs/robots.md)."""
    from ddwmr_twin.calibration.parameters import parameters_table  # lazy: start-up

    src = robot.source
    return {
        "model": str(src.path), "chassis": src.chassis, "wheels": list(src.wheels),
        "found_by_shape": list(robot.by_shape), "removed": list(robot.removed),
        "flipped_wheels": [w.joint for w in robot.wheels if w.flipped],
        "casters": list(robot.casters), "notes": list(robot.notes),
        "derived": [{"key": k, "value": v, "unit": u, "source": s}
                    for k, v, u, s in _rows(robot, params)],
        "parameters": parameters_table(params),
    }


def print_robot(robot: Any, params: Any, where: str) -> None:
    """The design model for people."""
    src = robot.source
    print(f"robot {robot.name}: chassis {src.chassis!r}, wheels right {src.wheels[0]!r}, "
          f"left {src.wheels[1]!r}; parameters from {where}")
    rows = _rows(robot, params)
    width = max(len(k) for k, *_ in rows) + 2
    print(f"  {'parameter':<{width}}{'value':>14} {'unit':<11}from")
    for key, value, unit, source in rows:
        print(f"  {key:<{width}}{format_number(value, 6):>14} {unit:<11}{source}")
    total_m = params.total_mass_kg
    print(f"  whole robot: mass {format_number(total_m, 6)} kg, yaw inertia about the axle "
          f"midpoint {format_number(params.total_yaw_inertia_kgm2, 6)} kg·m²")


def _body(args: argparse.Namespace) -> int:
    from ddwmr_twin.cli.report import announce
    from ddwmr_twin.io.json_out import write_json
    from ddwmr_twin.io.outputs import distinct_outputs
    from ddwmr_twin.io.params_toml import write_parameters_toml

    distinct_outputs({"--json": args.json, "--toml": args.toml})
    if args.json:
        check_output_file(args.json, "--json")
    if args.toml:
        check_output_file(args.toml, "--toml", suffix=".toml")
    robot, params, where = _source(args.source)
    out = robot_json(robot, params)
    if not args.quiet:
        announce_robot(robot, prog=PROG)
        print_robot(robot, params, where)
        sys.stdout.flush()
    if args.json:
        write_json(args.json, out)
        announce(args.json, "robot and its parameters JSON", quiet=args.quiet)
    if args.toml:
        write_parameters_toml(args.toml, out["parameters"], comments=(
            f"Derived by ddwmr-twin robot from {robot.name} ({where}).",
            "Load it with --params FILE or paste it into a scenario."))
        announce(args.toml, "[parameters] table", quiet=args.quiet)
    return 0


def cli_robot(argv: list[str]) -> int:
    """Run ``robot`` with ``argv``; returns the exit code."""
    return run_guarded(PROG, build_robot_parser(), argv, _body)
