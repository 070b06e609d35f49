"""Dry friction on the motor shafts and the drive's input delay, in every plant: the robot
stays still below break-away and slides at the speed the torque balance gives above it, the
analytic plant's exact stick-slip agrees with an independent solve_ivp model, the MuJoCo
twin with it, and a delayed voltage acts late by the delay."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from independent_robot import Extras, multisine, simulate

import ddwmr_twin as dt
from ddwmr_twin.calibration.replay import replay_scenario
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.studies.journal import scenario_fingerprint

TAU = 0.05
"""Dry friction on each motor shaft [N·m] (8 % of the torque of 1 V on Table 2's motor)."""


def with_friction(tau_r: float = TAU, tau_l: float = TAU, delay: float = 0.0):
    p = PAPER_PARAMS
    return dataclasses.replace(p, right=dataclasses.replace(p.right, coulomb_friction_nm=tau_r),
                               left=dataclasses.replace(p.left, coulomb_friction_nm=tau_l),
                               input_delay_s=delay)


def breakaway_v(p) -> float:
    """The voltage whose steady current makes the motor torque equal the friction."""
    d = p.right
    return d.resistance_ohm * d.coulomb_friction_nm / d.torque_constant_nm_per_a


def sliding_wheel_speed(p, u: float) -> float:
    """Steady wheel speed under u [V] with dry friction: K_t (u − K_e ω_m)/R − B_m ω_m = τ_c."""
    d = p.right
    wm = (d.torque_constant_nm_per_a * u / d.resistance_ohm - d.coulomb_friction_nm) / (
        d.torque_constant_nm_per_a * d.ke_vs / d.resistance_ohm + d.viscous_friction_nms)
    return wm / d.gear_ratio


def step_run(p, u: float, plant: str, duration_s: float = 2.0):
    t = np.arange(round(duration_s * 500) + 1) / 500.0
    volts = np.full((t.size, 2), u)
    log = RobotLog(time_s=t, voltage_v=volts, wheel_speed_rad_s=np.zeros_like(volts))
    return dt.run(replay_scenario(log, p, plant=plant))


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_still_below_breakaway_and_sliding_above(plant):
    p = with_friction()
    u0 = breakaway_v(p)                                   # 0.059 V
    below = step_run(p, 0.7 * u0, plant)
    # analytic: exactly still; MuJoCo's frictionloss is a soft constraint with the time
    # constant 2·timestep (model.build_spec; the stiffest MuJoCo allows), so the wheel creeps
    # at a speed proportional to the step: measured 7.44e-6 rad/s per 0.25 ms (1.49e-5 at
    # 0.5 ms, 2.98e-5 at 1 ms, 5.95e-5 at the default 2 ms) once the chassis has settled on
    # its contacts; the bound is 2e-5 rad/s per 0.25 ms of step
    settled = below.time_s >= (0.0 if plant == "analytic" else 0.2)
    step = below.physics_timestep_s
    assert np.max(np.abs(below.wheel_speed_rad_s[settled])) <= (
        0.0 if plant == "analytic" else 2e-5 * step / 2.5e-4)
    if plant == "mujoco":        # a wheel held by dry friction rolls: no fine stepping
        assert below.info["fine_periods"] == 0
    u = 0.5
    above = step_run(p, u, plant)
    expect = sliding_wheel_speed(p, u)                    # 0.3415 rad/s
    # analytic: the torque balance, rounding only (measured 1.1e-16; 1e-12 for another
    # platform's libm); MuJoCo: measured 3.1e-11 at RK4, 2 ms (its contacts' creep)
    tol = 1e-12 if plant == "analytic" else 9e-11
    assert above.wheel_speed_rad_s[-1, 0] == pytest.approx(expect, rel=tol)


def test_analytic_plant_agrees_with_an_independent_stick_slip_model():
    """solve_ivp with events (tests/independent_robot.py) against the analytic plant's exact
    piecewise exponential: two methods, one answer (measured 2.9e-14 rad/s and 2.2e-15 rad
    over a 6 s multisine with 69 stuck samples; 1e-12: the figure is the truncation error of
    solve_ivp's adaptive steps at rtol 1e-10, which scipy's step control and libm can move)."""
    p = with_friction(0.04, 0.05, delay=0.005)
    t, u = multisine(3.0, 500.0, amplitude_v=6.0, seed=1)
    ref = simulate(p, t, u, extras=Extras(pwm_levels=None, cpr=None))
    log = RobotLog(time_s=t, voltage_v=u, wheel_speed_rad_s=np.zeros_like(u))
    got = dt.run(replay_scenario(log, p, plant="analytic"))
    assert np.sum(ref.wheel_speed_rad_s == 0.0) > 10          # it does stick
    assert np.max(np.abs(got.wheel_speed_rad_s - ref.wheel_speed_rad_s)) < 1e-12
    assert np.max(np.abs(got.theta_rad - ref.pose[:, 2])) < 1e-12


def test_mujoco_twin_with_dry_friction_follows_the_analytic_plant():
    """Conformance: the twin's frictionloss against the oracle's exact stick-slip on a
    multisine (the twin's contacts make the difference; measured 0.66 % of the peak at RK4,
    2 ms)."""
    p = with_friction(0.04, 0.05)
    t, u = multisine(3.0, 500.0, amplitude_v=6.0, seed=2)
    log = RobotLog(time_s=t, voltage_v=u, wheel_speed_rad_s=np.zeros_like(u))
    a = dt.run(replay_scenario(log, p, plant="analytic"))
    m = dt.run(replay_scenario(log, p, plant="mujoco"))
    peak = np.max(np.abs(a.wheel_speed_rad_s))
    assert np.max(np.abs(m.wheel_speed_rad_s - a.wheel_speed_rad_s)) < 0.015 * peak


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_a_delayed_voltage_acts_late_by_the_delay(plant):
    delay = 0.0123                                        # 6 periods and 0.3 of one
    p = dataclasses.replace(PAPER_PARAMS, input_delay_s=delay)
    t = np.arange(201) / 500.0
    volts = np.where(t[:, None] >= 0.1, 1.0, 0.0) * np.ones((1, 2))
    log = RobotLog(time_s=t, voltage_v=volts, wheel_speed_rad_s=np.zeros_like(volts))
    r = dt.run(replay_scenario(log, p, plant=plant))
    assert np.array_equal(r.voltage_v, volts)             # the log records the commands
    # 0.02 A: above the MuJoCo twin's settling current, a fifth of the step's first sample
    on = r.time_s[np.argmax(r.current_a[:, 0] > 0.02)]
    # the current rises from t = 0.1 + delay; the first sample after it
    assert on == pytest.approx(math.ceil((0.1 + delay) * 500) / 500.0, abs=1e-9)


def test_zero_friction_and_delay_change_nothing():
    """The defaults leave every run as before: same numbers, same study fingerprint."""
    sc = dt.load_scenario("step")
    a = dt.run(sc, plant="analytic", duration_s=1.0)
    p = dataclasses.replace(sc.params, input_delay_s=0.0)
    b = dt.run(sc, plant="analytic", params=p, duration_s=1.0)
    assert np.array_equal(a.wheel_speed_rad_s, b.wheel_speed_rad_s)
    fp = scenario_fingerprint(sc)
    assert fp == scenario_fingerprint(dataclasses.replace(sc, params=p))
    changed = dataclasses.replace(sc, params=with_friction())
    assert scenario_fingerprint(changed) != fp
