"""Off the paper's set-ups: scenarios a user writes (resting ends, any start heading, other
rates, references the robot cannot follow, other heading representations, model mismatch).
The controller and the metrics must hold on all of them, and a run that goes wrong must say so.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from ddwmr_twin import compare_plants, load_scenario, run, scenario_metrics
from ddwmr_twin.cli.main import main
from ddwmr_twin.controllers.limits import DriveLimits
from ddwmr_twin.plants.base import Pose
from ddwmr_twin.sim.metrics import fault_free_run
from ddwmr_twin.sim.scenario import scenario_from_dict

TS = 0.002
STOP_RADIUS_M = 0.005            # the controller's stop_radius_m: "comes to rest within 5 mm"
FINAL_HEADING_TOL_RAD = 0.02     # the "within 0.02 rad of the path's final heading"

# a 7-waypoint path with a hairpin (2.2, 1.4) → (1.6, 1.6) → (1.4, 0.9), at rest at 18 s
HAIRPIN = {"type": "spline", "times_s": [0, 3, 6, 9, 12, 15, 18],
           "waypoints_m": [[0, 0], [1.2, 0], [2, 0.6], [2.2, 1.4], [1.6, 1.6], [1.4, 0.9],
                           [0.4, 1.0]]}
# an S-curve at rest at 16 s
S_CURVE = {"type": "spline", "times_s": [0, 4, 8, 12, 16],
           "waypoints_m": [[0, 0], [1, 0.6], [2, 0], [3, -0.6], [4, 0]]}
REALISTIC = {"mode": "realistic", "seed": 0}


def _scenario(reference, *, duration_s, pose=(0.0, 0.0, 0.0), sensors=None, faults=None,
              plant="mujoco", **tables):
    d = {"name": "user", "mode": "tracking", "duration_s": duration_s,
         "initial_pose": {"x_m": pose[0], "y_m": pose[1], "theta_rad": pose[2]},
         "reference": reference, "plant": {"type": plant}, **tables}
    if sensors:
        d["sensors"] = sensors
    if faults:
        d["faults"] = faults
    return scenario_from_dict(d)


# ------------------------------------------------------------------------- resting ends


@pytest.fixture(scope="module")
def resting_runs():
    runs = {}
    for name, ref in (("hairpin", HAIRPIN), ("s_curve", S_CURVE)):
        t_end = ref["times_s"][-1]
        for sensors in (None, REALISTIC):
            sc = _scenario(ref, duration_s=t_end + 3.0, sensors=sensors)
            for plant in ("mujoco", "analytic") if sensors is None else ("mujoco",):
                runs[(name, sensors is not None, plant)] = (t_end, run(sc, plant=plant))
    return runs


def test_resting_end_comes_to_rest_on_the_final_heading_and_stays(resting_runs):
    for key, (t_end, r) in resting_runs.items():
        k_end = round(t_end / TS)
        final_heading = r.theta_ref_rad[-1]              # the path's last direction
        err = np.hypot(r.x_m - r.x_ref_m, r.y_m - r.y_ref_m)
        assert err[-1] <= STOP_RADIUS_M, key
        assert abs(math.remainder(r.theta_rad[-1] - final_heading, 2 * math.pi)) \
            <= FINAL_HEADING_TOL_RAD, key
        # and stays: from 1 s after the end the robot moves by less than 0.1 mm, 2 mrad
        k1 = k_end + round(1.0 / TS)
        assert np.hypot(r.x_m[k1:] - r.x_m[k1], r.y_m[k1:] - r.y_m[k1]).max() < 1e-4, key
        assert np.abs(r.theta_rad[k1:] - r.theta_rad[k1]).max() < 2e-3, key
        # no turn on the spot: only the alignment onto the final heading (≤ the error left
        # when the reference stopped, plus the heading noise's 2 mrad), never 4 rad/s spins
        turned = abs(r.theta_rad[-1] - r.theta_rad[k_end])
        left = abs(math.remainder(r.theta_rad[k_end] - final_heading, 2 * math.pi))
        assert turned <= left + 0.005, key
        assert np.abs(r.omega_rad_s[k_end:]).max() < 0.5, key
        assert np.abs(r.voltage_v[k_end:]).max() < 0.5 * 24.0, key


def test_resting_end_needs_no_slip(resting_runs):
    for key, (_, r) in resting_runs.items():
        if key[2] == "mujoco":
            # rolling without slip: only the soft contact's creep (< 1 cm/s)
            assert np.nanmax(r.wheel_slip_m_s) < 0.01, key


def test_fault_figures_count_only_what_the_fault_caused():
    """A push at 8 s on the S-curve with realistic sensors: its figures are the deviation
    from the same run without the push (identical before it), peaking right after it."""
    sc = _scenario(S_CURVE, duration_s=12.0, sensors=REALISTIC,
                   faults=[{"type": "push", "time_s": 8.0, "force_n": [300.0, 0.0],
                            "duration_s": 0.1}])
    res = run(sc)
    base = fault_free_run(sc, res)
    k = round(8.0 / TS)
    assert np.array_equal(res.x_m[:k + 1], base.x_m[:k + 1])     # same noise, same run
    ev = scenario_metrics(sc, res, baseline=base)["faults"]["events"][0]
    assert ev["kind"] == "push" and 8.0 <= ev["peak_time_s"] <= 9.0
    assert 0.05 < ev["peak_position_error_m"] < 0.5             # a 30 N·s shove, sideways
    assert ev["recovery_time_s"] is not None and ev["recovery_time_s"] < 5.0
    assert scenario_metrics(sc, res)["faults"] == \
        scenario_metrics(sc, res, baseline=base)["faults"]        # the baseline run by itself


def test_a_fault_that_does_nothing_is_charged_nothing():
    """On a run that loses the path anyway (a reference too fast to follow), a 0 N push
    causes no error: its figures are all zero, whatever the tracking error."""
    sc = _scenario({"type": "circle", "center_m": [0.5, 0.3], "radius_m": 0.7,
                    "period_s": 3.0}, duration_s=4.0, pose=(0.8, 0.0, 0.0), plant="analytic",
                   faults=[{"type": "push", "time_s": 1.0, "force_n": [0.0, 0.0]}])
    res = run(sc)
    m = scenario_metrics(sc, res)
    ev = m["faults"]["events"][0]
    assert m["final_error"]["position_m"] > 0.3                 # lost, but not by the push
    assert ev["peak_position_error_m"] == 0.0 and ev["recovery_time_s"] == 0.0
    assert ev["error_at_event_m"] > 0.1


# ----------------------------------------------------------------- any start heading


@pytest.mark.parametrize("theta0", [-math.pi / 2, math.pi, 2.5])
def test_any_start_heading_no_bang_bang_no_slip_and_the_plants_agree(theta0):
    base = load_scenario("circle")
    sc = base.with_changes(initial_pose=Pose(0.8, 0.0, theta0), duration_s=8.0)
    twin, analytic, agreement = compare_plants(sc)
    supply = sc.params.supply_voltage_v
    for r in (twin, analytic):
        u = r.voltage_v
        flips = ((u[:-1] > 0.9 * supply) & (u[1:] < -0.9 * supply)) | \
                ((u[:-1] < -0.9 * supply) & (u[1:] > 0.9 * supply))
        assert not flips.any(), (theta0, r.plant)
        assert np.abs(u).max() <= 0.95 * supply, (theta0, r.plant)   # headroom kept
    assert np.nanmax(twin.wheel_slip_m_s) < 0.01
    assert scenario_metrics(sc, analytic)["max_wheel_slip_m_s"] is None
    # the bounds on twin vs analytic for any start heading
    assert agreement["position_rms_m"] <= 5e-3 and agreement["position_max_m"] <= 10e-3


def test_commanded_accelerations_stay_within_the_drive_limits():
    """The turn toward the path (start facing away) ramps ω at what the wheels can carry."""
    sc = load_scenario("circle").with_changes(initial_pose=Pose(0.8, 0.0, -math.pi / 2),
                                              duration_s=3.0)
    r = run(sc, plant="analytic")
    cfg = sc.controller
    lim = DriveLimits(sc.controller_params, traction_fraction=cfg.traction_fraction,
                      voltage_fraction=cfg.voltage_fraction)
    a = np.diff(r.nu_ref_m_s[:-1]) / TS
    alpha = np.diff(r.omega_ref_rad_s[:-1]) / TS
    assert np.abs(alpha).max() <= lim.yaw_accel_max_rad_s2 * (1 + 1e-9)
    assert a.max() <= lim.accel_forward_max_m_s2 * (1 + 1e-9)
    assert np.abs(alpha).max() > 0.5 * lim.yaw_accel_max_rad_s2   # the bound did act


# ----------------------------------------------------------------------------- rates


@pytest.fixture(scope="module")
def rate_table():
    base = load_scenario("circle").with_changes(duration_s=10.0)
    out = {}
    for hz in (1000.0, 500.0, 100.0, 40.0):
        sc = base.with_changes(controller=dataclasses.replace(base.controller, rate_hz=hz))
        out[hz] = scenario_metrics(sc, run(sc, plant="analytic"))
    return out


def test_rrmse_degrades_gracefully_down_to_the_lowest_rate(rate_table):
    ref = rate_table[1000.0]["rrmse_percent"]
    for hz, m in rate_table.items():
        assert m["tracking"], hz
        for axis in ("x", "y", "theta"):
            # 40 Hz, the Nyquist bound of the fastest pole (124 rad/s), costs less than 15 %
            # of the figure: the loops are designed for the rate they run at
            assert m["rrmse_percent"][axis] <= 1.15 * ref[axis], (hz, axis)
        assert m["steady_rmse"]["position_m"] < 1e-5, hz
    r100 = rate_table[100.0]["rrmse_percent"]        # the 100 Hz: 285 / 256 / 37 %
    assert r100["x"] < 1.05 * ref["x"] and r100["y"] < 1.05 * ref["y"]


def test_realistic_sensors_at_100_hz_with_latency():
    """The state predictor covers the realistic chain's one period (10 ms) of latency."""
    sc = load_scenario("circle_realistic").with_changes(duration_s=10.0)
    sc = sc.with_changes(controller=dataclasses.replace(sc.controller, rate_hz=100.0))
    m = scenario_metrics(sc, run(sc, plant="analytic"))
    assert m["tracking"] and m["steady_rmse"]["position_m"] < 2e-3


def test_rate_below_the_poles_is_refused_exit_2(tmp_path, capsys):
    p = tmp_path / "slow.toml"
    p.write_text('mode = "tracking"\nduration_s = 1.0\n[reference]\ntype = "circle"\n'
                 '[plant]\ntype = "analytic"\n[controller]\nrate_hz = 25.0\n')
    assert main([str(p), "--json", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rate_hz = 25 Hz" in err[0] and "-124" in err[0]
    assert "39.47 Hz" in err[0]
    assert not (tmp_path / "m.json").exists()


# -------------------------------------------------------------------- losing the path


FAST = ('mode = "tracking"\nduration_s = 6.0\n[initial_pose]\nx_m = 0.8\n[reference]\n'
        'type = "circle"\nperiod_s = 3.0\n[plant]\ntype = "analytic"\n')


def test_a_reference_too_fast_to_follow_is_not_success(tmp_path, capsys):
    """0.7 m radius in 3 s is 1.47 m/s, beyond the 24 V top speed (1.25 m/s)."""
    p = tmp_path / "fast.toml"
    p.write_text(FAST)
    out = tmp_path / "m.json"
    assert main([str(p), "--json", str(out)]) == 1
    cap = capsys.readouterr()
    assert "tracking: NO" in cap.out
    err = [ln for ln in cap.err.strip().splitlines() if not ln.startswith("wrote ")]
    assert len(err) == 1 and "did not track" in err[0] and "max_final_error_m = 0.1" in err[0]
    j = json.loads(out.read_text())              # written: the run can be looked at
    assert j["tracking"] is False and j["final_error"]["position_m"] > 0.1
    p.write_text(FAST + "[metrics]\nmax_final_error_m = 5.0\n")
    assert main([str(p), "--json", str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["tracking"] is True


def test_a_tracking_run_says_so(capsys):
    assert main(["circle", "--plant", "analytic", "--duration", "4"]) == 0
    assert "tracking: yes" in capsys.readouterr().out


# --------------------------------------------------------------------- heading metric


def test_theta_rrmse_does_not_depend_on_how_theta0_is_written():
    base = load_scenario("circle").with_changes(duration_s=6.0)
    figs = []
    for theta0 in (0.0, 2 * math.pi, -2 * math.pi, 4 * math.pi):
        sc = base.with_changes(initial_pose=Pose(0.8, 0.0, theta0))
        figs.append(scenario_metrics(sc, run(sc, plant="analytic")))
    for m in figs[1:]:
        assert m["rrmse_percent"]["theta"] == pytest.approx(figs[0]["rrmse_percent"]["theta"],
                                                            rel=1e-9)
        assert m["rmse"]["theta_rad"] == pytest.approx(figs[0]["rmse"]["theta_rad"], rel=1e-9)


def test_heading_rmse_comes_first(capsys):
    sc = load_scenario("circle").with_changes(duration_s=2.0)
    m = scenario_metrics(sc, run(sc, plant="analytic"))
    assert next(iter(m["rmse"])) == "theta_rad"
    assert main(["circle", "--plant", "analytic", "--duration", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[0] == "theta" and lines[2].startswith("  RMSE [rad")


# ---------------------------------------------------------------------- model mismatch


def test_controller_model_table(tmp_path):
    sc = load_scenario("heavy_payload_mismatch")
    assert sc.params.chassis_mass_kg == 40.0
    assert sc.controller_params.chassis_mass_kg == 15.0
    tables = {"parameters": {"chassis_mass_kg": 20.0},
              "controller_model": {"drive": {"resistance_ohm": 0.8},
                                   "right": {"resistance_ohm": 0.9}}}
    s2 = _scenario(HAIRPIN, duration_s=1.0, **tables)
    cp = s2.controller_params
    assert cp.chassis_mass_kg == 20.0                   # base "plant": the plant's, then ...
    assert (cp.right.resistance_ohm, cp.left.resistance_ohm) == (0.9, 0.8)   # side wins
    assert s2.params.right.resistance_ohm == 0.7424     # the plant keeps Table 2
    s3 = _scenario(HAIRPIN, duration_s=1.0, parameters={"chassis_mass_kg": 20.0},
                   controller_model={"base": "paper"})
    assert s3.controller_params.chassis_mass_kg == 15.0


@pytest.mark.parametrize("table, word", [
    ('[controller_model]\nbase = "guess"\n', "controller_model.base 'guess'"),
    ('[controller_model]\nmotor = 1\n', "unknown parameter 'motor'"),
    ('[controller_model]\nchassis_mass_kg = -1.0\n', "chassis_mass_kg"),
    ('[controller_model.right]\nresistance_ohm = 0.0\n', "resistance_ohm"),
    ('controller_model = 3\n', "controller_model"),
])
def test_bad_controller_model_exit_2_one_line(tmp_path, capsys, table, word):
    p = tmp_path / "bad.toml"
    text = ('mode = "tracking"\nduration_s = 1.0\n' + (table if table.startswith("controller")
                                                       else "")
            + '[reference]\ntype = "circle"\n[plant]\ntype = "analytic"\n'
            + ("" if table.startswith("controller") else table))
    p.write_text(text)
    assert main([str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err


def test_mismatch_scenario_tracks_on_the_twin():
    sc = load_scenario("heavy_payload_mismatch").with_changes(duration_s=10.0)
    m = scenario_metrics(sc, run(sc))
    assert m["tracking"] and m["steady_rmse"]["position_m"] < 2e-3
    assert m["max_wheel_slip_m_s"] < 0.02
