"""The physics step (issue 23): the motor's step is exact for its held speed and second order,
a tick reads the state at the tick, the robot starts at rest on its contacts, a period with a
wheel sliding is stepped finely, and the default meets the accuracy budget.

Runs are short (a few seconds simulated) to keep this fast; the full table is
``benchmarks/timestep.py``.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import quad

from ddwmr_twin.model.names import DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.plants.base import Pose
from ddwmr_twin.plants.mujoco.actuators import MotorStep
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.plants.mujoco.rest import rest_offsets
from ddwmr_twin.plants.mujoco.stepping import FINE_TIMESTEP_S, SLIDE_SPEED_M_S, fine_plan
from ddwmr_twin.sim import loop
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict

DRIVE = PAPER_PARAMS.right

REVERSAL = {   # full-scale voltage reversals at 1.25 m/s: the wheels slide
    "name": "reversal", "mode": "open_loop", "duration_s": 2.0,
    "open_loop": {"segments": [{"until_s": 1.0, "voltage_v": [24.0, 24.0]},
                               {"until_s": 1.5, "voltage_v": [-24.0, 24.0]},
                               {"until_s": 2.0, "voltage_v": [-24.0, -24.0]}]},
}


def _at(sc, **plant):
    return sc.with_changes(plant=dataclasses.replace(sc.plant, **plant))


# ------------------------------------------------------------------------- the motor's step

@pytest.mark.parametrize("u, i0, w", [(12.0, 0.0, 5.0), (-24.0, 3.0, 20.0), (6.0, -8.0, -10.0)])
def test_motor_step_is_the_exact_solution_for_the_held_speed(u, i0, w):
    """Under a held motor speed w the step's end current is the exponential's value and the
    torque the one of the step's mean current: the integral of i(t) over the step, by
    quadrature (an oracle independent of the closed form)."""
    h = 2e-3
    st = MotorStep(DRIVE, current_limit_a=math.inf, supply_voltage_v=24.0, timestep_s=h)
    r, lh, ke = DRIVE.resistance_ohm, DRIVE.inductance_h, DRIVE.ke_vs

    def i(t):
        ss = (u - ke * w) / r
        return ss + (i0 - ss) * math.exp(-t * r / lh)

    end, tau = st.step(i0, u, w)
    mean = quad(i, 0.0, h, epsabs=1e-13)[0] / h
    eta_ratio = DRIVE.gear_efficiency * DRIVE.gear_ratio
    # rounding and the quadrature's epsabs of 1e-13 only (measured: end 0, torque 1.1e-14)
    assert end == pytest.approx(i(h), rel=1e-12, abs=1e-12)
    assert tau == pytest.approx(eta_ratio * (DRIVE.torque_constant_nm_per_a * mean
                                             - DRIVE.viscous_friction_nms * w), rel=1e-12)


@pytest.mark.parametrize("u, i0", [(24.0, 0.0), (24.0, 2.0), (-24.0, -1.0), (24.0, 1.5)])
def test_current_limit_holds_the_current_at_the_limit_exactly(u, i0):
    """An ideal current-limiting driver: the current follows its exponential until it reaches
    the limit and stays there; the torque is that path's mean current (quadrature of the
    clamped path)."""
    h, lim, w = 2e-3, 1.5, 0.0
    st = MotorStep(DRIVE, current_limit_a=lim, supply_voltage_v=24.0, timestep_s=h)
    r, lh = DRIVE.resistance_ohm, DRIVE.inductance_h
    ss = u / r

    def i(t):
        return max(-lim, min(lim, ss + (min(lim, max(-lim, i0)) - ss) * math.exp(-t * r / lh)))

    end, tau = st.step(i0, u, w)
    mean = quad(i, 0.0, h, epsabs=1e-13, limit=200)[0] / h
    assert abs(end) == lim                       # reached within the step (|ss| = 32 A)
    # the quadrature of a path with a kink (measured worst 9.9e-10: the limit's corner)
    assert tau == pytest.approx(DRIVE.gear_efficiency * DRIVE.gear_ratio
                                * DRIVE.torque_constant_nm_per_a * mean, rel=1e-9)
    if abs(i0) < lim:
        assert abs(mean) < lim                   # the mean counts the way up to the limit


def _profile_errors(dt: float, ref) -> float:
    """Largest wheel-speed error [rad/s] of a smooth open-loop drive (sines, no slip) at
    ``dt`` against ``ref``."""
    return float(np.max(np.abs(_sines(dt).wheel_speed_rad_s - ref.wheel_speed_rad_s)))


def _sines(dt: float, integrator: str = "rk4"):
    t = np.arange(1501) * 2e-3
    volts = np.column_stack([6.0 * np.sin(4.0 * t), 6.0 * np.sin(4.0 * t + 1.0)])
    sc = scenario_from_dict({"name": "sines", "mode": "open_loop", "duration_s": 3.0,
                             "open_loop": {"segments": [{"until_s": 3.0,
                                                          "voltage_v": [0.0, 0.0]}]}})
    from ddwmr_twin.sim.voltage import VoltageSeries

    sc = sc.with_changes(voltage_profile=VoltageSeries(t, volts, description="sines"))
    return loop.run(_at(sc, timestep_s=dt, integrator=integrator))


def test_the_motor_and_rk4_converge_at_second_order():
    """Halving the step divides the wheel-speed error by about 4 (second order; the previous
    design, the torque from the end-of-step current at the start speed, halved it: first
    order). Measured on these sines against 0.05 ms: 2 ms / 1 ms errors in the ratio 4.03;
    the error at 2 ms 0.105 % of the peak."""
    ref = _sines(5e-5)
    e2, e1 = _profile_errors(2e-3, ref), _profile_errors(1e-3, ref)
    assert e2 / e1 > 3.0
    assert e2 < 0.003 * float(np.max(np.abs(ref.wheel_speed_rad_s)))   # the budget's 0.3 %


# --------------------------------------------------------------------- the reading's time

@pytest.mark.parametrize("integrator", ["rk4", "implicitfast"])
def test_a_tick_reads_the_state_at_the_tick(integrator):
    """After a period the pose and wheel speeds read are MuJoCo's state at that instant (qpos,
    qvel; the sensors of the new state), not the state one physics step earlier."""
    plant = MujocoPlant(PAPER_PARAMS, integrator=integrator, timestep_s=1e-3)
    plant.reset(Pose(0.0, 0.0, 0.3))
    plant.set_voltage(12.0, 6.0)
    for _ in range(50):
        plant.advance(2e-3)
    r = plant.read()
    q, v, h = plant.data.qpos, plant.data.qvel, plant.handles
    assert (r.x_m, r.y_m) == (q[h.free_qpos], q[h.free_qpos + 1])
    assert (r.wheel_speed_right_rad_s, r.wheel_speed_left_rad_s) == (v[h.wheel_dof[0]],
                                                                     v[h.wheel_dof[1]])
    d = mujoco.MjData(plant.model)              # a forward pass of the same state: same sensors
    mujoco.mj_setState(plant.model, d, _state(plant), mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(plant.model, d)
    np.testing.assert_array_equal(d.sensordata, plant.data.sensordata)


def _state(plant):
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s = np.empty(mujoco.mj_stateSize(plant.model, spec))
    mujoco.mj_getState(plant.model, plant.data, s, spec)
    return s


def test_the_c_period_equals_the_python_stepping_bit_for_bit(monkeypatch):
    """The plugin's one C call per period (ddwmr_period) and the same steps called from Python
    (stepping.period_stepper) give the same bits, sliding periods included."""
    sc = scenario_from_dict(REVERSAL)
    fast = loop.run(sc)
    real = MujocoPlant.__init__

    def python_steps(self, *a, **k):
        real(self, *a, **k)
        self._period = None

    monkeypatch.setattr(MujocoPlant, "__init__", python_steps)
    slow = loop.run(sc)
    for name in ("x_m", "y_m", "theta_rad", "wheel_speed_rad_s", "current_a", "wheel_slip_m_s"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    assert fast.info["fine_periods"] == slow.info["fine_periods"] > 0


# --------------------------------------------------------------------------- at rest

def test_reset_puts_the_robot_at_rest_on_its_contacts():
    """The chassis starts at the height and pitch where the contacts carry the weight: the
    accelerations of the first forward pass vanish (placed just touching, the chassis would
    fall at g), the contact normal forces sum to m·g, the caster carries m_B g d / c
    (measured: 29.42952 N for 29.43, −1.6e-5 relative)."""
    plant = MujocoPlant(PAPER_PARAMS)
    plant.reset(Pose(0.3, -0.2, 1.0))
    d = plant.data
    # measured 0 (exactly, here) and 4.5e-13 relative: rounding only; 1e-9 g and 1e-11
    # leave room for another compiler's rounding in MuJoCo's contact solve
    assert np.max(np.abs(d.qacc)) < 1e-9 * 9.81
    tr = plant.capture()
    p = PAPER_PARAMS
    weight = 9.81 * p.total_mass_kg
    assert np.sum(tr[5]) == pytest.approx(weight, rel=1e-11)
    caster = 9.81 * p.chassis_mass_kg * p.com_offset_m / p.caster_distance_m
    assert tr[5][2] == pytest.approx(caster, rel=4.9e-5)   # the caster's lever arm: 0.25 m
    r = plant.read()
    assert (r.x_m, r.y_m) == (0.3, -0.2) and r.theta_rad == pytest.approx(1.0, abs=1e-12)
    assert d.qpos[plant.handles.free_qpos + 2] < 0.5 * (p.right.wheel_radius_m
                                                        + p.left.wheel_radius_m)


def test_a_robot_that_cannot_stand_keeps_the_touching_placement():
    """With the centre of mass on the axle and one caster there is no tilt-free rest: the
    solver gives up and the robot is placed just touching (then it tips, as before)."""
    p = dataclasses.replace(PAPER_PARAMS, com_offset_m=0.0)
    plant = MujocoPlant(p)
    z, tilt = rest_offsets(plant.model, plant.handles, p.right.wheel_radius_m)
    assert z == p.right.wheel_radius_m and tilt == (1.0, 0.0, 0.0, 0.0)


# ------------------------------------------------------------------------- sliding

def test_fine_plan_divides_the_period():
    assert fine_plan(2e-3, 2e-3) == (8, 2.5e-4)
    assert fine_plan(0.025, 2e-3) == (100, 0.025 / 100)
    assert fine_plan(2e-3, 1e-4) == (20, 1e-4)          # already finer: kept


def test_a_sliding_wheel_is_stepped_finely_and_rolling_is_not():
    """Full-scale reversals make the wheels slide (slip up to metres per second): those
    periods are stepped at 0.25 ms; a rolling run (the circle's start) never is."""
    res = loop.run(scenario_from_dict(REVERSAL))
    fine = res.info["fine_periods"]
    sliding = int(np.sum(np.nanmax(res.wheel_slip_m_s[:-1], axis=1) > SLIDE_SPEED_M_S))
    assert fine == sliding > 50
    assert np.nanmax(res.wheel_slip_m_s) > 1.0
    rolling = loop.run(load_scenario("circle").with_changes(duration_s=2.0))
    assert rolling.info["fine_periods"] == 0
    assert np.nanmax(rolling.wheel_slip_m_s) < SLIDE_SPEED_M_S
    assert FINE_TIMESTEP_S < DEFAULT_TIMESTEP_S


def test_the_python_layer_slides_alike():
    sc = scenario_from_dict(REVERSAL)
    a, b = loop.run(sc), loop.run(_at(sc, actuator="python"))
    for name in ("x_m", "y_m", "wheel_speed_rad_s", "current_a"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


# ---------------------------------------------------------------------------- the budget

def test_the_default_circle_start_is_inside_the_accuracy_budget():
    """The circle's first 3 s (its launch from rest off the path, where every error of the
    step arises) at the default against a converged run (RK4, 0.05 ms): position RMS within
    0.05 mm and the largest wheel-speed error within 0.3 % of the peak, the budget; and
    within 3 times the measured 0.000491 mm and 0.00916 % (the previous design at 0.25 ms,
    on the whole circle against 0.025 ms: 0.019 mm, 0.17 %)."""
    assert (DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S) == ("rk4", 2e-3)
    sc = load_scenario("circle").with_changes(duration_s=3.0)
    got, ref = loop.run(sc), loop.run(_at(sc, timestep_s=5e-5))
    dp = np.hypot(got.x_m - ref.x_m, got.y_m - ref.y_m)
    dw = np.max(np.abs(got.wheel_speed_rad_s - ref.wheel_speed_rad_s))
    rms, peak = float(np.sqrt(np.mean(dp * dp))), float(np.max(np.abs(ref.wheel_speed_rad_s)))
    assert rms <= 0.05e-3 and dw <= 0.003 * peak
    assert rms <= 1.45e-6 and dw <= 2.7e-4 * peak


@pytest.mark.parametrize("delay_s", [0.0005, 0.001, 0.0015])
def test_an_input_delay_below_the_step_is_not_rounded_to_it(delay_s):
    """A 1 V step at t = 0.1 s with an input delay that is a fraction of the default 2 ms
    step (and of the 500 Hz period): the period is split at the delay and each part stepped
    at its own step, so the current at the first sample after the step is the RL rise over
    the 2 ms − delay the voltage has acted, i_ss (1 − e^{−(T − d)/τ_e}) (the back-EMF after
    2 ms of current is zero: the wheel has not moved at the sample before) and the motor
    layer's current update is exact: measured 8e-15 relative at 0.5, 1, 1.5 ms. Rounding the
    delay to the step (0 or 2 ms) would be off by ≥ 30 %."""
    from ddwmr_twin import run
    from ddwmr_twin.calibration.replay import replay_scenario
    from ddwmr_twin.io.robot_log import RobotLog

    t = np.arange(101) / 500.0
    volts = np.where(t[:, None] >= 0.1, 1.0, 0.0) * np.ones((1, 2))
    log = RobotLog(time_s=t, voltage_v=volts, wheel_speed_rad_s=np.zeros_like(volts))
    p = dataclasses.replace(PAPER_PARAMS, input_delay_s=delay_s)
    r = run(replay_scenario(log, p, plant="mujoco"))
    assert r.physics_timestep_s == pytest.approx(DEFAULT_TIMESTEP_S)
    d = p.right
    tau = d.inductance_h / d.resistance_ohm
    expect = (1.0 / d.resistance_ohm) * (1.0 - math.exp(-(0.002 - delay_s) / tau))
    k = int(np.argmin(np.abs(r.time_s - 0.102)))
    assert r.current_a[k, 0] == pytest.approx(expect, rel=1e-12)


def test_replays_on_threads_equal_the_runs_in_order():
    """``replay_log`` runs its nominal and fitted twins on two threads (the plugin's period
    call releases the GIL): each run equals the same replay run alone, bit for bit."""
    from ddwmr_twin import run
    from ddwmr_twin.calibration.replay import replay_log, replay_scenario
    from ddwmr_twin.io.robot_log import RobotLog

    t = np.arange(501) / 500.0
    volts = np.column_stack([6.0 * np.sin(2.0 * np.pi * t), 4.0 * np.sin(3.0 * np.pi * t)])
    log = RobotLog(time_s=t, voltage_v=volts, wheel_speed_rad_s=np.zeros_like(volts))
    other = dataclasses.replace(PAPER_PARAMS, right=dataclasses.replace(
        PAPER_PARAMS.right, resistance_ohm=1.1 * PAPER_PARAMS.right.resistance_ohm))
    rep = replay_log(log, nominal=PAPER_PARAMS, fitted=other, plant="mujoco")
    for label, params in (("nominal", PAPER_PARAMS), ("fitted", other)):
        alone = run(replay_scenario(log, params, plant="mujoco"))
        got = rep.runs[label]
        for key in ("x_m", "y_m", "theta_rad", "wheel_speed_rad_s", "current_a"):
            assert np.array_equal(getattr(got, key), getattr(alone, key)), (label, key)
    assert not np.array_equal(rep.runs["nominal"].current_a, rep.runs["fitted"].current_a)


def test_a_users_robot_takes_the_same_defaults_and_rests_on_its_contacts():
    """MuJoCo's example car built from its own MJCF (issue 19) gets the paper model's
    default integrator and step, the plugin motors, and a reset at rest on its contacts: the
    first forward pass has no acceleration (placed just touching it would fall at g) and the
    contact normal forces carry its weight (measured: qacc 0, weight to 5e-13 relative; placed
    just touching: 9.81 m/s², no contact force)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from robot_files import CAR_CIRCLE

    sc = load_scenario(str(CAR_CIRCLE))
    assert (sc.plant.integrator, sc.plant.timestep_s) == (DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S)
    plant = loop.make_plant(sc)
    m, d = plant.model, plant.data
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.timestep == pytest.approx(DEFAULT_TIMESTEP_S)
    assert plant.actuator.name == "plugin"
    plant.reset(Pose(0.1, 0.2, 0.5))
    assert np.max(np.abs(d.qacc[plant.handles.free_dof:plant.handles.free_dof + 6])) < 1e-6
    weight = float(np.sum(m.body_mass)) * 9.81
    assert np.sum(plant.capture()[5]) == pytest.approx(weight, rel=1e-9)
