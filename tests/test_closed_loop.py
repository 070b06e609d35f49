"""The paper's set-ups (§4.1) on both plants, twin-vs-analytic agreement, and the
controller's variants (LQR, velocity feedback, native actuator, current limit) in closed
loop."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from rrmse_limits import RRMSE_LIMITS

from ddwmr_twin import compare_plants, load_scenario, run, scenario_metrics
from ddwmr_twin.cli.main import main
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.plants.base import Pose
from ddwmr_twin.plants.mujoco.plant import MujocoPlant


@pytest.fixture(scope="module", params=["circle", "eight"])
def runs(request):
    sc = load_scenario(request.param)
    twin, analytic, agreement = compare_plants(sc)
    return request.param, scenario_metrics(sc, twin), scenario_metrics(sc, analytic), agreement


def test_rrmse_within_the_limits_on_both_plants(runs):
    """At or below the paper on the circle; the eight within RRMSE_LIMITS (rrmse_limits.py
    says why the paper's eight figures are out of reach for a robot that does not slip)."""
    name, twin, analytic, _ = runs
    for m in (twin, analytic):
        assert m["tracking"]
        for axis, limit in RRMSE_LIMITS[name].items():
            assert m["rrmse_percent"][axis] <= limit, (m["plant"], axis, m["rrmse_percent"])
        assert m["max_abs_voltage_v"] <= 24.0 + 1e-9
    assert twin["max_wheel_slip_m_s"] < 0.01 and analytic["max_wheel_slip_m_s"] is None


def test_steady_state_errors(runs):
    _, twin, analytic, _ = runs
    for m in (twin, analytic):
        assert m["steady_rmse"]["position_m"] <= 2e-3
        assert m["steady_rmse"]["theta_rad"] <= 5e-3


def test_twin_agrees_with_the_analytic_model(runs):
    """Contact compliance (~0.1 mm penetration), the centre-of-mass offset toward the caster
    and the caster's load transfer are what separate the twin from the rolling-without-slip
    model; the issue bounded their closed-loop effect at 5 mm RMS. Measured at RK4, 2 ms:
    0.24 mm on the circle, 0.33 mm on the eight; the bounds are under 3 times that."""
    name, _, _, agreement = runs
    assert agreement["position_rms_m"] <= {"circle": 7e-4, "eight": 9.5e-4}[name]


# ------------------------------------------------- the controller's variants in closed loop


def _short_circle(duration_s: float = 10.0, **controller):
    sc = load_scenario("circle").with_changes(duration_s=duration_s)
    if controller:
        sc = sc.with_changes(controller=dataclasses.replace(sc.controller, **controller))
    return sc


@pytest.fixture(scope="module")
def default_short():
    sc = _short_circle()
    return scenario_metrics(sc, run(sc, plant="analytic"))


@pytest.mark.parametrize("controller", [
    {"inner_design": "lqr"}, {"velocity_feedback": "command"},
    {"velocity_feedback": "measured"}, {"allow_reverse": True},
], ids=["lqr", "command", "measured", "reverse"])
def test_controller_variants_track_in_closed_loop(controller, default_short):
    sc = _short_circle(**controller)
    m = scenario_metrics(sc, run(sc, plant="analytic"))
    assert m["tracking"] and m["steady_rmse"]["position_m"] < 2e-3, m["steady_rmse"]
    for axis in ("x", "y", "theta"):
        # the variants change the inner loop's dynamics or the speed in Ẋ, Ẏ, not the start
        # transient the RRMSE is made of: within 10 % of the default
        assert m["rrmse_percent"][axis] <= 1.1 * default_short["rrmse_percent"][axis], axis


def test_native_actuator_in_closed_loop_agrees_with_ours(tmp_path):
    """--actuator native (MuJoCo's dcmotor) drives the same closed loop: the backends
    integrate the same model (test_open_loop: ≤ 2 % in open loop; the RRMSE is made of the
    start transient, where they differ least: measured 3.2e-5, 1.7e-6, 4.0e-5 relative on
    x, y, θ, the bounds under 3 times that)."""
    out = {}
    for actuator in ("python", "native"):
        path = tmp_path / f"{actuator}.json"
        assert main(["circle", "--actuator", actuator, "--duration", "10", "--quiet",
                     "--json", str(path)]) == 0
        out[actuator] = json.loads(path.read_text())
    for axis, rel in (("x", 9.5e-5), ("y", 5e-6), ("theta", 1.2e-4)):
        assert out["native"]["rrmse_percent"][axis] == pytest.approx(
            out["python"]["rrmse_percent"][axis], rel=rel), axis
    assert out["native"]["tracking"] and out["native"]["max_wheel_slip_m_s"] < 0.01


def test_current_limit_clamps_the_armature_current():
    """A 12 V launch with current_limit_a = 3 A: the current never exceeds 3 A and sits on
    it while the motors accelerate; the launch acceleration is eq. (4)'s at i = 3 A."""
    p = dataclasses.replace(PAPER_PARAMS, current_limit_a=3.0)
    plant = MujocoPlant(p)
    plant.reset(Pose(0.0, 0.0, 0.0))
    plant.set_voltage(12.0, 12.0)
    currents, nu = [], []
    for _ in range(100):                            # 0.2 s in 2 ms periods
        plant.advance(0.002)
        r = plant.read()
        currents.append((r.current_right_a, r.current_left_a))
        nu.append(plant.body_velocity()[0])
    i = np.array(currents)
    assert np.abs(i).max() <= 3.0 + 1e-12
    assert np.all(i[5:30] == 3.0)                  # clamped from 10 to 60 ms
    a, _, c = state_matrices(PAPER_PARAMS)
    # eq. (4) at i = 3 A on both sides and the motor speed of the window's midpoint (30 ms)
    w_m = nu[15] * PAPER_PARAMS.right.gear_ratio / PAPER_PARAMS.right.wheel_radius_m
    accel_model = float(c[0] @ (a @ np.array([3.0, w_m, 3.0, w_m])))     # ν̇ [m/s²]
    accel = (nu[25] - nu[5]) / (20 * 0.002)         # measured between 10 and 50 ms
    # the twin's launch differs from eq. (4) by the tyres' 5 ms compliance and the centre of
    # mass ahead of the axle; at the current limit the torque is fixed, so only the mass
    # those leave (measured 9.1e-5 relative): 2.7e-4
    assert accel == pytest.approx(accel_model, rel=2.7e-4)
    with pytest.raises(ParameterError, match="current limit"):
        run(_short_circle(0.1).with_changes(params=p), plant="analytic")


def test_wheel_slip_metric_is_the_contact_points_sliding_speed():
    """On a floor of friction 0.001 the wheels spin in place: the contact point slides at
    r·|φ̇| (the chassis hardly moves; measured 7.3e-8 relative to |r φ̇ − ν|); on the normal
    floor the wheels roll (measured creep 0.068 mm/s after 0.5 s at 6 V)."""
    ice = PAPER_PARAMS.with_overrides({"contact": {"wheel_friction": 0.001}})
    for params, rolling in ((ice, False), (PAPER_PARAMS, True)):
        plant = MujocoPlant(params)
        plant.reset(Pose(0.0, 0.0, 0.0))
        plant.set_voltage(6.0, 6.0)
        plant.advance(0.5)
        r = plant.read()
        slip = plant.wheel_slip()
        nu, _ = plant.body_velocity()
        rw = params.right.wheel_radius_m
        if rolling:
            assert max(slip) < 2e-4
        else:
            for s, w in zip(slip, (r.wheel_speed_right_rad_s, r.wheel_speed_left_rad_s),
                            strict=True):
                assert s == pytest.approx(abs(rw * w - nu), rel=2e-7)
            # spinning free: near the no-load speed u / (K_e i_G) of the wheel, 0.32 m/s
            d = params.right
            assert min(slip) > 0.9 * rw * 6.0 / (d.ke_vs * d.gear_ratio)
