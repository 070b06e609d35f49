"""Scenarios: what to simulate, read from TOML files (schema in README) or built in code.

A scenario declares its mode (closed-loop ``tracking`` or ``open_loop``), reference or voltage
profile, duration, initial pose, controller settings, plant, timestep and parameter overrides.
Every field is validated; unknown keys are refused, with the accepted ones in the message.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ddwmr_twin import validation
from ddwmr_twin.controllers.config import ControllerConfig
from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.io.resources import scenario_dir
from ddwmr_twin.model import uncertainty
from ddwmr_twin.model.names import (
    ACTUATOR_NAMES,
    DEFAULT_INTEGRATOR,
    DEFAULT_TIMESTEP_S,
    INTEGRATOR_NAMES,
    MODE_NAMES,
    PLANT_NAMES,
    REFERENCE_TYPES,
)
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams
from ddwmr_twin.model.references import Lissajous, Reference, WaypointSpline, circle, eight
from ddwmr_twin.plants.base import Motion, Pose
from ddwmr_twin.sim import sensors
from ddwmr_twin.sim.faults import schedule as fault_schedule
from ddwmr_twin.sim.voltage import VoltageSeries, excitation_series, parse_excitation

__all__ = ["Scenario", "PlantConfig", "physics_timestep_s", "VoltageSegment", "VoltageSeries",
           "MetricsConfig", "load_scenario",
           "scenario_from_dict", "builtin_scenarios", "PLANTS", "MODES", "REFERENCE_TYPES"]

PLANTS = PLANT_NAMES
MODES = MODE_NAMES
_ORIGIN = Pose(0.0, 0.0, 0.0)


@dataclass(frozen=True, kw_only=True)
class PlantConfig:
    """Which plant and how it integrates.

    Attributes:
        type: ``"mujoco"`` (the twin) or ``"analytic"`` (the paper's model).
        timestep_s: MuJoCo physics timestep [s], an upper bound: the step that runs is the
            largest one not above it that divides the control period
            (:func:`physics_timestep_s`).
        integrator: MuJoCo integrator (``euler``, ``implicit``, ``implicitfast``, ``rk4``).
        actuator: actuator layer of the MuJoCo plant (``plugin``: ours, as a MuJoCo actuator
            plugin, the Python layer where it cannot be built; ``python``: ours, in Python;
            ``native``: MuJoCo's dcmotor).
    """

    type: str = "mujoco"
    timestep_s: float = DEFAULT_TIMESTEP_S
    integrator: str = DEFAULT_INTEGRATOR
    actuator: str = "plugin"


def physics_timestep_s(period_s: float, timestep_s: float) -> float:
    """The physics step that runs under a control period ``period_s`` [s] for a configured
    step ``timestep_s`` [s]: ``timestep_s`` itself when it divides the period (to within
    1e-6 of a whole number of steps), else the largest step not above it that does,
    ``period_s / ceil(period_s / timestep_s)``. So any control rate runs (45 Hz with 0.25 ms:
    89 steps of 0.2497 ms per period), never at a coarser step than the one configured."""
    ratio = period_s / timestep_s
    if abs(ratio - round(ratio)) <= 1e-6 and round(ratio) >= 1:
        return float(timestep_s)
    return period_s / math.ceil(ratio)


@dataclass(frozen=True)
class VoltageSegment:
    """Open-loop voltages (right, left) [V] held until ``until_s`` [s]."""

    until_s: float
    voltage_v: tuple[float, float]


@dataclass(frozen=True, kw_only=True)
class MetricsConfig:
    """Metric settings.

    Attributes:
        settling_time_s: start of the steady-state window of the steady-state RMSE [s].
        settle_band_m: position-error band for the settling time [m].
        max_final_error_m: a closed-loop run whose final position error exceeds this did not
            track its reference (``"tracking": false``, exit code 1) [m]; default 0.1 m,
            on a user's robot (``[robot]``, ``--robot``) half its half-track (the paper's
            0.1 m at W = 0.2 m: the bound scales with the robot).
        max_tracking_error_m: nor did one whose position error exceeds this at any time
            after ``settling_time_s`` [m]; ``None``: 10 % of the path's size, at least
            ``max_final_error_m`` (:func:`ddwmr_twin.sim.metrics.default_max_tracking_error_m`).
    """

    settling_time_s: float = 5.0
    settle_band_m: float = 0.01
    max_final_error_m: float = 0.1
    max_tracking_error_m: float | None = None


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A complete, validated description of one simulation.

    Attributes:
        name: short name (file stem for files).
        description: one line for people.
        mode: ``"tracking"`` or ``"open_loop"``.
        duration_s: simulated time [s].
        initial_pose: start pose.
        initial_motion: a moving start (wheel speeds, currents; rolling without slip), or
            ``None``: at rest (set by code, e.g. a replay from a log's first row; not a
            scenario-file key).
        reference: X, Y reference (tracking mode), else ``None``.
        reference_spec: the reference table as given (for reports).
        voltage_profile: open-loop voltages (open-loop mode): segments, or a
            :class:`~ddwmr_twin.sim.voltage.VoltageSeries` (an excitation signal, a logged
            sequence); else empty.
        controller: controller settings (its ``rate_hz`` is the sampling rate in both modes).
        plant: plant settings.
        params: the plant's robot parameters after overrides.
        controller_model: the validated ``[controller_model]`` table: ``base`` (``"plant"``
            or ``"paper"``) and parameter overrides, as in ``[parameters]``; see
            :attr:`controller_params`.
        metrics: metric settings.
        source: file the scenario came from, if any.
        extra: validated tables of the extensions (``uncertainty``, ``sensors``, ``faults``),
            see :data:`EXTENSIONS`.
        robot: a user's robot (``[robot]``, :mod:`ddwmr_twin.sim.robot_table`): its MJCF file
            and the design model derived from it, the base of ``params``; ``None``: the
            paper's robot (``models/ddwmr.xml``, Table 2).
    """

    name: str
    description: str = ""
    mode: str = "tracking"
    duration_s: float = 30.0
    initial_pose: Pose = _ORIGIN
    initial_motion: Motion | None = None
    reference: Reference | None = None
    reference_spec: dict[str, Any] = field(default_factory=dict)
    voltage_profile: tuple[VoltageSegment, ...] | VoltageSeries = ()
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    params: RobotParams = PAPER_PARAMS
    controller_model: dict[str, Any] = field(default_factory=dict)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    source: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    robot: Any = None

    @property
    def controller_params(self) -> RobotParams:
        """The design model: the parameters the controller is designed on.

        ``[controller_model]``'s overrides applied on top of the plant's parameters
        (``base = "plant"``, the default: without the table the controller is designed on the
        plant it drives) or on top of Table 2 (``base = "paper"``). A Monte Carlo sample
        changes the plant only, never this.
        """
        table = dict(self.controller_model)
        start = PAPER_PARAMS if table.pop("base", "plant") == "paper" else self.params
        return start.with_overrides(table) if table else start

    def with_changes(self, **changes: Any) -> Scenario:
        """A copy with fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


# ----------------------------------------------------------------------------------- parsing

_TOP_KEYS = ("name", "description", "mode", "duration_s", "initial_pose", "reference",
             "open_loop", "controller", "controller_model", "plant", "parameters", "metrics",
             "robot")
CONTROLLER_MODEL_BASES = ("plant", "paper")
"""Where ``[controller_model]`` starts from: the plant's parameters or Table 2."""
EXTENSIONS: dict[str, Callable[[Any], Any]] = {
    "uncertainty": uncertainty.parse_table,
    "sensors": sensors.parse_table,
    "faults": fault_schedule.parse_table,
}
"""Top-level tables handled by extension modules: key → parser. The function
takes the table as read from TOML and returns its validated form (stored in
``Scenario.extra[key]``), raising ScenarioError on bad input."""


def _where(ctx: str, key: str) -> str:
    return f"{ctx}.{key}" if ctx else key


def _check_keys(table: Any, accepted: tuple[str, ...] | list[str], ctx: str) -> dict[str, Any]:
    return validation.table(table, accepted, ctx)


_number = validation.number


def _pair(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ScenarioError(f"{where} must be a pair [a, b] of numbers, got {value!r}")
    return (_number(value[0], f"{where}[0]"), _number(value[1], f"{where}[1]"))


def _string(value: Any, where: str, choices: tuple[str, ...] | None = None) -> str:
    validation.string(value, where)
    return value if choices is None else validation.choice(value, where, choices)


def _reference(table: Any) -> Reference:
    ctx = "reference"
    if not isinstance(table, dict) or "type" not in table:
        raise ScenarioError(f"[reference] needs a 'type', one of {', '.join(REFERENCE_TYPES)}")
    kind = _string(table["type"], "reference.type", REFERENCE_TYPES)
    if kind == "circle":
        t = _check_keys(table, ("type", "center_m", "radius_m", "period_s", "clockwise"), ctx)
        cw = validation.boolean(t.get("clockwise", False), "reference.clockwise")
        return circle(center_m=_pair(t.get("center_m", [0.5, 0.3]), "reference.center_m"),
                      radius_m=_number(t.get("radius_m", 0.7), "reference.radius_m",
                                       low=0.0, low_open=True),
                      period_s=_number(t.get("period_s", 30.0), "reference.period_s",
                                       low=0.0, low_open=True),
                      clockwise=cw)
    if kind == "eight":
        t = _check_keys(table, ("type", "center_m", "amplitude_m", "period_s"), ctx)
        return eight(center_m=_pair(t.get("center_m", [0.5, 0.3]), "reference.center_m"),
                     amplitude_m=_pair(t.get("amplitude_m", [0.7, 0.7]),
                                       "reference.amplitude_m"),
                     period_s=_number(t.get("period_s", 30.0), "reference.period_s",
                                      low=0.0, low_open=True))
    if kind == "lissajous":
        t = _check_keys(table, ("type", "center_m", "amplitude_m", "angular_rate_rad_s",
                                "phase_rad"), ctx)
        for key in ("center_m", "amplitude_m", "angular_rate_rad_s"):
            if key not in t:
                raise ScenarioError(f"reference.{key} is missing (lissajous needs center_m, "
                                    "amplitude_m, angular_rate_rad_s; phase_rad optional)")
        return Lissajous(center_m=_pair(t["center_m"], "reference.center_m"),
                         amplitude_m=_pair(t["amplitude_m"], "reference.amplitude_m"),
                         angular_rate_rad_s=_pair(t["angular_rate_rad_s"],
                                                  "reference.angular_rate_rad_s"),
                         phase_rad=_pair(t.get("phase_rad", [0.0, 0.0]), "reference.phase_rad"))
    t = _check_keys(table, ("type", "times_s", "waypoints_m"), ctx)
    if "times_s" not in t or "waypoints_m" not in t:
        raise ScenarioError("reference.times_s and reference.waypoints_m are required for a "
                            "spline")
    times = t["times_s"]
    pts = t["waypoints_m"]
    if not isinstance(times, list) or not isinstance(pts, list):
        raise ScenarioError("reference.times_s must be a list of numbers and "
                            "reference.waypoints_m a list of [x, y] pairs")
    tt = [_number(v, f"reference.times_s[{i}]") for i, v in enumerate(times)]
    pp = [_pair(p, f"reference.waypoints_m[{i}]") for i, p in enumerate(pts)]
    return WaypointSpline(np.array(tt), np.array(pp).reshape(-1, 2) if pp else np.zeros((0, 2)))


def _open_loop(table: Any) -> tuple[VoltageSegment, ...] | dict[str, Any]:
    """The segments, or the excitation table (turned into a series once the control rate
    and the duration are known)."""
    t = _check_keys(table, ("segments", "excitation"), "open_loop")
    if ("segments" in t) == ("excitation" in t):
        raise ScenarioError("[open_loop] needs either segments or an [open_loop.excitation] "
                            "table, not both")
    if "excitation" in t:
        return t["excitation"]
    segs = t.get("segments")
    if not isinstance(segs, list) or not segs:
        raise ScenarioError("open_loop.segments must be a non-empty list of "
                            "{until_s = .., voltage_v = [right, left]}")
    out: list[VoltageSegment] = []
    last = 0.0
    for i, seg in enumerate(segs):
        ctx = f"open_loop.segments[{i}]"
        s = _check_keys(seg, ("until_s", "voltage_v"), ctx)
        if "until_s" not in s or "voltage_v" not in s:
            raise ScenarioError(f"{ctx} needs until_s and voltage_v")
        until = _number(s["until_s"], f"{ctx}.until_s", low=last, low_open=True)
        volts = _pair(s["voltage_v"], f"{ctx}.voltage_v")
        out.append(VoltageSegment(until, volts))
        last = until
    return tuple(out)


def _controller(table: Any) -> ControllerConfig:
    names = tuple(f.name for f in dataclasses.fields(ControllerConfig))
    t = _check_keys(table, names, "controller")
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in t.items()}
    try:
        return ControllerConfig(**values)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None


def _plant(table: Any) -> PlantConfig:
    t = _check_keys(table, ("type", "timestep_s", "integrator", "actuator"), "plant")
    return PlantConfig(
        type=_string(t.get("type", "mujoco"), "plant.type", PLANTS),
        timestep_s=_number(t.get("timestep_s", DEFAULT_TIMESTEP_S), "plant.timestep_s", low=0.0,
                           high=0.01, low_open=True),
        integrator=_string(t.get("integrator", DEFAULT_INTEGRATOR), "plant.integrator",
                           INTEGRATOR_NAMES),
        actuator=_string(t.get("actuator", "plugin"), "plant.actuator",
                         ACTUATOR_NAMES))


GOAL_RADIUS_HALF_TRACKS = 0.25
"""A user's robot's default ``controller.goal_radius_m`` in half-tracks (the paper's 5 cm at
W = 0.2 m), as its ``max_final_error_m`` is half a half-track (0.1 m): a small robot does not
stop 5 cm past a goal it must end 3 cm from."""


def _metrics(table: Any, *, robot_params: RobotParams | None = None) -> MetricsConfig:
    """The [metrics] table; ``robot_params``: a user's robot, whose default
    ``max_final_error_m`` is half its half-track (the paper's 0.1 m at W = 0.2 m)."""
    t = _check_keys(table, ("settling_time_s", "settle_band_m", "max_final_error_m",
                            "max_tracking_error_m"), "metrics")
    final = 0.1 if robot_params is None else 0.5 * robot_params.half_track_m
    return MetricsConfig(
        settling_time_s=_number(t.get("settling_time_s", 5.0), "metrics.settling_time_s",
                                low=0.0),
        settle_band_m=_number(t.get("settle_band_m", 0.01), "metrics.settle_band_m",
                              low=0.0, low_open=True),
        max_final_error_m=_number(t.get("max_final_error_m", final),
                                  "metrics.max_final_error_m", low=0.0, high=1e4,
                                  low_open=True),
        max_tracking_error_m=(None if "max_tracking_error_m" not in t else
                              _number(t["max_tracking_error_m"],
                                      "metrics.max_tracking_error_m", low=0.0, high=1e4,
                                      low_open=True)))


def _robot_params(robot: Any, table: Any) -> RobotParams:
    """A ``[robot]``'s parameters: its derived design model with ``[parameters]`` (a valid
    table, :func:`_params` read it) applied, the file's dry friction following the gearbox."""
    from ddwmr_twin.sim.robot_table import robot_overrides

    try:
        return robot_overrides(robot, robot.params, table)
    except ParameterError as exc:
        raise ScenarioError(f"parameters: {exc}") from None


def _params(table: Any, base: RobotParams) -> RobotParams:
    if not isinstance(table, dict):
        raise ScenarioError(f"[parameters] must be a table, got {table!r}")
    try:
        return base.with_overrides(table)
    except ParameterError as exc:
        raise ScenarioError(f"parameters: {exc}") from None


def _controller_model(table: Any, plant_params: RobotParams) -> dict[str, Any]:
    """The validated ``[controller_model]`` table (its parameters are checked by building
    them once)."""
    if not isinstance(table, dict):
        raise ScenarioError(f"[controller_model] must be a table, got {table!r}")
    t = dict(table)
    base = _string(t.pop("base", "plant"), "controller_model.base", CONTROLLER_MODEL_BASES)
    start = PAPER_PARAMS if base == "paper" else plant_params
    try:
        start.with_overrides(t)
    except ParameterError as exc:
        raise ScenarioError(f"controller_model: {exc}") from None
    return {"base": base, **t} if (t or base != "plant") else {}


def scenario_from_dict(data: dict[str, Any], *, name: str | None = None,
                       source: str | None = None) -> Scenario:
    """Validate a scenario table (as read from TOML) into a :class:`Scenario`."""
    accepted = list(_TOP_KEYS) + list(EXTENSIONS)
    _check_keys(data, accepted, "")
    nm = _string(data.get("name", name or "scenario"), "name")
    desc = _string(data.get("description", ""), "description")
    mode = _string(data.get("mode", "tracking"), "mode", MODES)
    duration = _number(data.get("duration_s", 30.0), "duration_s", low=0.0, high=1e6,
                       low_open=True)
    pose_t = _check_keys(data.get("initial_pose", {}), ("x_m", "y_m", "theta_rad"),
                         "initial_pose")
    pose = Pose(_number(pose_t.get("x_m", 0.0), "initial_pose.x_m", low=-1e4, high=1e4),
                _number(pose_t.get("y_m", 0.0), "initial_pose.y_m", low=-1e4, high=1e4),
                _number(pose_t.get("theta_rad", 0.0), "initial_pose.theta_rad",
                        low=-1e3, high=1e3))
    reference = None
    ref_spec: dict[str, Any] = {}
    profile: tuple[VoltageSegment, ...] | VoltageSeries = ()
    excitation: dict[str, Any] | None = None
    if mode == "tracking":
        if "reference" not in data:
            raise ScenarioError("a tracking scenario needs a [reference] table "
                                f"(type one of {', '.join(REFERENCE_TYPES)})")
        if "open_loop" in data:
            raise ScenarioError("[open_loop] is only for mode = \"open_loop\"")
        reference = _reference(data["reference"])
        ref_spec = dict(data["reference"])
    else:
        if "reference" in data:
            raise ScenarioError("[reference] is only for mode = \"tracking\"")
        if "open_loop" not in data:
            raise ScenarioError("an open_loop scenario needs [open_loop] segments")
        opened = _open_loop(data["open_loop"])
        if isinstance(opened, dict):
            excitation = opened
        else:
            profile = opened
    controller = _controller(data.get("controller", {}))
    plant = _plant(data.get("plant", {}))
    robot = None
    if "robot" in data:
        from ddwmr_twin.sim.robot_table import parse_robot

        robot = parse_robot(data["robot"],
                            base_dir=Path(source).parent if source is not None else None)
    params = _params(data.get("parameters", {}), PAPER_PARAMS if robot is None else robot.params)
    if robot is not None:
        params = _robot_params(robot, data.get("parameters", {}))
        if "goal_radius_m" not in (data.get("controller") or {}):   # at the robot's scale
            controller = dataclasses.replace(
                controller, goal_radius_m=GOAL_RADIUS_HALF_TRACKS * params.half_track_m)
    controller_model = _controller_model(data.get("controller_model", {}), params)
    metrics = _metrics(data.get("metrics", {}), robot_params=None if robot is None else params)
    period = controller.period_s
    ticks = duration / period
    if abs(ticks - round(ticks)) > 1e-6:
        raise ScenarioError(f"duration_s = {duration:g} must be a whole number of control "
                            f"periods ({period:g} s)")
    if excitation is not None:
        profile = excitation_series(parse_excitation(excitation), duration_s=duration,
                                    period_s=period)
        if profile.peak_v > params.supply_voltage_v:
            raise ScenarioError(
                f"open_loop.excitation.amplitude_v = {profile.peak_v:g} V exceeds the supply "
                f"voltage {params.supply_voltage_v:g} V")
    extra = {k: _extension(k, data[k]) for k in EXTENSIONS if k in data}
    return Scenario(name=nm, description=desc, mode=mode, duration_s=duration,
                    initial_pose=pose, reference=reference, reference_spec=ref_spec,
                    voltage_profile=profile, controller=controller, plant=plant,
                    params=params, controller_model=controller_model, metrics=metrics,
                    source=source, extra=extra, robot=robot)


def _extension(key: str, table: Any) -> Any:
    try:
        return EXTENSIONS[key](table)
    except ParameterError as exc:
        raise ScenarioError(f"{key}: {exc}") from None


def builtin_scenarios() -> dict[str, Path]:
    """Built-in scenario names and their files."""
    return {p.stem: p for p in sorted(scenario_dir().glob("*.toml"))}


def load_scenario(name_or_path: str | Path, *, robot: dict[str, Any] | None = None
                  ) -> Scenario:
    """A built-in scenario by name (``circle``, ``eight``, ``step``, …) or a TOML file;
    ``robot``: a ``[robot]`` table that replaces the file's (``--robot``; its ``model`` path
    relative to the working folder)."""
    builtins = builtin_scenarios()
    key = str(name_or_path)
    if key in builtins:
        path = builtins[key]
    else:
        path = Path(key)
        if path.suffix != ".toml" and not path.exists():
            raise ScenarioError(f"unknown scenario {key!r}; built-in: "
                                f"{', '.join(builtins)}, or a path to a .toml file")
        if not path.is_file():
            raise ScenarioError(f"scenario file {key!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot read scenario file {str(path)!r}: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file {path.name!r} is not valid TOML: {exc}") from None
    if robot is not None:
        table = dict(robot)
        table["model"] = str(Path(table["model"]).expanduser().resolve()) \
            if isinstance(table.get("model"), str) else table.get("model")
        data = {**data, "robot": table}
    try:
        return scenario_from_dict(data, name=path.stem, source=str(path))
    except ScenarioError as exc:
        raise ScenarioError(f"{path.name}: {exc}") from None
