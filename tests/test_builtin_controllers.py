"""The built-in controllers beyond the paper's: Kanayama's law and the nonlinear MPC."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddwmr_twin.controllers.kanayama import KanayamaController
from ddwmr_twin.controllers.mpc import MpcController
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.model.references import Lissajous, WaypointSpline
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.plants.base import Pose, Reading
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.metrics import scenario_metrics
from ddwmr_twin.sim.scenario import scenario_from_dict

REFERENCES = {
    "circle": ({"type": "circle"}, {"x_m": 0.8, "y_m": 0.0}, 8.0),
    "eight": ({"type": "eight"}, {"x_m": 0.2, "y_m": 0.0}, 8.0),
    # at rest from t = 5 s: the steady window (from 5 s) is the robot holding the end point
    "resting spline": ({"type": "spline", "times_s": [0.0, 2.0, 5.0],
                        "waypoints_m": [[0.0, 0.0], [0.6, 0.3], [1.2, 0.0]]},
                       {"x_m": 0.0, "y_m": -0.05, "theta_rad": 0.3}, 7.0),
}


def _scenario(controller: str, ref: str, plant: str, options: dict | None = None, **extra):
    table, pose, duration = REFERENCES[ref]
    return scenario_from_dict({"mode": "tracking", "duration_s": duration,
                               "initial_pose": pose, "reference": table,
                               "plant": {"type": plant},
                               "controller": {"type": controller, "options": options or {}},
                               **extra})


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
@pytest.mark.parametrize("ref", list(REFERENCES))
@pytest.mark.parametrize("controller", ["paper", "kanayama", "mpc"])
def test_each_builtin_tracks_to_5_mm_steady_error_on_both_plants(controller, ref, plant):
    """From rest off the path, every built-in settles on circle, eight and a spline that comes
    to rest, on the analytic model and the MuJoCo twin: steady-state position error (RMS and
    largest, from 5 s on) within 5 mm, the requirement of the issue."""
    sc = _scenario(controller, ref, plant)
    m = scenario_metrics(sc, run(sc))
    assert m["controller"] == controller
    assert m["steady_rmse"]["position_m"] <= 0.005
    assert m["steady_max"]["position_m"] <= 0.005
    assert m["final_error"]["position_m"] <= 0.005


def _reading(x: float, y: float, theta: float) -> Reading:
    return Reading(x, y, theta, 0.0, 0.0, 0.0, 0.0)


def test_kanayama_commands_are_the_published_law():
    """ν = ν_r cos e_θ + K_x e_x, ω = ω_r + ν_r (K_y e_y + K_θ sin e_θ), errors in the robot
    frame; bounds opened so the law is seen bare."""
    ref = Lissajous(center_m=(0.0, 0.0), amplitude_m=(0.5, 0.5),
                    angular_rate_rad_s=(0.4, 0.4), phase_rad=(math.pi / 2, 0.0))
    opts = {"k_x": 3.0, "k_y": 20.0, "k_theta": 7.0, "accel_max_m_s2": 1e3,
            "speed_max_m_s": 100.0, "omega_max_rad_s": 1e3}
    ctrl = KanayamaController(params=PAPER_PARAMS, reference=ref, rate_hz=500.0, options=opts)
    t, x, y, th = 1.3, 0.30, 0.32, 2.0
    ctrl.update(t, _reading(x, y, th))
    rx, ry, rdx, rdy, rddx, rddy = ref.sample(t)
    v_r = math.hypot(rdx, rdy)
    w_r = (rdx * rddy - rdy * rddx) / v_r**2
    e_x = math.cos(th) * (rx - x) + math.sin(th) * (ry - y)
    e_y = -math.sin(th) * (rx - x) + math.cos(th) * (ry - y)
    e_th = math.atan2(rdy, rdx) - th
    assert ctrl.nu_ref == pytest.approx(v_r * math.cos(e_th) + 3.0 * e_x, rel=1e-12)
    assert ctrl.omega_ref == pytest.approx(w_r + v_r * (20.0 * e_y + 7.0 * math.sin(e_th)),
                                           rel=1e-12)


def test_kanayama_bounds_speed_rate_and_yaw_rate():
    ref = Lissajous(center_m=(3.0, 3.0), amplitude_m=(0.5, 0.5),
                    angular_rate_rad_s=(0.4, 0.4), phase_rad=(math.pi / 2, 0.0))
    ctrl = KanayamaController(params=PAPER_PARAMS, reference=ref, rate_hz=500.0,
                              options={"omega_max_rad_s": 2.0})
    ctrl.update(0.0, _reading(0.0, 0.0, 0.0))           # 4 m off: the law asks for 40 m/s
    assert ctrl.nu_ref == pytest.approx(5.0 / 500.0)     # one period at 5 m/s²
    assert abs(ctrl.omega_ref) == pytest.approx(2.0)


def _mpc(**options) -> MpcController:
    ref = Lissajous(center_m=(0.5, 0.3), amplitude_m=(0.7, 0.7),
                    angular_rate_rad_s=(2 * math.pi / 30, 4 * math.pi / 30))
    return MpcController(params=PAPER_PARAMS, reference=ref, rate_hz=500.0, options=options)


def test_mpc_sqp_reaches_the_ipopt_optimum():
    """The Gauss–Newton SQP with DAQP and a line search, iterated to convergence, finds the
    plan IPOPT finds for the same NLP (an independent solver as the oracle), from rest 0.4 m
    off the path, where the voltage and traction bounds are active."""
    reading = _reading(0.2, 0.0, 0.0)
    sqp = _mpc(sqp_iterations=40, horizon_steps=15)
    ipo = _mpc(solver="ipopt", horizon_steps=15)
    seen = {}
    solve = sqp._sqp

    def spy(x0, plan, p, dq0):
        seen["args"] = (x0, p, dq0)
        return solve(x0, plan, p, dq0)

    sqp._sqp = spy
    sqp.update(0.0, reading)
    ipo.update(0.0, reading)
    assert sqp.failures == ipo.failures == 0
    assert np.abs(sqp._plan).max() == pytest.approx(PAPER_PARAMS.supply_voltage_v)  # saturated
    x0, p, dq0 = seen["args"]
    assert sqp.cost(x0, sqp._plan, p, dq0) == pytest.approx(sqp.cost(x0, ipo._plan, p, dq0),
                                                            rel=1e-7)
    np.testing.assert_allclose(sqp._plan, ipo._plan, atol=0.01)   # [V], of 24 V


def test_mpc_holds_its_voltage_between_solves_at_the_solve_rate():
    sc = _scenario("mpc", "circle", "analytic", {"solve_rate_hz": 50.0})
    res = run(sc.with_changes(duration_s=1.0))
    changes = np.nonzero(np.any(np.diff(res.voltage_v[:-1], axis=0) != 0.0, axis=1))[0] + 1
    assert changes.size > 10
    assert np.all(changes % 10 == 0)        # 500 Hz loop, 50 Hz MPC: a new voltage every 10


def test_mpc_voltage_limit_is_a_hard_constraint_that_saturates():
    """With voltage_max_v = 12 V the plan reaches 12 V (the start from rest saturates) and
    never goes beyond it; the run still converges."""
    sc = _scenario("mpc", "eight", "analytic", {"voltage_max_v": 12.0})
    res = run(sc)
    assert np.abs(res.voltage_v).max() == pytest.approx(12.0, abs=1e-9)
    assert np.abs(res.voltage_v).max() <= 12.0 + 1e-9
    assert scenario_metrics(sc, res)["final_error"]["position_m"] < 0.005


def test_mpc_bounds_the_average_acceleration_over_its_step():
    """The chassis acceleration bound (5 m/s², averaged over each 20 ms MPC step on the
    rolling model) holds on the analytic plant, whose model is the MPC's own."""
    sc = _scenario("mpc", "eight", "analytic")
    res = run(sc.with_changes(duration_s=2.0))
    nu = res.nu_m_s[::10]                           # at the MPC's step boundaries
    assert np.abs(np.diff(nu)).max() / 0.02 <= 5.0 * (1 + 1e-6)
    assert np.abs(np.diff(nu)).max() / 0.02 >= 4.9  # and the start from rest uses it


def test_mpc_is_deterministic_and_reports_its_solves():
    a, b = _mpc(), _mpc()
    plant_a, plant_b = AnalyticPlant(PAPER_PARAMS), AnalyticPlant(PAPER_PARAMS)
    for ctrl, plant in ((a, plant_a), (b, plant_b)):
        plant.reset(Pose(0.2, 0.0, 0.0))
        for k in range(100):
            plant.set_voltage(*ctrl.update(k / 500.0, plant.read()))
            plant.advance(1 / 500.0)
    np.testing.assert_array_equal(a._plan, b._plan)
    assert len(a.solve_times_s) == len(a.solve_cpu_s) == 10 and a.failures == 0


@pytest.mark.parametrize("controller", ["kanayama", "mpc"])
def test_builtins_run_with_realistic_sensors_and_a_fault(controller):
    """Sensor chain (quantised encoders, pose fixes, noise, latency) and a weak motor from
    t = 1 s: the run completes, the fault is an event, the robot stays on the path."""
    sc = _scenario(controller, "circle", "analytic",
                   sensors={"mode": "realistic"},
                   faults=[{"type": "weak_motor", "time_s": 1.0, "side": "right",
                            "voltage_factor": 0.5}])
    res = run(sc.with_changes(duration_s=4.0))
    assert [e.kind for e in res.events] == ["weak_motor"]
    assert "measured" in res.info
    assert scenario_metrics(sc, res)["final_error"]["position_m"] < 0.02


def test_mpc_at_rest_reference_does_not_move():
    """A reference at rest where the robot stands: zero voltages, no drift."""
    ref = WaypointSpline(np.array([0.0, 1.0]), np.array([[0.0, 0.0], [0.0, 0.0]]))
    ctrl = MpcController(params=PAPER_PARAMS, reference=ref, rate_hz=500.0, options={})
    assert ctrl.update(0.0, _reading(0.0, 0.0, 0.0)) == pytest.approx((0.0, 0.0), abs=1e-6)
