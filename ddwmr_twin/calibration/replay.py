"""Replay a log against the twin: drive it with the logged voltages from the logged initial
pose, with the nominal and (optionally) the fitted parameters, and compare signal by signal.

The twin runs open loop (:class:`~ddwmr_twin.sim.voltage.VoltageSeries`, zero-order hold) at the
log's sample rate: the control period is the median sample interval and the MuJoCo timestep the
largest one not above the plant's default (2 ms) that divides it. The twin starts from the log's
first row (:func:`initial_motion`): at the logged pose (the origin without a pose), the wheels at
the logged speeds, the chassis at the velocity the logged pose shows at the first row when the pose
shows one that differs from rolling without slip by more than its noise
(:func:`logged_chassis_velocity`: the wheels then start slipping as logged), else rolling without
slip with them, the armature currents at the logged ones (without currents, at the quasi-steady
current (u⁻ − K_e i_G ω)/R_a with that run's parameters, u⁻ the voltage before the log: 0 V for a
log that starts at rest, the first voltage for one that starts moving; a drive with an input delay
acts on u⁻ until the first logged voltage arrives, :mod:`ddwmr_twin.sim.input_delay`). The
comparison interpolates the twin's true signals to the log's times; for each signal the RMS and the
largest |twin − log|, and for the wheel speeds also the RMS as a percentage of the log's peak
|speed|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin.calibration.logs import (
    REST_SPEED_RAD_S,
    check_supply,
    starts_at_rest,
    voltage_before,
)
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.names import DEFAULT_TIMESTEP_S
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.base import Motion, Pose, rolling_velocity
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import PlantConfig, Scenario
from ddwmr_twin.sim.voltage import VoltageSeries

__all__ = ["ReplayResult", "replay_scenario", "replay_log", "replay_json", "differences",
           "initial_motion", "logged_chassis_velocity", "REST_SPEED_RAD_S", "VELOCITY_FIXES",
           "SLIP_SIGNIFICANCE"]

_MAX_TIMESTEP_S = DEFAULT_TIMESTEP_S
VELOCITY_FIXES = 7
"""The chassis velocity at a log's first row is the slope of a quadratic fitted to the pose of
its first this many pose fixes (within 0.5 s): few, so that the motion's jerk does not bias it
(a slipping wheel's chassis jerks), and enough to leave the fit four degrees of freedom."""
SLIP_SIGNIFICANCE = 5.0
"""The logged chassis velocity is taken when it differs from rolling without slip by more
than this many of its standard errors in a component (else the log shows no slip beyond its
pose noise, and the chassis starts rolling with the wheels)."""


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """The log, the twin runs on its voltages, and their differences.

    Attributes:
        log: the log replayed.
        scenario: the open-loop scenario the twin ran (nominal parameters).
        runs: label (``"nominal"``, ``"fitted"``) → the twin's result.
        differences: label → signal → ``{"rms", "max"[, "rms_percent_of_peak"]}`` (SI).
        peak: signal → largest |value| in the log.
        starts_at_rest: whether the log's first wheel speeds are below
            :data:`REST_SPEED_RAD_S`.
        params_source: label → where its parameters came from.
    """

    log: RobotLog
    scenario: Scenario
    runs: dict[str, SimulationResult]
    differences: dict[str, dict[str, dict[str, float]]]
    peak: dict[str, float]
    starts_at_rest: bool
    params_source: dict[str, str]


def _timing(log: RobotLog) -> tuple[float, float, int]:
    """(control period, MuJoCo timestep, ticks) of the replay."""
    period = log.sample_interval_s
    steps = max(1, math.ceil(period / _MAX_TIMESTEP_S - 1e-9))
    ticks = max(1, round(log.duration_s / period))
    return period, period / steps, ticks


def logged_chassis_velocity(log: RobotLog) -> tuple[np.ndarray, np.ndarray] | None:
    """The chassis velocity the logged pose shows at the first row, in the chassis frame
    (forward [m/s], leftward [m/s], yaw rate [rad/s]), and its standard errors, both (3,);
    ``None`` without a pose or with too few fixes. A quadratic in time fitted by least
    squares to x, y and the unwrapped heading at the first :data:`VELOCITY_FIXES` pose fixes
    (rows whose pose changed), its slope at the first row; the standard errors from the pose
    noise σ of each component: the larger of its estimate over the whole log from the fixes'
    third differences (1.4826·median|Δ³|/√20: robust, and blind to the motion up to its
    jerk) and the fit's own residual scale (noise that is not white, which the differences
    understate)."""
    from ddwmr_twin.calibration.model import pose_fresh_rows

    if log.pose is None:
        return None
    t = log.time_s - log.time_s[0]
    fixes = np.flatnonzero(pose_fresh_rows(log))
    rows = fixes[:VELOCITY_FIXES]
    if fixes.size < VELOCITY_FIXES + 3 or t[rows[-1]] > 0.5:
        return None
    pose = np.column_stack([log.pose[:, 0], log.pose[:, 1], np.unwrap(log.pose[:, 2])])
    sigma = 1.4826 * np.median(np.abs(np.diff(pose[fixes], 3, axis=0)), axis=0) / math.sqrt(20)
    tau = t[rows]
    design = np.column_stack([np.ones_like(tau), tau, tau * tau])
    coef, *_ = np.linalg.lstsq(design, pose[rows], rcond=None)
    local = np.sqrt(np.sum((pose[rows] - design @ coef) ** 2, axis=0) / (rows.size - 3))
    se = np.maximum(sigma, local) * math.sqrt(np.linalg.inv(design.T @ design)[1, 1])
    c, s = math.cos(coef[0, 2]), math.sin(coef[0, 2])
    vx, vy, om = coef[1]
    body = np.array([c * vx + s * vy, -s * vx + c * vy, om])
    se_xy = math.hypot(se[0], se[1])            # either world component onto either axis
    return body, np.array([se_xy, se_xy, se[2]])


def initial_motion(log: RobotLog, params: RobotParams) -> Motion | None:
    """The moving start of a replay of ``log`` with ``params`` (module docstring); ``None``
    when every value is zero (the twin's ordinary start at rest)."""
    w = log.wheel_speed_rad_s[0]
    if log.current_a is not None:
        i = (float(log.current_a[0, 0]), float(log.current_a[0, 1]))
    else:                       # quasi-steady under the voltage before the log (0 at rest)
        u = voltage_before(log)
        i = tuple((float(u[k]) - d.ke_vs * d.gear_ratio * float(w[k])) / d.resistance_ohm
                  for k, d in enumerate((params.right, params.left)))
    motion = Motion(float(w[0]), float(w[1]), i[0], i[1])
    # a log that starts at rest starts the chassis at rest (its pose's velocity is noise)
    shown = None if starts_at_rest(log) else logged_chassis_velocity(log)
    if shown is not None:
        nu, om = rolling_velocity(motion, radius_m=(params.right.wheel_radius_m,
                                                    params.left.wheel_radius_m),
                                  half_track_m=params.half_track_m)
        body, se = shown
        slip = np.abs(body - np.array([nu, 0.0, om]))
        if np.any(slip > SLIP_SIGNIFICANCE * se):          # the log shows a slip
            motion = motion._replace(chassis_velocity=tuple(float(v) for v in body))
    if not any(motion[:4]) and (motion.chassis_velocity is None
                                or not any(motion.chassis_velocity)):
        return None
    return motion


def replay_scenario(log: RobotLog, params: RobotParams, *, plant: str = "mujoco",
                    robot: Any = None) -> Scenario:
    """The open-loop scenario that drives the twin with ``log``'s voltages from its first row
    (:func:`initial_motion`); ``robot``: a user's robot (its own MJCF file; ``None``: the
    paper's)."""
    from ddwmr_twin.controllers.config import ControllerConfig

    period, dt, ticks = _timing(log)
    t = log.time_s - log.time_s[0]
    series = VoltageSeries(t, log.voltage_v, description=f"voltages of {log.source or 'a log'}")
    pose = Pose(0.0, 0.0, 0.0)
    if log.pose is not None:
        pose = Pose(float(log.pose[0, 0]), float(log.pose[0, 1]), float(log.pose[0, 2]))
    return Scenario(name="replay", description=f"replay of {log.source or 'a log'}",
                    mode="open_loop", duration_s=ticks * period, initial_pose=pose,
                    initial_motion=initial_motion(log, params),
                    voltage_profile=series, controller=ControllerConfig(rate_hz=1.0 / period),
                    plant=PlantConfig(type=plant, timestep_s=dt), params=params, robot=robot)


def _signals_of(result: SimulationResult) -> dict[str, np.ndarray]:
    return {"wheel_speed_right_rad_s": result.wheel_speed_rad_s[:, 0],
            "wheel_speed_left_rad_s": result.wheel_speed_rad_s[:, 1],
            "current_right_a": result.current_a[:, 0], "current_left_a": result.current_a[:, 1],
            "x_m": result.x_m, "y_m": result.y_m, "theta_rad": result.theta_rad}


def _log_signals(log: RobotLog) -> dict[str, np.ndarray]:
    from ddwmr_twin.calibration.model import measured_signals

    return measured_signals(log)


def differences(log: RobotLog, result: SimulationResult) -> dict[str, dict[str, float]]:
    """Per signal of the log: RMS and max of |twin − log| at the log's times; for the wheel
    speeds also the RMS in percent of the log's peak; with a pose also ``position_m`` (the
    distance between the twin's and the logged position)."""
    t = log.time_s - log.time_s[0]
    twin = {k: np.interp(t, result.time_s, v) for k, v in _signals_of(result).items()}
    out: dict[str, dict[str, float]] = {}
    for name, m in _log_signals(log).items():
        d = twin[name] - m
        row = {"rms": float(np.sqrt(np.mean(d**2))), "max": float(np.max(np.abs(d)))}
        if name.startswith("wheel_speed"):
            peak = float(np.max(np.abs(m)))
            row["rms_percent_of_peak"] = 100.0 * row["rms"] / peak if peak > 0 else math.nan
        out[name] = row
    if log.pose is not None:
        dp = np.hypot(twin["x_m"] - log.pose[:, 0], twin["y_m"] - log.pose[:, 1])
        out["position_m"] = {"rms": float(np.sqrt(np.mean(dp**2))), "max": float(dp.max())}
    return out


def replay_log(log: RobotLog, *, nominal: RobotParams, fitted: RobotParams | None = None,
               plant: str = "mujoco", sources: dict[str, str] | None = None,
               robot: Any = None) -> ReplayResult:
    """Run the twin (of ``robot``, a user's robot; ``None``: the paper's) on ``log`` with
    the ``nominal`` and the ``fitted`` parameters.

    Raises:
        LogError: a logged voltage beyond a parameter set's supply.
        SimulationError: the twin diverged.
    """
    sets = {"nominal": nominal} if fitted is None else {"nominal": nominal, "fitted": fitted}
    scenarios: dict[str, Scenario] = {}
    for label, params in sets.items():
        check_supply(log, params.supply_voltage_v)
        scenarios[label] = replay_scenario(log, params, plant=plant, robot=robot)
    runs = _run_all(scenarios)
    scenario = scenarios["nominal"]
    diffs = {label: differences(log, r) for label, r in runs.items()}
    peak = {k: float(np.max(np.abs(v))) for k, v in _log_signals(log).items()}
    rest = bool(np.all(np.abs(log.wheel_speed_rad_s[0]) < REST_SPEED_RAD_S))
    src = {"nominal": "Table 2" if robot is None else f"derived from {robot.name}",
           **({"fitted": "fitted"} if fitted is not None else {})}
    src.update(sources or {})
    return ReplayResult(log=log, scenario=scenario, runs=runs, differences=diffs, peak=peak,
                        starts_at_rest=rest, params_source=src)


def _run_all(scenarios: dict[str, Scenario]) -> dict[str, SimulationResult]:
    """Each scenario's run; two or more on threads (they are independent, and the MuJoCo
    plant's stepping releases the GIL), the results and any error as if run in order."""
    if len(scenarios) < 2:
        return {label: run(sc) for label, sc in scenarios.items()}
    from concurrent.futures import ThreadPoolExecutor  # lazy: only with two runs

    if any(sc.plant.type == "mujoco" for sc in scenarios.values()):
        from ddwmr_twin.plants.mujoco.plugin.library import plugin_available

        plugin_available()             # build and load the plugin once, before the threads
    with ThreadPoolExecutor(max_workers=len(scenarios)) as pool:
        futures = {label: pool.submit(run, sc) for label, sc in scenarios.items()}
        return {label: f.result() for label, f in futures.items()}


def replay_json(result: ReplayResult) -> dict[str, Any]:
    """The replay's figures, JSON-ready."""
    log = result.log
    return {
        "log": {"path": log.source, "samples": log.n_samples, "duration_s": log.duration_s,
                "sample_interval_s": log.sample_interval_s,
                "starts_at_rest": result.starts_at_rest},
        "plant": result.scenario.plant.type,
        "physics_timestep_s": result.scenario.plant.timestep_s,
        "peak": result.peak,
        "runs": {label: {"parameters": result.params_source[label],
                         "differences": result.differences[label]}
                 for label in result.runs},
    }
