"""A user's robot runs as the twin: three robots track from rest (the paper's, MuJoCo's example
car, the hand-written heavy base), the twin agrees with the analytic model of the derived
parameters, a copy with a wheel axis written the other way tracks like the original, the
twin stays the model of its parameters when they are drawn off the file's, and ``fit
--robot`` recovers the car's parameters from its log."""

from __future__ import annotations

import json
import tomllib

import mujoco
import numpy as np
import pytest
from robot_files import (
    CAR,
    CAR_CIRCLE,
    CAR_EXCITATION,
    HEAVY_EIGHT,
    LEFT_WHEEL,
    car_scenario,
    car_variant,
)

import ddwmr_twin as dt
from ddwmr_twin.api import compare_plants
from ddwmr_twin.cli.main import main


def _path_size_m(result) -> float:
    """The reference path's size: the larger side of its bounding box [m]."""
    return float(max(np.ptp(result.x_ref_m), np.ptp(result.y_ref_m)))


@pytest.mark.parametrize("scenario, agree_m", [("eight", 7.5e-3), (str(CAR_CIRCLE), 0.0115),
                                               (str(HEAVY_EIGHT), 8.8e-3)],
                         ids=["paper_eight", "car_circle", "heavy_base_eight"])
def test_three_robots_track_from_rest_and_agree_with_the_analytic_model(scenario, agree_m):
    """Steady position error (RMS after the settling window) ≤ 5 mm (measured 0.49 / 0.31 /
    0.35 mm) and the twin within ``agree_m`` of the analytic model of the derived parameters
    at every instant (measured max at RK4, 2 ms: 2.64 / 3.93 / 2.96 mm on paths of 1.4 / 0.6
    / 3 m; the bounds under 3 times that, the issue's max(5 mm, 2 % of the path) well above)."""
    sc = dt.load_scenario(scenario)
    twin, analytic, agreement = compare_plants(sc)
    m = dt.scenario_metrics(sc, twin)
    assert m["tracking"] is True
    assert m["steady_rmse"]["position_m"] <= 5e-3
    assert agreement["position_max_m"] <= agree_m
    assert dt.scenario_metrics(sc, analytic)["tracking"] is True
    if sc.robot is not None:         # the analytic model is the design model derived
        assert analytic.info["params"] == sc.params == twin.info["params"]


def test_a_copy_with_a_wheel_axis_the_other_way_tracks_within_1_percent(tmp_path):
    """The car with its left wheel turned so the wheel's axis points right (body zaxis
    0 −1 0): the same 10 s of the circle within 1 % of the original's figures and 0.23 % of
    its path's size (measured at RK4, 2 ms: RMSE 0.44 % and 0.41 % apart, paths 0.47 mm apart
    at most on 0.6 m: the twin negates the axis, and the cylinder tyre turned over touches
    the floor at points mirrored to rounding, which the run carries on)."""
    flipped = car_variant(tmp_path, "car_left_flipped",
                          (LEFT_WHEEL, LEFT_WHEEL.replace('zaxis="0 1 0"', 'zaxis="0 -1 0"')))
    runs = []
    for model in (CAR, flipped):
        sc = dt.load_scenario(car_scenario(tmp_path, model)).with_changes(duration_s=10.0)
        r = dt.run(sc)
        runs.append((r, dt.scenario_metrics(sc, r)))
    (a, ma), (b, mb) = runs
    assert [w.flipped for w in dt.load_scenario(car_scenario(tmp_path, flipped)).robot.wheels] \
        == [False, True]
    for key in ("position_m", "theta_rad"):
        assert mb["rmse"][key] == pytest.approx(ma["rmse"][key], rel=0.01), key
    gap = np.hypot(a.x_m - b.x_m, a.y_m - b.y_m).max()
    assert gap <= 0.0023 * _path_size_m(a)
    assert np.all(b.wheel_speed_rad_s[-1] > 0)      # both wheels turn forward on the circle


def test_the_twin_stays_the_model_of_parameters_drawn_off_the_file(tmp_path):
    """The car with sphere tyres (one contact point, as the paper's twin; the file's
    cylinders scrub in turns, 7–13 % of the yaw rate, which no rolling model has) and its
    parameters drawn ±20 % off the file's (radii, half-track, yaw inertia, motors): the twin's
    wheel speeds on the excitation stay within 1 % RMS of the analytic model's of the same
    parameters (measured 0.57–0.78 % at the default RK4, the same at 0.025 ms: the converged
    twin; implicitfast at 0.25 ms gave 0.20–0.42 %, its first-order error cancelling part of
    the small car's contact compliance): the builder writes what it is given."""
    from ddwmr_twin.calibration.trials import drawn_robot

    sphere = car_variant(tmp_path, "car_sphere", (
        '<geom type="cylinder" size=".03 .01" rgba=".5 .5 1 1"/>',
        '<geom type="sphere" size=".03" rgba=".5 .5 1 1"/>'))
    data = tomllib.loads(CAR_EXCITATION.read_text())
    data["robot"]["model"] = str(sphere)
    data["duration_s"] = 3.0
    sc = dt.scenario_from_dict(data, name="car_sphere_excitation")
    for seed in (21, 22):
        p = drawn_robot(seed, spread=0.2, base=sc.params)
        a = dt.run(sc, plant="analytic", params=p)
        m = dt.run(sc, plant="mujoco", params=p)
        rms = np.sqrt(np.mean((m.wheel_speed_rad_s - a.wheel_speed_rad_s) ** 2, axis=0))
        assert np.all(rms / np.abs(a.wheel_speed_rad_s).max(axis=0) < 0.01), (seed, rms)


def test_a_wheel_joints_frictionloss_is_the_motors_dry_friction_in_every_plant(tmp_path):
    """The car (sphere tyres, as above) with frictionloss 0.02 / 0.03 N·m on its right / left
    wheel joints: the derived ``coulomb_friction_nm`` is frictionloss / (η_G·i_G) through the
    scenario's 50:1, η 0.8 gearbox (5e-4 / 7.5e-4 N·m, 12-19 % of the motor torque of 2 V),
    unless ``[parameters]`` sets it; the plant writes the file's frictionloss back; and the
    twin's wheel speeds on the excitation stay within 1 % RMS of the analytic model's exact
    stick-slip while the wheels stick for a fifth of the run: measured 0.62 / 0.59 % of peak
    (right / left) at the default RK4 (0.5 ms, dividing the 2 kHz period) and 0.62 / 0.59 %
    at RK4 0.025 ms, the converged twin (default vs converged 0.006 / 0.018 %), 0.57 / 0.68 %
    without friction: the small car's contact compliance, as in the test above, not the
    step nor the friction (implicitfast at 0.25 ms gave 0.19 %, its first-order error
    cancelling part of that compliance)."""
    from ddwmr_twin.plants.mujoco.robot.build import build_robot_spec

    edits = [('<geom type="cylinder" size=".03 .01" rgba=".5 .5 1 1"/>',
              '<geom type="sphere" size=".03" rgba=".5 .5 1 1"/>')]
    dry = car_variant(tmp_path, "car_dry", *edits,
                      ('<joint name="right"/>', '<joint name="right" frictionloss="0.02"/>'),
                      ('<joint name="left"/>', '<joint name="left" frictionloss="0.03"/>'))
    data = tomllib.loads(CAR_EXCITATION.read_text())
    data["robot"]["model"] = str(dry)
    data["duration_s"] = 3.0
    sc = dt.scenario_from_dict(data, name="car_dry_excitation")
    drive = data["parameters"]["drive"]
    through = drive["gear_efficiency"] * drive["gear_ratio"]
    assert sc.params.right.coulomb_friction_nm == pytest.approx(0.02 / through, rel=1e-12)
    assert sc.params.left.coulomb_friction_nm == pytest.approx(0.03 / through, rel=1e-12)
    row = {d.key: d for d in sc.robot.derived}["left.coulomb_friction_nm"]
    assert "frictionloss of joint left (0.03 N·m at the wheel)" in row.source
    given = dict(data, parameters={**data["parameters"], "left": {"coulomb_friction_nm": 1e-3}})
    own = dt.scenario_from_dict(given, name="given").params
    assert (own.left.coulomb_friction_nm, own.right.coulomb_friction_nm) == \
        (1e-3, sc.params.right.coulomb_friction_nm)
    spec, names = build_robot_spec(sc.robot, sc.params, timestep_s=sc.plant.timestep_s,
                                   integrator=sc.plant.integrator, wheel_actuators="torque")
    m = spec.compile()
    for joint, want in zip(names.wheel_joints, (0.02, 0.03), strict=True):
        dof = int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)])
        assert float(m.dof_frictionloss[dof]) == pytest.approx(want, rel=1e-12), joint
    a = dt.run(sc, plant="analytic")
    m_run = dt.run(sc, plant="mujoco")
    assert np.mean(a.wheel_speed_rad_s == 0.0) > 0.15        # measured 0.21: it sticks
    rms = np.sqrt(np.mean((m_run.wheel_speed_rad_s - a.wheel_speed_rad_s) ** 2, axis=0))
    assert np.all(rms / np.abs(a.wheel_speed_rad_s).max(axis=0) < 0.01), rms
    free = dt.run(sc.with_changes(params=sc.params.with_overrides(
        {"drive": {"coulomb_friction_nm": 0.0}})), plant="analytic")
    moved = np.sqrt(np.mean((free.wheel_speed_rad_s - a.wheel_speed_rad_s) ** 2, axis=0))
    assert np.all(moved > 10 * rms)                          # the friction is what is checked


@pytest.fixture(scope="module")
def car_log(tmp_path_factory):
    """(scenario, truth, its log, nominal.toml): a car drawn ±20 % off the nominal motors and
    geometry logs the 2 kHz excitation on the MuJoCo twin."""
    from ddwmr_twin.calibration.parameters import parameters_table
    from ddwmr_twin.calibration.trials import drawn_robot
    from ddwmr_twin.io.params_toml import write_parameters_toml

    tmp = tmp_path_factory.mktemp("car_log")
    sc = dt.load_scenario(CAR_EXCITATION)
    truth = drawn_robot(21, spread=0.2, base=sc.params)
    write_parameters_toml(tmp / "truth.toml", parameters_table(truth))
    nominal = {"supply_voltage_v": 6.0, "drive": tomllib.loads(
        CAR_EXCITATION.read_text())["parameters"]["drive"]}
    write_parameters_toml(tmp / "nominal.toml", nominal)
    log = tmp / "car.csv"
    assert main([str(CAR_EXCITATION), "--params", str(tmp / "truth.toml"), "--log",
                 str(log), "--quiet"]) == 0
    return sc, truth, log, tmp / "nominal.toml"


def test_fit_robot_recovers_the_cars_parameters_from_its_log(tmp_path, car_log):
    """A car drawn ±20 % off the nominal motors and geometry (unknown to the fit) logs the
    2 kHz excitation on the MuJoCo twin; ``fit LOG --robot car.xml --params nominal.toml``
    (the design model derived from the file, the motors as a datasheet gives them, the mass
    held at the file's) refines on the car's twin and finds every parameter the log
    determines within 2 % (measured at most 1.1 %: the right K_t·η and L, the right viscous
    friction being held at the datasheet's, 5 % off; the yaw inertia 0.43 %), like the paper
    robot's 0.00 % (the car's
    cylinder tyres scrub, which the analytic model does not know: its own fit is off by up
    to 3 %; the refinement on the twin removes that)."""
    from ddwmr_twin.calibration.parameters import value_of
    from ddwmr_twin.calibration.trials import fit_target

    sc, truth, log, nominal = car_log
    out = tmp_path / "fit.json"
    assert main(["fit", str(log), "--robot", str(CAR), "--params", str(nominal),
                 "--json", str(out), "--quiet"]) == 0
    fit = json.loads(out.read_text())
    assert fit["refinement"]["accepted"] is True
    fitted = sc.params.with_overrides(fit["parameters"])
    poor = set(fit["identifiability"]["poorly_determined"])
    checked = 0
    for name, status in _flat(fit["status"]):
        if status != "fitted" or name in poor:
            continue
        got = value_of(fitted, name)
        assert got == pytest.approx(fit_target(truth, name, start=sc.params), rel=0.02), name
        checked += 1
    assert checked >= 12 and poor <= {"right.viscous_friction_nms", "left.viscous_friction_nms"}
    assert value_of(fitted, "chassis_mass_kg") == value_of(sc.params, "chassis_mass_kg")


def test_fit_from_table_2_motors_finds_the_cars_own_far_off_them(tmp_path, car_log):
    """The same log fitted with no --params: the motors start at Table 2's, 150× off the
    car's (K_t 0.63 vs 0.004 N·m/A, i_G 2 vs 50, R 0.74 vs 2 Ω, L 17 vs 1 mH) and the wheels'
    radius at the file's, 20 % off the truth. The gearbox is held (a log sees only what
    passes through it), so the fit finds the wheel-side figures; nothing ends at a bound;
    measured against the truth (right / left): R 0.17 / 0.01 %, K_e·i_G 0.45 / 0.20 %,
    L 1.0 / 0.17 %, wheel radius 0.013 / 0.005 %, K_t·η·i_G 1.1 / 0.01 %. The car's viscous
    friction (6 % of its damping, the rest the wheel joints') is at the edge of what this log
    resolves, and the fit says so: held where its interval is wider than ±100 % (the right,
    ±105 %), else reported poorly determined with an interval that holds the truth (the left,
    ±58 %); the right K_t takes the held friction's share (measured again at RK4, 2 ms: R
    0.17 / 0.01 %, K_e·i_G 0.45 / 0.20 %, L 1.03 / 0.17 %, r 0.013 / 0.005 %, K_t·η·i_G
    1.12 / 0.008 %). Tolerances, under 3 times the worse side: 0.5 %, 1.35 %, 3 %, 0.039 %,
    3 %. (Before the start estimated the radius from the pose and put B_m at its
    natural scale when kV leaves it nothing, Table 2's B_m, 20× the car's, was held and K_t
    came out 2.3× off on one side, R 9 % off. Before a delay at 0 was left out of the
    covariance the holds are judged by, its spurious width spread to the right inductance,
    held at R·h/10 = 0.11 mH, 10× off.)"""
    _, truth, log, _ = car_log
    out = tmp_path / "fit.json"
    assert main(["fit", str(log), "--robot", str(CAR), "--json", str(out), "--quiet"]) == 0
    fit = json.loads(out.read_text())
    got = dt.PAPER_PARAMS.with_overrides(fit["parameters"])
    assert not fit["at_bound"], fit["at_bound"]
    poor = set(fit["identifiability"]["poorly_determined"])
    for side in ("right", "left"):
        g, t = got.side(side), truth.side(side)
        assert f"{side}.inductance_h" not in fit["identifiability"]["held"]
        viscous = f"{side}.viscous_friction_nms"
        if "held" not in fit["status"][side]["viscous_friction_nms"]:
            assert viscous in poor          # said so; at the wheel side (B_m·η·i_G²):
            lo, hi = fit["intervals_95"][side]["viscous_friction_nms"]
            wheel_side = t.viscous_friction_nms * t.gear_efficiency * t.gear_ratio ** 2
            assert lo <= wheel_side / (g.gear_efficiency * g.gear_ratio ** 2) <= hi, side
        pairs = {"R": (g.resistance_ohm, t.resistance_ohm, 0.005),
                 "K_e·i_G": (g.ke_vs * g.gear_ratio, t.ke_vs * t.gear_ratio, 0.0135),
                 "L": (g.inductance_h, t.inductance_h, 0.03),
                 "r": (g.wheel_radius_m, t.wheel_radius_m, 3.9e-4),
                 "K_t·η·i_G": (g.torque_constant_nm_per_a * g.gear_efficiency * g.gear_ratio,
                               t.torque_constant_nm_per_a * t.gear_efficiency * t.gear_ratio,
                               0.03)}
        for what, (a, b, tol) in pairs.items():
            assert a == pytest.approx(b, rel=tol), (side, what, a, b)


def _flat(status: dict, prefix: str = ""):
    for k, v in status.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{k}.")
        else:
            yield prefix + k, v


def test_the_paper_robot_through_the_general_front_end_runs_as_its_own_builder():
    """models/ddwmr.xml taken as a user's file (found by shape, its plugin actuators removed,
    its frame moved nowhere, its inertias rewritten from MuJoCo's compiled values) runs the
    paper's eight as the shipped builder does: 10 s within 1e-12 m and 1e-12 rad, rounding
    (measured 2.4e-16 m and 4.0e-15 rad; 1e-12 for another compiler's rounding, which the
    closed loop carries on)."""
    from robot_files import PAPER

    sc = dt.load_scenario("eight").with_changes(duration_s=10.0)
    general = dt.load_scenario("eight", robot={"model": str(PAPER)}).with_changes(
        duration_s=10.0)
    assert general.robot is not None and sc.robot is None
    a, b = dt.run(sc), dt.run(general)
    assert np.hypot(a.x_m - b.x_m, a.y_m - b.y_m).max() < 1e-12
    assert np.abs(a.theta_rad - b.theta_rad).max() < 1e-12
