"""Calibration: the fit recovers a robot drawn ±20 % off nominal (unknown to it), its 95 %
intervals cover the truth, it says what a log cannot determine and why, and a held-out log
replayed with the fitted parameters matches.

Most logs come from the analytic plant (the model class the fit's least squares assume, so
the truth is known exactly and the tests are fast); the MuJoCo-twin tests fit logs of the
twin as ``fit`` does (refined on the twin), the held-out replay runs the MuJoCo twin, and
replays of logs cut from the middle of a run start from the logged state.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import ddwmr_twin as dt
from ddwmr_twin.calibration.fit import fit_log
from ddwmr_twin.calibration.logs import log_from_result
from ddwmr_twin.calibration.parameters import FIT_NAMES, value_of, with_values
from ddwmr_twin.calibration.replay import replay_log
from ddwmr_twin.calibration.report import fit_json
from ddwmr_twin.calibration.trials import drawn_robot, fit_target
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.io.resources import scenario_dir
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.sim.sensors import SensorConfig


def draw(seed: int):
    """A robot ±20 % off nominal (:func:`ddwmr_twin.calibration.trials.drawn_robot`)."""
    return drawn_robot(seed, spread=0.2)


def expected(truth, name: str) -> float:
    """What the fit should find (K_t, B_m: their products with η, η held at nominal)."""
    return fit_target(truth, name)


ZERO_ABS = {"coulomb_friction_nm": 2e-3, "input_delay_s": 2e-4}
"""A robot without dry friction or delay: the fit finds them at 0 (at their bound) or below
these (2e-3 N·m is 0.3 % of the motor torque of 1 A; 0.2 ms a tenth of a sample at 500 Hz)."""


def close(f, truth, n: str, *, rel: float) -> bool:
    """``n``'s estimate matches the truth within ``rel``, or, for a truth of 0 (no dry
    friction, no delay), is at its bound or below :data:`ZERO_ABS`."""
    v = expected(truth, n)
    if v == 0.0:
        return n in f.at_bound or f.estimate[n] <= ZERO_ABS[n.rpartition(".")[2]]
    return f.estimate[n] == pytest.approx(v, rel=rel)


def excitation(duration_s: float):
    data = tomllib.loads((scenario_dir() / "excitation.toml").read_text())
    data["duration_s"] = duration_s
    data["plant"] = {"type": "analytic"}
    return dt.scenario_from_dict(data, name="excitation")


def make_log(truth, *, duration_s: float, sensors: str | None = None, seed: int = 0,
             scenario=None, plant: str = "analytic") -> RobotLog:
    sc = scenario if scenario is not None else excitation(duration_s)
    if sensors:
        sc = sc.with_changes(extra={**sc.extra,
                                    "sensors": SensorConfig.preset(sensors, seed=seed)})
    return log_from_result(dt.run(sc, plant=plant, params=truth, duration_s=duration_s))


def without(log: RobotLog, *, currents: bool = False, pose: bool = False) -> RobotLog:
    return RobotLog(time_s=log.time_s, voltage_v=log.voltage_v,
                    wheel_speed_rad_s=log.wheel_speed_rad_s,
                    current_a=None if currents else log.current_a,
                    pose=None if pose else log.pose)


NOISELESS_REL = 8e-6
"""A noiseless log of the model class the fit assumes: what is left is where the optimiser
stops (measured on 10 s logs of the robots of seeds 1, 2 and 5: worst 2.7e-6 relative, K_t·η;
the bound is 3 times that, well within the 1e-4 a noiseless fit must meet)."""


@pytest.mark.parametrize("seed", [1, 2])
def test_noiseless_log_each_identifiable_parameter_within_8e_6(seed):
    truth = draw(seed)
    f = fit_log(make_log(truth, duration_s=10.0))
    none = {"right.coulomb_friction_nm", "left.coulomb_friction_nm", "input_delay_s"}
    assert set(f.free) == set(FIT_NAMES) - {"chassis_mass_kg"} - none
    for n in none:        # the robot has neither dry friction nor delay: held at 0, said so
        assert value_of(f.params, n) == 0.0 and "held at 0" in f.held[n], n
    assert "chassis_mass_kg" in f.held and "torque-to-inertia" in f.held["chassis_mass_kg"]
    for n in f.free:
        assert close(f, truth, n, rel=NOISELESS_REL), n
    combos = {c["name"]: c["value"] for c in f.combinations}
    for side in ("right", "left"):
        d = truth.side(side)
        name = f"{side}.torque_constant_nm_per_a · {side}.gear_efficiency"
        assert combos[name] == pytest.approx(d.torque_constant_nm_per_a * d.gear_efficiency,
                                             rel=NOISELESS_REL)
    # instantaneous speeds: no averaging window (measured |window| 3.1e-10 s)
    assert abs(f.window_s) < 9e-10
    assert not f.poorly_determined


def test_realistic_sensors_within_5_percent_and_intervals_cover_90_percent_of_20_trials():
    """20 robots, each through its own seeded sensor chain (4096-count encoders, current
    noise, pose fixes at 100 Hz, one period of latency), 6 s logs."""
    covered: dict[str, list[bool]] = {}
    for k in range(20):
        truth = draw(1000 + k)
        f = fit_log(make_log(truth, duration_s=6.0, sensors="realistic", seed=k))
        for n in f.free:
            v = expected(truth, n)
            assert close(f, truth, n, rel=0.05), (k, n, f.estimate[n], v)
            lo, hi = f.interval_95[n]
            covered.setdefault(n, []).append(lo <= v <= hi)
        # speeds from encoder counts over one sample: the fit finds that window
        assert f.window_s == pytest.approx(f.log.sample_interval_s, rel=0.1)
    pooled = np.mean([c for cs in covered.values() for c in cs])
    assert pooled >= 0.90, pooled
    # and no parameter is off systematically (a fair 95 % interval misses 5 of 20 with
    # probability 1.6 %)
    # (over the parameters fitted in most trials: a delay found in one trial of twenty, 31 µs
    # on a robot without one, is no systematic offset)
    assert min(sum(cs) for cs in covered.values() if len(cs) >= 15) >= 15, covered


def test_mujoco_twin_noiseless_log_refined_fit_within_4_8e_6():
    """A noiseless log of the MuJoCo twin: the analytic model lacks the twin's compliant
    contacts, centre-of-mass offset and per-step motor update, so its own fit is off (R_a by
    up to ~4 %: the current is small beside u/R_a, and R_a rests on u − K_e ω); refined on
    the twin (indirect inference), the twin is the model and every identifiable parameter
    comes back to where the refinement stops (measured at RK4, 2 ms: worst 1.6e-6 relative,
    R_a; the bound is 3 times that, within the 1e-4 a noiseless fit must meet)."""
    from ddwmr_twin.calibration.refine import fit_twin

    truth = draw(21)
    log = make_log(truth, duration_s=6.0, scenario=excitation(6.0), plant="mujoco")
    f = fit_twin(log)
    assert f.refinement is not None and f.refinement["steps"] >= 2
    assert f.refinement["accepted"] and f.refinement["reason"] is None
    for n in f.free:
        assert close(f, truth, n, rel=4.8e-6), n
    # the twin with the refined parameters reproduces the log's currents and speeds better
    # than the analytic model can at its own optimum
    for s in ("current_right_a", "wheel_speed_left_rad_s"):
        assert f.refinement["twin_residual_rms"][s] < f.residual_rms[s]["fit"], s


def test_mujoco_twin_log_with_jittered_time_stamps_refined_within_2_percent():
    """Time stamps off by up to ±0.2 ms (a tenth of the sample interval; the samples stay
    those of the uniform run): the analytic fit takes the stamps as they are, the twin logs
    of the refinement are uniform and consistent in themselves, and the refinement still
    brings every parameter within 2 % (measured: worst 1.2 %, B_m of the left motor: the
    stamps' error is a real misfit)."""
    from ddwmr_twin.calibration.refine import fit_twin

    truth = draw(31)
    log = make_log(truth, duration_s=4.0, scenario=excitation(4.0), plant="mujoco")
    rng = np.random.default_rng(0)
    t = log.time_s + 5.0 + np.concatenate([[0.0], rng.uniform(-2e-4, 2e-4,
                                                              log.n_samples - 1)])
    f = fit_twin(dataclasses.replace(log, time_s=t))
    for n in f.free:
        assert close(f, truth, n, rel=0.02), n


def test_mujoco_twin_realistic_logs_within_5_percent_and_intervals_cover():
    """10 robots on the MuJoCo twin through their own seeded realistic sensor chains, 6 s
    logs, fitted as ``fit`` does (refined on the twin): every estimate within 5 %, the 95 %
    intervals cover the truth in ≥ 90 % of all cases, and no parameter is missed in more
    than 3 of 10 (a fair 95 % interval misses 4 or more of 10 with probability 0.1 %)."""
    from ddwmr_twin.calibration.refine import fit_twin

    covered: dict[str, list[bool]] = {}
    for k in range(10):
        truth = draw(2000 + k)
        log = make_log(truth, duration_s=6.0, sensors="realistic", seed=k,
                       scenario=excitation(6.0), plant="mujoco")
        f = fit_twin(log)
        for n in f.free:
            v = expected(truth, n)
            assert close(f, truth, n, rel=0.05), (k, n, f.estimate[n], v)
            lo, hi = f.interval_95[n]
            covered.setdefault(n, []).append(lo <= v <= hi)
    pooled = np.mean([c for cs in covered.values() for c in cs])
    assert pooled >= 0.90, (pooled, covered)
    assert min(sum(cs) for cs in covered.values() if len(cs) >= 7) >= 7, covered


def test_without_currents_resistance_is_held_and_the_combinations_are_right():
    truth = draw(3)
    f = fit_log(without(make_log(truth, duration_s=10.0), currents=True))
    for side in ("right", "left"):
        assert f"{side}.resistance_ohm" in f.held
        assert "no currents" in f.held[f"{side}.resistance_ohm"]
    combos = {c["name"]: c["value"] for c in f.combinations}
    # noiseless (measured worst: L/R 8.3e-7, K_t/(R m) 2.6e-6, K_e 4.2e-7 relative)
    for side in ("right", "left"):
        d = truth.side(side)
        assert combos[f"{side}.inductance_h / {side}.resistance_ohm"] == pytest.approx(
            d.inductance_h / d.resistance_ohm, rel=2.5e-6)
        kt = expected(truth, f"{side}.torque_constant_nm_per_a")
        # both the current scale and the force scale are open: K_t·η over R_a and the mass
        name = f"{side}.torque_constant_nm_per_a / ({side}.resistance_ohm · chassis_mass_kg)"
        assert combos[name] == pytest.approx(kt / (d.resistance_ohm * truth.chassis_mass_kg),
                                             rel=NOISELESS_REL)
        assert f.estimate[f"{side}.back_emf_constant_vs"] == pytest.approx(d.ke_vs, rel=1.3e-6)


def test_without_pose_geometry_is_held_and_the_combinations_are_right():
    truth = draw(4)
    f = fit_log(without(make_log(truth, duration_s=10.0), pose=True))
    assert {"half_track_m", "left.wheel_radius_m", "chassis_mass_kg"} <= set(f.held)
    assert "no pose" in f.held["half_track_m"]
    combos = {c["name"]: c["value"] for c in f.combinations}
    j, m, w = (truth.chassis_yaw_inertia_kgm2, truth.chassis_mass_kg, truth.half_track_m)
    rl = truth.left.wheel_radius_m
    # J/(m W²) is what the wheel speeds see of the yaw inertia, up to the wheels' own mass
    # and inertia (measured 2.5e-4 relative; the force scale K_t/(r² m) likewise 3.1e-4)
    assert combos["chassis_yaw_inertia_kgm2 / (half_track_m^2 · chassis_mass_kg)"] == \
        pytest.approx(j / (m * w * w), rel=7.5e-4)
    kt = expected(truth, "right.torque_constant_nm_per_a")
    assert combos["right.torque_constant_nm_per_a / (left.wheel_radius_m^2 · chassis_mass_kg)"] \
        == pytest.approx(kt / (rl * rl * m), rel=9e-4)
    assert combos["right.wheel_radius_m / left.wheel_radius_m"] == pytest.approx(
        truth.right.wheel_radius_m / rl, rel=3e-5)                  # measured 1.0e-5
    # the electrical equation alone determines these, linear in them: rounding only
    # (measured 8.2e-12; 1e-10 for another platform's LAPACK)
    for n in ("right.resistance_ohm", "left.inductance_h", "right.back_emf_constant_vs"):
        assert close(f, truth, n, rel=1e-10), n


def test_fix_sets_a_value_and_makes_the_mass_scale_identifiable():
    truth = with_values(draw(5), {"chassis_mass_kg": 18.0})
    log = make_log(truth, duration_s=10.0)
    f = fit_log(log, fix=("chassis_mass_kg=18",))
    assert f.fixed == ("chassis_mass_kg",) and "chassis_mass_kg" not in f.held
    for n in ("right.torque_constant_nm_per_a", "chassis_yaw_inertia_kgm2"):
        assert close(f, truth, n, rel=6.5e-6), n                    # measured 2.2e-6
    # a wrong mass carries into the whole force scale, as the combinations say (up to the
    # wheels' mass and inertia, which the held 15 kg does not scale: measured 1.65 %)
    g = fit_log(log)
    assert g.estimate["chassis_yaw_inertia_kgm2"] == pytest.approx(
        truth.chassis_yaw_inertia_kgm2 * 15.0 / 18.0, rel=0.049)
    h = fit_log(log, fix=("resistance_ohm", "chassis_mass_kg=18"))
    assert {"right.resistance_ohm", "left.resistance_ohm"} <= set(h.fixed)
    with pytest.raises(ParameterError, match=r"unknown parameter 'resistance'.*accepted"):
        fit_log(log, fix=("resistance=1",))
    with pytest.raises(ParameterError, match="is not a number"):
        fit_log(log, fix=("half_track_m=wide",))


def test_a_straight_run_does_not_determine_yaw_inertia_and_half_track():
    sc = excitation(8.0)
    u = sc.voltage_profile.voltage_v
    from ddwmr_twin.sim.voltage import VoltageSeries

    sc = sc.with_changes(voltage_profile=VoltageSeries(sc.voltage_profile.time_s,
                                                       np.column_stack([u[:, 0], u[:, 0]])))
    f = fit_log(make_log(PAPER_PARAMS, duration_s=8.0, scenario=sc))
    # not fitted: held at their start, and said why
    for n in ("half_track_m", "chassis_yaw_inertia_kgm2"):
        assert n not in f.free and "does not determine" in f.held[n], n
    data = json.loads(json.dumps(fit_json(f), allow_nan=True))
    assert data["status"]["chassis_yaw_inertia_kgm2"].startswith("held: the log does not")


def test_fit_cli_json_layout_toml_round_trip_and_determinism(tmp_path):
    truth = draw(6)
    from ddwmr_twin.io.log_csv import write_csv_log

    write_csv_log(make_log(truth, duration_s=4.0, sensors="realistic"), tmp_path / "log.csv")
    args = [sys.executable, "-m", "ddwmr_twin", "fit", "log.csv", "--fix",
            "supply_voltage_v=12", "--json", "fit.json", "--toml", "fit.toml"]
    out = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "95 % interval" in out.stdout and "held [1]" in out.stdout
    first = (tmp_path / "fit.json").read_text()
    data = json.loads(first)
    assert set(data["parameters"]) == set(dt.RobotParams.__dataclass_fields__)
    for side in ("right", "left"):
        assert set(data["parameters"][side]) == set(dt.DriveParams.__dataclass_fields__)
    assert set(data["parameters"]["contact"]) == set(dt.ContactParams.__dataclass_fields__)
    assert data["parameters"]["supply_voltage_v"] == 12.0
    assert data["status"]["right"]["resistance_ohm"] == "fitted"
    ref = data["refinement"]                    # refined on the MuJoCo twin (the default)
    assert ref["plant"] == "mujoco" and ref["steps"] >= 2
    assert set(ref["correction_relative"]) == set(data["units"])
    assert set(ref["twin_residual_rms"]) == set(data["residual_rms"])
    assert "refined on the mujoco twin" in out.stdout
    assert data["status"]["chassis_mass_kg"].startswith("held: only torque-to-inertia")
    assert data["status"]["right"]["gear_ratio"] == "held (not fitted)"
    assert set(data["intervals_95"]["right"]) == {
        "resistance_ohm", "inductance_h", "back_emf_constant_vs", "torque_constant_nm_per_a",
        "viscous_friction_nms", "wheel_radius_m"}
    assert set(data["residual_rms"]) == {"wheel_speed_right_rad_s", "wheel_speed_left_rad_s",
                                         "current_right_a", "current_left_a", "x_m", "y_m",
                                         "theta_rad"}
    table = tomllib.loads((tmp_path / "fit.toml").read_text())["parameters"]
    loaded = PAPER_PARAMS.with_overrides(table)
    for n in FIT_NAMES:                 # the TOML holds the JSON's values exactly
        side, _, key = n.rpartition(".")
        assert value_of(loaded, n) == (data["parameters"][side][key] if side
                                       else data["parameters"][key])
    sc = dt.load_scenario("eight").with_changes(params=loaded)
    assert dt.run(sc, plant="analytic", duration_s=1.0).n_samples == 501
    out = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert out.returncode == 0
    again = json.loads((tmp_path / "fit.json").read_text())
    first_data = json.loads(first)
    for d in (again, first_data):
        d.pop("wall_time_s")
        d["refinement"].pop("wall_time_s")
    assert again == first_data                  # same log, same fit, bit for bit


def test_held_out_closed_loop_log_replayed_on_the_mujoco_twin():
    """Fit (as ``fit`` does: refined on the twin) on an excitation log of a drawn robot
    (MuJoCo twin, realistic sensors); replay a closed-loop log of the same robot (the eight,
    ideal sensors) on the MuJoCo twin."""
    from ddwmr_twin.calibration.refine import fit_twin

    truth = draw(7)
    f = fit_twin(make_log(truth, duration_s=10.0, sensors="realistic", seed=7,
                         scenario=excitation(10.0), plant="mujoco"))
    held_out = make_log(truth, duration_s=10.0, scenario=dt.load_scenario("eight"),
                        plant="mujoco")
    rep = replay_log(held_out, nominal=PAPER_PARAMS, fitted=f.params, plant="mujoco")
    for side in ("right", "left"):
        name = f"wheel_speed_{side}_rad_s"
        fitted = rep.differences["fitted"][name]["rms_percent_of_peak"]
        nominal = rep.differences["nominal"][name]["rms_percent_of_peak"]
        assert fitted <= 2.0, (side, fitted, nominal)
        assert nominal > 2.0 * fitted, (side, fitted, nominal)
    assert rep.starts_at_rest


def test_lifted_simulation_equals_the_plain_recursion_also_jittered():
    from ddwmr_twin.calibration.simulate import discrete_zoh, simulate_zoh
    from ddwmr_twin.model.linear_model import state_matrices

    a, b, _ = state_matrices(draw(8))
    rng = np.random.default_rng(0)
    for jitter in (0.0, 2e-4):
        t = 0.002 * np.arange(700) + np.concatenate(
            [[0.0], rng.uniform(-jitter, jitter, 699)])
        u = rng.normal(size=(700, 2))
        x0 = np.array([0.3, -2.0, 0.1, 4.0])
        x = simulate_zoh(a, b, t, u, x0)
        ref = [x0]
        for k in range(699):
            phi, gam = discrete_zoh(a, b, t[k + 1] - t[k])
            ref.append(phi @ ref[-1] + gam @ u[k])
        np.testing.assert_allclose(x, np.array(ref), rtol=0, atol=1e-9)


def test_speed_window_is_the_mean_over_the_window():
    """Exact for a cubic angle (the Hermite interpolant's order); w → 0 gives the speed."""
    from ddwmr_twin.calibration.model import _window_mean

    t = 0.002 * np.arange(200)
    angle = 3.0 * t**3 - t**2 + 5.0 * t
    speed = 9.0 * t**2 - 2.0 * t + 5.0
    for w in (1e-13, 0.0007, 0.002, 0.0051, -0.0013):
        got = _window_mean(t, angle, speed, w)
        # (φ(t) − φ(t − w))/w of the cubic, expanded (no cancellation)
        want = 9.0 * t**2 - 9.0 * t * w + 3.0 * w**2 - 2.0 * t + w + 5.0
        inside = (t - w >= t[0]) & (t - w <= t[-1])
        np.testing.assert_allclose(got[inside], want[inside], rtol=1e-9, atol=1e-9)


def test_fit_and_replay_recordings_and_replay_bad_input(tmp_path):
    from rerun.chunk import RrdReader

    from ddwmr_twin.io.log_csv import write_csv_log

    truth = draw(9)
    write_csv_log(make_log(truth, duration_s=2.0, sensors="realistic"), tmp_path / "a.csv")
    run = [sys.executable, "-m", "ddwmr_twin"]
    # an analytic-plant log: the analytic fit alone (no refinement on the MuJoCo twin)
    out = subprocess.run([*run, "fit", "a.csv", "--twin", "none", "--toml", "f.toml",
                          "--record", "f.rrd", "--quiet"], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr
    out = subprocess.run([*run, "replay", "a.csv", "--params", "f.toml", "--plant", "analytic",
                          "--record", "r.rrd", "--json", "r.json"], capture_output=True,
                         text=True, cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "fitted RMS" in out.stdout and "% )" not in out.stdout
    data = json.loads((tmp_path / "r.json").read_text())
    assert set(data["runs"]) == {"nominal", "fitted"} and data["plant"] == "analytic"
    assert data["runs"]["fitted"]["differences"]["wheel_speed_right_rad_s"][
        "rms_percent_of_peak"] < data["runs"]["nominal"]["differences"][
        "wheel_speed_right_rad_s"]["rms_percent_of_peak"]
    for rrd, wanted in (("f.rrd", {"/fit/wheel_speed_right_rad_s/log",
                                   "/fit/wheel_speed_right_rad_s/fitted",
                                   "/fit/residual/theta_rad", "/info/fit"}),
                        ("r.rrd", {"/replay/current_left_a/log",
                                   "/replay/current_left_a/twin_fitted",
                                   "/replay/error/x_m/twin_nominal", "/info/replay",
                                   "/top/log/path"})):
        paths = {str(ch.entity_path) for ch in RrdReader(str(tmp_path / rrd)).stream()}
        assert wanted <= paths, wanted - paths
    bad = tmp_path / "bad.toml"
    bad.write_text("[parameters]\nsupply_voltage_v = 3.0\n")
    out = subprocess.run([*run, "replay", "a.csv", "--params", "bad.toml", "--json", "x.json"],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert out.returncode == 2 and "beyond the supply of ±3 V" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.json").exists()


def cut(log: RobotLog, a: int, b: int, *, currents: bool = True) -> RobotLog:
    """Rows a … b − 1 of ``log`` (its own time origin kept: a replay takes the first row's)."""
    return RobotLog(time_s=log.time_s[a:b], voltage_v=log.voltage_v[a:b],
                    wheel_speed_rad_s=log.wheel_speed_rad_s[a:b],
                    current_a=log.current_a[a:b] if currents else None, pose=log.pose[a:b])


def moving_row(log: RobotLog, after: int, *, speed_rad_s: float) -> int:
    """The first row from ``after`` on where both wheels turn faster than ``speed_rad_s``."""
    fast = np.all(np.abs(log.wheel_speed_rad_s) > speed_rad_s, axis=1)
    return after + int(np.argmax(fast[after:]))


def speed_error_percent(log: RobotLog, result, k: int) -> float:
    """RMS of twin − log wheel speed ``k`` in % of the log's peak."""
    w = np.interp(log.time_s - log.time_s[0], result.time_s, result.wheel_speed_rad_s[:, k])
    m = log.wheel_speed_rad_s[:, k]
    return 100.0 * float(np.sqrt(np.mean((w - m) ** 2)) / np.max(np.abs(m)))


def test_replay_starts_from_the_logged_state_analytic_plant_exactly():
    """A log cut from the middle of an analytic-plant run (moving, currents flowing) replays
    on the analytic plant to rounding: the plant is exact and its whole state (pose, motor
    speeds, currents) is in the log's first row. Without currents the twin starts at the
    steady current of the first voltage and speed (wrong by the current's transient, which
    decays with L/R = 23 ms): closer to the log than a start at rest."""
    truth = draw(11)
    log = make_log(truth, duration_s=6.0)
    a = moving_row(log, 1000, speed_rad_s=1.0)
    part = cut(log, a, a + 1000)
    rep = replay_log(part, nominal=truth, plant="analytic")
    assert not rep.starts_at_rest
    d = rep.differences["nominal"]
    for name in ("wheel_speed_right_rad_s", "wheel_speed_left_rad_s"):
        assert d[name]["max"] < 1e-9 * rep.peak[name], (name, d[name])
    assert d["position_m"]["max"] < 1e-9 and d["theta_rad"]["max"] < 1e-9
    steady = replay_log(cut(log, a, a + 1000, currents=False), nominal=truth,
                        plant="analytic").runs["nominal"]
    still = dataclasses.replace(part, wheel_speed_rad_s=np.zeros_like(part.wheel_speed_rad_s),
                                current_a=np.zeros_like(part.current_a))
    at_rest = replay_log(still, nominal=truth, plant="analytic").runs["nominal"]
    for k in (0, 1):
        assert speed_error_percent(part, steady, k) < speed_error_percent(part, at_rest, k)


def test_replay_of_a_log_cut_from_a_mujoco_run_follows_it():
    """A log cut from the middle of a MuJoCo-twin run (the eight, closed loop, moving)
    replayed open loop on the twin with the same parameters: the log holds the pose, wheel
    speeds and currents, not the contacts' state (penetration, the tyres' creep of a few
    mm/s, chassis pitch), which settles within a few contact time constants (5 ms); so the
    wheel-speed RMS error stays below 0.5 % of the peak, against several per cent (the
    speeds themselves) for a start at rest."""
    truth = draw(12)
    log = make_log(truth, duration_s=8.0, scenario=dt.load_scenario("eight"),
                   plant="mujoco")
    a = moving_row(log, 2000, speed_rad_s=0.5)
    part = cut(log, a, a + 1500)
    rep = replay_log(part, nominal=truth, plant="mujoco")
    still = dataclasses.replace(part, wheel_speed_rad_s=np.zeros_like(part.wheel_speed_rad_s),
                                current_a=np.zeros_like(part.current_a))
    at_rest = replay_log(still, nominal=truth, plant="mujoco").runs["nominal"]
    for k, side in enumerate(("right", "left")):
        err = rep.differences["nominal"][f"wheel_speed_{side}_rad_s"]["rms_percent_of_peak"]
        assert err < 0.5, (side, err)
        assert speed_error_percent(part, at_rest, k) > 10.0 * err, side


@pytest.mark.parametrize("actuator", ["plugin", "python", "native"])
def test_mujoco_plant_starts_in_motion(actuator):
    """set_motion: the wheels at the given speeds, the chassis rolling without slip with
    them (ν = (r_R ω_R + r_L ω_L)/2, ω = (r_R ω_R − r_L ω_L)/(2W), here at a heading of
    1 rad), the motor layer's currents set; the analytic plant the same."""
    from ddwmr_twin.plants.analytic import AnalyticPlant
    from ddwmr_twin.plants.base import Motion, Pose, rolling_velocity
    from ddwmr_twin.plants.mujoco.plant import MujocoPlant

    truth = draw(13)
    motion = Motion(4.0, 2.5, 0.7, -0.3)
    nu, om = rolling_velocity(motion, radius_m=(truth.right.wheel_radius_m,
                                                truth.left.wheel_radius_m),
                              half_track_m=truth.half_track_m)
    assert nu == pytest.approx(0.5 * (4.0 * truth.right.wheel_radius_m
                                      + 2.5 * truth.left.wheel_radius_m), rel=1e-15)
    for plant in (MujocoPlant(truth, actuator=actuator), AnalyticPlant(truth)):
        plant.reset(Pose(0.5, -0.2, 1.0))
        plant.set_motion(motion)
        r = plant.read()
        assert (r.wheel_speed_right_rad_s, r.wheel_speed_left_rad_s) == pytest.approx(
            (4.0, 2.5), rel=1e-12)
        assert (r.current_right_a, r.current_left_a) == pytest.approx((0.7, -0.3), rel=1e-12)
        assert plant.body_velocity() == pytest.approx((nu, om), rel=1e-12)
        assert (r.x_m, r.y_m, r.theta_rad) == pytest.approx((0.5, -0.2, 1.0), abs=1e-12)


def test_a_moving_start_is_part_of_a_scenario_fingerprint():
    """Journals key on the scenario's fingerprint: a moving start changes it (a different
    simulation); a start at rest leaves the field out, as before the field existed."""
    from ddwmr_twin.plants.base import Motion
    from ddwmr_twin.studies.journal import scenario_fingerprint

    sc = dt.load_scenario("eight")
    moving = sc.with_changes(initial_motion=Motion(1.0, 1.0, 0.1, 0.1))
    assert scenario_fingerprint(moving) != scenario_fingerprint(sc)


def test_a_refinement_that_replays_the_log_worse_is_refused_and_the_analytic_fit_kept():
    """The acceptance test of the refinement, driven both ways on one real twin replay: with
    the analytic fit's own residual as the yardstick the refinement is taken; told that the
    analytic values replayed the log 1000 times better (weighted), it is refused, the
    parameters stay the analytic fit's and the reason is said."""
    from ddwmr_twin.calibration import refine

    truth = draw(22)
    log = make_log(truth, duration_s=3.0, scenario=excitation(3.0), plant="mujoco")
    analytic = refine.fit_log(log)
    taken = refine.refine_on_twin(analytic)
    assert taken.refinement["accepted"]
    rms = taken.refinement["twin_residual_rms"]
    better = {k: v * 1e-3 ** 0.5 for k, v in rms.items()}   # weighted criterion / 1000
    assert refine._refusal(converged=True, steps=2, sigma=analytic.sigma, analytic=[better],
                           refined=[rms], held_out=False).startswith(
                               "the twin replays the log worse")
    assert "not reached in 4 steps" in refine._refusal(
        converged=False, steps=4, sigma=analytic.sigma, analytic=[rms], refined=[rms],
        held_out=False)
    assert refine._refusal(converged=True, steps=2, sigma=analytic.sigma, analytic=[rms],
                           refined=[rms], held_out=False) is None


def test_refused_refinement_keeps_the_analytic_values(monkeypatch):
    """When the acceptance test refuses, the written parameters and intervals are the
    analytic fit's, bit for bit, and ``refinement`` says accepted = false with the reason."""
    from ddwmr_twin.calibration import refine

    truth = draw(23)
    log = make_log(truth, duration_s=3.0, scenario=excitation(3.0), plant="mujoco")
    analytic = refine.fit_log(log)
    monkeypatch.setattr(refine, "_refusal", lambda **kw: "refused for the test")
    kept = refine.refine_on_twin(analytic)
    assert kept.refinement["accepted"] is False
    assert kept.refinement["reason"] == "refused for the test"
    assert kept.estimate == analytic.estimate and kept.params == analytic.params
    assert kept.interval_95 == analytic.interval_95
