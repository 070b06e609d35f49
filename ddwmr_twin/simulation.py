"""One simulation loop for both plants: scenario → (controller → actuator → plant) → result.

The controller runs at ``scenario.controller.rate_hz``; between updates the plant integrates
under the held voltages (the MuJoCo plant at its physics timestep, with the DC-motor layer
updating the currents every step).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ddwmr_twin.analytic_plant import AnalyticPlant
from ddwmr_twin.controller import CascadedController
from ddwmr_twin.errors import ScenarioError, SimulationError
from ddwmr_twin.params import PAPER_PARAMS, RobotParams
from ddwmr_twin.plant import Plant
from ddwmr_twin.references import heading_of
from ddwmr_twin.result import SimulationResult
from ddwmr_twin.scenario import PLANTS, Scenario

__all__ = ["make_plant", "run", "reference_series", "RUNAWAY_WHEEL_SPEED_RAD_S"]

RUNAWAY_WHEEL_SPEED_RAD_S = 500.0
"""Wheel speed above which a run is declared diverged [rad/s] (≈ 34 m/s at r = 0.0675 m,
far beyond what the supply voltage can reach)."""


def make_plant(scenario: Scenario, *, plant: str | None = None,
               params: RobotParams | None = None) -> Plant:
    """The plant of ``scenario`` (or ``plant`` by name), built for ``params``."""
    kind = plant or scenario.plant.type
    if kind not in PLANTS:
        raise ScenarioError(f"plant {kind!r} is unknown; accepted: {', '.join(PLANTS)}")
    p = params if params is not None else scenario.params
    if kind == "analytic":
        return AnalyticPlant(p)
    from ddwmr_twin.mujoco_plant import MujocoPlant

    cfg = scenario.plant
    return MujocoPlant(p, timestep_s=cfg.timestep_s, integrator=cfg.integrator,
                       actuator=cfg.actuator)


def reference_series(scenario: Scenario, t: np.ndarray,
                     theta0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X_ref, Y_ref [m] and θ_ref [rad] at times ``t``; θ_ref is unwrapped and shifted by a
    whole number of turns to lie within π of the robot's initial heading ``theta0``."""
    if scenario.reference is None:
        nan = np.full(t.shape, np.nan)
        return nan, nan.copy(), nan.copy()
    x, y, dx, dy, _, _ = scenario.reference.evaluate(t)
    th = heading_of(dx, dy)
    th = th + 2.0 * math.pi * round((theta0 - th[0]) / (2.0 * math.pi))
    return np.asarray(x, float), np.asarray(y, float), th


def _profile_voltage(scenario: Scenario, t: float) -> tuple[float, float]:
    for seg in scenario.voltage_profile:
        if t < seg.until_s - 1e-12:
            return seg.voltage_v
    return (0.0, 0.0)


def run(scenario: Scenario, *, plant: str | None = None, params: RobotParams | None = None,
        nominal: RobotParams | None = None, duration_s: float | None = None) -> SimulationResult:
    """Simulate ``scenario`` and return its :class:`SimulationResult`.

    Args:
        scenario: what to simulate.
        plant: override the scenario's plant (``"mujoco"`` or ``"analytic"``).
        params: the plant's parameters (default: the scenario's); e.g. a Monte Carlo sample.
        nominal: the parameters the controller is designed for (default: the scenario's, so a
            sample in ``params`` leaves the controller nominal).
        duration_s: override the scenario's duration [s] (whole control periods).

    Raises:
        SimulationError: a non-finite or runaway state, with its time and name.
    """
    cfg = scenario.controller
    ts = cfg.period_s
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    n = round(duration / ts)
    if n < 1 or abs(n * ts - duration) > 1e-6 * ts * max(1, n):
        raise ScenarioError(f"duration_s = {duration:g} must be a positive whole number of "
                            f"control periods ({ts:g} s)")
    plant_obj = make_plant(scenario, plant=plant, params=params)
    ctrl_params = nominal if nominal is not None else scenario.params
    tracking = scenario.mode == "tracking"
    controller = None
    if tracking:
        controller = CascadedController(ctrl_params, scenario.reference, cfg)
        controller.reset()
    plant_obj.reset(scenario.initial_pose)
    rows: list[tuple[float, ...]] = []
    append = rows.append
    nan = math.nan
    limit = RUNAWAY_WHEEL_SPEED_RAD_S
    isfinite = math.isfinite
    u = (0.0, 0.0)
    t0 = time.perf_counter()
    for k in range(n + 1):
        t = k * ts
        r = plant_obj.read()
        bad = _bad_state(r, limit, isfinite)
        if bad is not None:
            raise SimulationError(
                f"simulation diverged at t = {t:.4f} s: {bad[0]} = {bad[1]!r}",
                time_s=t, state=bad[0])
        if k < n:
            if controller is not None:
                u_cmd = controller.update(t, r)
                nu_ref, om_ref = controller.nu_ref, controller.omega_ref
            else:
                u_cmd = _profile_voltage(scenario, t)
                nu_ref = om_ref = nan
            u = plant_obj.set_voltage(u_cmd[0], u_cmd[1])
        v, w = plant_obj.body_velocity()
        append((t, *r, v, w, nu_ref, om_ref, u[0], u[1]))
        if k < n:
            plant_obj.advance(ts)
    wall = time.perf_counter() - t0
    return _result(scenario, plant_obj, np.array(rows), wall, ctrl_params, params)


def _bad_state(r: Any, limit: float, isfinite: Any) -> tuple[str, float] | None:
    names = ("x_m", "y_m", "theta_rad", "wheel_speed_right_rad_s", "wheel_speed_left_rad_s",
             "current_right_a", "current_left_a")
    for name, value in zip(names, r, strict=True):
        if not isfinite(value):
            return name, value
    if abs(r[3]) > limit:
        return "wheel_speed_right_rad_s", r[3]
    if abs(r[4]) > limit:
        return "wheel_speed_left_rad_s", r[4]
    return None


def _result(scenario: Scenario, plant: Plant, a: np.ndarray, wall: float,
            nominal: RobotParams, params: RobotParams | None) -> SimulationResult:
    t = a[:, 0]
    p = params if params is not None else scenario.params
    x_ref, y_ref, th_ref = reference_series(scenario, t, scenario.initial_pose.theta_rad)
    ws = a[:, 4:6]
    ke = np.array([p.right.ke_vs * p.right.gear_ratio, p.left.ke_vs * p.left.gear_ratio])
    return SimulationResult(
        scenario=scenario.name, plant=plant.name, mode=scenario.mode, time_s=t,
        x_m=a[:, 1].copy(), y_m=a[:, 2].copy(), theta_rad=a[:, 3].copy(),
        x_ref_m=x_ref, y_ref_m=y_ref, theta_ref_rad=th_ref,
        nu_m_s=a[:, 8].copy(), omega_rad_s=a[:, 9].copy(),
        nu_ref_m_s=a[:, 10].copy(), omega_ref_rad_s=a[:, 11].copy(),
        voltage_v=a[:, 12:14].copy(), current_a=a[:, 6:8].copy(),
        wheel_speed_rad_s=ws.copy(), back_emf_v=ws * ke,
        physics_timestep_s=float(getattr(plant, "timestep_s", math.nan)),
        control_rate_hz=scenario.controller.rate_hz, wall_time_s=wall,
        info={"params": p, "nominal": nominal if nominal is not None else PAPER_PARAMS})
