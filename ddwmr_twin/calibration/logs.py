"""Logs and the twin: a run as a log (what its sensors saw), and the checks a log must pass
before a fit or a replay.

A twin run becomes a log of the signals a real robot would record: the applied terminal
voltages, and the wheel speeds, currents and pose *as measured* (through the run's sensor
chain: encoders, current noise, pose fixes held between fixes; the true values with ideal
sensors).
"""

from __future__ import annotations

import numpy as np

from ddwmr_twin.errors import LogError
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.sim.result import SimulationResult

__all__ = ["log_from_result", "check_for_fit", "check_supply", "MIN_SAMPLES", "MIN_DURATION_S",
           "REST_SPEED_RAD_S", "starts_at_rest", "voltage_before"]

REST_SPEED_RAD_S = 0.05
"""A log starts at rest when both first wheel speeds are below this [rad/s]."""


def starts_at_rest(log: RobotLog) -> bool:
    """Whether both first wheel speeds are below :data:`REST_SPEED_RAD_S`."""
    return bool(np.all(np.abs(log.wheel_speed_rad_s[0]) < REST_SPEED_RAD_S))


def voltage_before(log: RobotLog) -> np.ndarray:
    """The voltages the motors saw before the log's first sample, (2,) [V]: 0 for a log that
    starts at rest, the first logged voltage for one that starts moving (it was running
    under it). The fit and the replay both start from it (the quasi-steady current, and the
    voltage a delayed drive still acts on)."""
    return np.zeros(2) if starts_at_rest(log) else np.array(log.voltage_v[0], float)

MIN_SAMPLES = 100
"""Fewest samples a fit accepts."""
MIN_DURATION_S = 1.0
"""Shortest log a fit accepts [s] (about twenty mechanical time constants of Table 2's
robot; the excitation scenario lasts 20 s)."""


def log_from_result(result: SimulationResult) -> RobotLog:
    """The log a robot running ``result`` would have recorded (see the module docstring)."""
    meas = result.info.get("measured") if isinstance(result.info, dict) else None
    if meas is not None:
        speeds, currents = meas["wheel_speed_rad_s"], meas["current_a"]
        pose = np.column_stack([meas["x_m"], meas["y_m"], meas["theta_rad"]])
    else:
        speeds, currents = result.wheel_speed_rad_s, result.current_a
        pose = np.column_stack([result.x_m, result.y_m, result.theta_rad])
    return RobotLog(time_s=result.time_s, voltage_v=result.voltage_v,
                    wheel_speed_rad_s=speeds, current_a=currents, pose=pose,
                    source=f"twin run of {result.scenario} ({result.plant})")


def _where(log: RobotLog) -> str:
    return f"log {log.source!r}: " if log.source else "log: "


def check_supply(log: RobotLog, supply_v: float) -> None:
    """LogError if a logged voltage exceeds the supply (naming the column, row and value)."""
    u = log.voltage_v
    over = np.abs(u) > supply_v * (1.0 + 1e-9)
    if over.any():
        k, side = np.argwhere(over)[0]
        col = ("voltage_right_v", "voltage_left_v")[side]
        raise LogError(f"{_where(log)}{col} = {u[k, side]:g} V at row {k + 1} is beyond the "
                       f"supply of ±{supply_v:g} V; give the robot's supply with --fix "
                       "supply_voltage_v=VOLTS (or in --params)")


def _constant(u: np.ndarray) -> bool:
    return bool(np.ptp(u) <= 1e-9 * max(1.0, float(np.abs(u).max())))


def idle_sides(logs: tuple[RobotLog, ...] | list[RobotLog]) -> dict[str, str]:
    """The sides whose voltage never changes in any run → why their motor cannot be fitted
    (its parameters are held at their start)."""
    out = {}
    for k, side in enumerate(("right", "left")):
        if all(_constant(log.voltage_v[:, k]) for log in logs):
            u = logs[0].voltage_v[0, k]
            turns = any(np.ptp(log.wheel_speed_rad_s[:, k]) > 0.0 for log in logs)
            out[side] = (f"the {side} side is not driven (constant {u:g} V): its motor cannot be "
                         "fitted; held at its start" + ("; its wheel turns" if turns else ""))
    return out


def check_runs(logs: tuple[RobotLog, ...] | list[RobotLog]) -> None:
    """LogError unless the runs can be fitted together: the same signals and sample rate
    (the runs named)."""
    first = logs[0]
    cols = list(first.columns())
    for log in logs[1:]:
        other = list(log.columns())
        if other != cols:
            extra = sorted(set(other) ^ set(cols))
            raise LogError(f"runs {first.source or 'run 1'!r} and {log.source or 'a run'!r} have "
                           f"different columns ({', '.join(extra)}): the runs of one fit "
                           "must log the same signals")
        h0, h1 = first.sample_interval_s, log.sample_interval_s
        if abs(h1 - h0) > 1e-3 * h0:
            raise LogError(f"runs {first.source or 'run 1'!r} and {log.source or 'a run'!r} have "
                           f"different sample rates ({1 / h0:.4g} Hz and {1 / h1:.4g} Hz): the "
                           "runs of one fit must be sampled alike")


def check_for_fit(log: RobotLog, *, supply_v: float) -> None:
    """LogError unless ``log`` can be fitted: long enough, voltages within the supply, at
    least one side driven with a varying voltage, and a wheel turning. (A side that is not
    driven has its motor held: :func:`idle_sides`.)"""
    where = _where(log)
    if log.n_samples < MIN_SAMPLES or log.duration_s < MIN_DURATION_S:
        raise LogError(f"{where}too short: {log.n_samples} samples over {log.duration_s:g} s; "
                       f"a fit needs at least {MIN_SAMPLES} samples and {MIN_DURATION_S:g} s "
                       "(the excitation scenario logs 20 s)")
    check_supply(log, supply_v)
    if all(_constant(log.voltage_v[:, k]) for k in range(2)):
        u = log.voltage_v[0]
        raise LogError(f"{where}constant voltage on both sides ({u[0]:g} V, {u[1]:g} V "
                       "throughout): resistance and back-EMF cannot be told apart; drive the "
                       "robot with a varying voltage (the excitation scenario)")
    w = log.wheel_speed_rad_s
    if np.ptp(w[:, 0]) == 0.0 and np.ptp(w[:, 1]) == 0.0:
        raise LogError(f"{where}the wheel speeds never change ({w[0, 0]:g}, {w[0, 1]:g} rad/s "
                       "throughout): no encoder reading, or blocked wheels")
