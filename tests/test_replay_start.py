"""Replay's first state: with a logged pose, the twin's chassis starts at the velocity the
pose shows and its wheels at the logged speeds, so a wheel that was slipping at the log's
first row slips by the logged amount from the start (not an artificial kick from a chassis
forced to roll with the wheels); a log whose pose shows no slip beyond its noise starts
rolling without slip as before."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ddwmr_twin.calibration.logs import log_from_result
from ddwmr_twin.calibration.replay import (
    initial_motion,
    logged_chassis_velocity,
    replay_log,
    replay_scenario,
)
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.params import PAPER_PARAMS, ContactParams
from ddwmr_twin.plants.base import Pose, rolling_velocity
from ddwmr_twin.sim.loop import run

# Table 2's robot on a slippery floor (μ = 0.1: it launches at most at μ·g ≈ 1 m/s²), 6 V on
# the right and 3 V on the left from rest: the right wheel spins up faster than the chassis
# can follow and slides (14 mm/s at its contact at the cut, the left 0.6 mm/s)
SLIPPERY = dataclasses.replace(PAPER_PARAMS, contact=ContactParams(wheel_friction=0.1))
H = 0.002
CUT = 200


def _cut(log: RobotLog, a: int) -> RobotLog:
    return RobotLog(time_s=log.time_s[a:a + 150], voltage_v=log.voltage_v[a:a + 150],
                    wheel_speed_rad_s=log.wheel_speed_rad_s[a:a + 150],
                    current_a=log.current_a[a:a + 150], pose=log.pose[a:a + 150])


@pytest.fixture(scope="module")
def slipping():
    """A 1 s twin run of the slippery robot (ideal sensors) and its log."""
    n = 500
    u = np.zeros((n, 2))
    u[:, 0], u[:, 1] = 6.0, 3.0
    src = RobotLog(time_s=np.arange(n) * H, voltage_v=u, wheel_speed_rad_s=np.zeros((n, 2)),
                   pose=np.zeros((n, 3)))
    result = run(replay_scenario(src, SLIPPERY, plant="mujoco"))
    return result, log_from_result(result)


def _rolling(motion, params) -> tuple[float, float]:
    return rolling_velocity(motion, radius_m=(params.right.wheel_radius_m,
                                              params.left.wheel_radius_m),
                            half_track_m=params.half_track_m)


def test_a_slipping_start_takes_the_logged_chassis_velocity_and_slip(slipping):
    """Cut in the middle of the slide: the replay's chassis starts at the pose's velocity
    (the log's central difference at the cut: ν 0.17297 m/s, ω 0.09189 rad/s; estimated
    from the first seven fixes after it: 0.17327 m/s (0.17 %), 0.09398 rad/s (2.3 %);
    tolerances 0.5 %, 7 %), not at the wheels' rolling speed (0.1805 m/s, 4.3 % more); the
    twin's contact slip after set_motion is the one that velocity and the logged wheel speeds
    make (to rounding); and the replay follows the log better than a rolling start: largest
    position error 0.12 mm against 1.38 mm, left wheel-speed RMS 0.0039 against 0.0193 rad/s
    (bounds: a quarter and a half of the rolling start's)."""
    from ddwmr_twin.plants.mujoco.plant import MujocoPlant

    _, log = slipping
    part = _cut(log, CUT)
    p = log.pose
    dx, dy, dth = (p[CUT + 1] - p[CUT - 1]) / (2.0 * H)
    th = p[CUT, 2]
    nu_true = math.cos(th) * dx + math.sin(th) * dy
    motion = initial_motion(part, SLIPPERY)
    assert motion is not None and motion.chassis_velocity is not None
    nu, lat, om = motion.chassis_velocity
    assert nu == pytest.approx(nu_true, rel=0.005)
    assert om == pytest.approx(dth, rel=0.07)
    nu_roll, _ = _rolling(motion, SLIPPERY)
    assert abs(nu_roll - nu_true) > 0.03 * nu_true           # a rolling start is off

    plant = MujocoPlant(SLIPPERY)
    plant.reset(Pose(*(float(v) for v in part.pose[0])))
    plant.set_motion(motion)
    assert plant.body_velocity() == pytest.approx((nu, om), rel=1e-12)
    w_half = SLIPPERY.half_track_m
    expect = (math.hypot(nu + om * w_half - SLIPPERY.right.wheel_radius_m
                         * motion.wheel_speed_right_rad_s, lat),
              math.hypot(nu - om * w_half - SLIPPERY.left.wheel_radius_m
                         * motion.wheel_speed_left_rad_s, lat))
    assert plant.wheel_slip() == pytest.approx(expect, rel=1e-9, abs=1e-12)
    assert expect[0] > 0.01                                   # the right wheel slides

    rep = replay_log(part, nominal=SLIPPERY, plant="mujoco")
    first = rep.runs["nominal"]
    assert (first.nu_m_s[0], first.omega_rad_s[0]) == pytest.approx((nu, om), rel=1e-9)
    rolled = replay_log(dataclasses.replace(part, pose=None), nominal=SLIPPERY,
                        plant="mujoco").runs["nominal"]
    t = part.time_s - part.time_s[0]
    x0, y0 = part.pose[0, 0], part.pose[0, 1]         # the pose-less replay starts at 0
    err_rolled = np.hypot(np.interp(t, rolled.time_s, rolled.x_m) + x0 - part.pose[:, 0],
                          np.interp(t, rolled.time_s, rolled.y_m) + y0 - part.pose[:, 1])
    assert rep.differences["nominal"]["position_m"]["max"] < 0.25 * err_rolled.max()
    w_left = np.interp(t, rolled.time_s, rolled.wheel_speed_rad_s[:, 1])
    rms_rolled = float(np.sqrt(np.mean((w_left - part.wheel_speed_rad_s[:, 1]) ** 2)))
    assert rep.differences["nominal"]["wheel_speed_left_rad_s"]["rms"] < 0.5 * rms_rolled


def test_a_pose_that_shows_no_slip_beyond_its_noise_starts_rolling(slipping):
    """The same cut with 1 mm of white noise on every pose fix (a motion-capture system's):
    the velocity's standard error (0.5 m/s over seven fixes 2 ms apart) dwarfs the slip, so
    the chassis starts rolling with the wheels, as without a pose; a log without a pose has
    no logged velocity."""
    _, log = slipping
    part = _cut(log, CUT)
    rng = np.random.default_rng(5)
    noisy = dataclasses.replace(part, pose=part.pose + rng.normal(0.0, 1e-3, part.pose.shape))
    shown = logged_chassis_velocity(noisy)
    assert shown is not None and shown[1][0] > 0.1           # measured 0.5 m/s
    motion = initial_motion(noisy, SLIPPERY)
    assert motion is not None and motion.chassis_velocity is None
    assert logged_chassis_velocity(dataclasses.replace(part, pose=None)) is None
