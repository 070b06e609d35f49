"""Verdicts you can trust: the whole-run tracking test, the run warnings (each fires on a case
built to trip it and stays silent on the paper's circle and eight), no turning on the spot at
a resting goal, the heading scored modulo the direction of travel, and any control rate the
design allows."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ddwmr_twin import load_scenario, run, scenario_metrics
from ddwmr_twin.cli.main import main
from ddwmr_twin.controllers.config import min_rate_hz
from ddwmr_twin.io.resources import scenario_dir
from ddwmr_twin.model.names import DEFAULT_TIMESTEP_S
from ddwmr_twin.sim import diagnostics
from ddwmr_twin.sim.metrics import TRACKING_ERROR_PATH_FRACTION, wrap_angle
from ddwmr_twin.sim.scenario import physics_timestep_s, scenario_from_dict

DASH = {"type": "spline", "times_s": [0.0, 3.0, 4.0, 8.0],
        "waypoints_m": [[0.0, 0.0], [0.8, 0.0], [4.0, 0.0], [4.5, 0.3]]}
"""A dash of 3.2 m in 1 s (beyond the 1.25 m/s the supply allows), then rest at (4.5, 0.3)."""
HEAVY = {"chassis_mass_kg": 47.0, "chassis_yaw_inertia_kgm2": 1.5}
"""3× Table 2's 16 kg, the 32 kg of payload spread over the chassis (yaw inertia 1.5 kg·m²)."""


def _circle(**tables) -> dict:
    d = tomllib.loads((scenario_dir() / "circle.toml").read_text(encoding="utf-8"))
    d.update(tables)
    return d


def _write(tmp_path: Path, name: str, table: dict) -> Path:
    """``table`` as a scenario file (only plain values: numbers, strings, lists, tables)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines = [f"{k} = {value(v)}" for k, v in table.items() if not isinstance(v, dict)]
    for k, v in table.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {value(vv)}" for kk, vv in v.items()]
    path = tmp_path / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ------------------------------------------------------------------------- whole-run verdict

def test_dash_then_rest_lost_the_path_and_says_when(tmp_path, capsys):
    sc = _write(tmp_path, "dash", {"name": "dash", "mode": "tracking", "duration_s": 20.0,
                                   "reference": DASH})
    js = tmp_path / "dash.json"
    assert main([str(sc), "--json", str(js)]) == 1
    out, err = capsys.readouterr()
    m = json.loads(js.read_text())
    v = m["verdict"]
    # it comes back: the final error alone (4 mm measured) would have said "tracking"
    assert m["final_error"]["position_m"] < m["max_final_error_m"]
    assert m["tracking"] is False and v["failed"] == ["max_tracking_error"]
    # the default limit: 10 % of the path's size, the diagonal of the reference's box
    t = np.arange(0.0, 20.0 + 1e-9, 1.0 / 500.0)
    x, y, *_ = load_scenario(str(sc)).reference.evaluate(t)
    size = math.hypot(np.ptp(x), np.ptp(y))
    assert v["max_tracking_error_limit_m"] == pytest.approx(TRACKING_ERROR_PATH_FRACTION * size)
    assert v["max_tracking_error_m"] > 2.0         # 3.47 m behind the dash (measured)
    assert 5.0 <= v["max_tracking_error_time_s"] < 8.0   # after the settling time, in the dash
    when = f"at t = {v['max_tracking_error_time_s']:.3f} s"
    assert when in err and "max_tracking_error_m" in err
    assert "tracking: NO (lost the path during the run)" in out
    assert [w["kind"] for w in m["warnings"]] == ["reference_too_fast"]


def test_a_tight_max_tracking_error_fails_the_paper_circle(tmp_path):
    sc = _write(tmp_path, "tight", _circle(metrics={"settling_time_s": 5.0,
                                                    "max_tracking_error_m": 1e-5}))
    js = tmp_path / "t.json"
    assert main([str(sc), "--json", str(js), "--quiet"]) == 1
    v = json.loads(js.read_text())["verdict"]
    assert v["limit_source"] == "metrics.max_tracking_error_m"
    assert v["max_tracking_error_m"] > 1e-5        # 31.7 µm after 5 s (measured)


def test_a_bad_max_tracking_error_is_exit_2(tmp_path, capsys):
    sc = _write(tmp_path, "bad", _circle(metrics={"max_tracking_error_m": -1.0}))
    assert main([str(sc)]) == 2
    assert "metrics.max_tracking_error_m" in capsys.readouterr().err


@pytest.fixture(scope="module")
def paper_runs():
    out = {}
    for name in ("circle", "eight"):
        sc = load_scenario(name)
        out[name] = scenario_metrics(sc, run(sc))
    return out


@pytest.mark.parametrize("name", ["circle", "eight"])
def test_the_papers_runs_track_without_warnings(paper_runs, name):
    m = paper_runs[name]
    assert m["tracking"] is True and m["verdict"]["failed"] == []
    assert m["warnings"] == []


@pytest.mark.parametrize("name", ["circle", "eight"])
def test_the_papers_runs_exit_0_and_print_no_warning(name, capsys):
    assert main([name]) == 0
    out, _ = capsys.readouterr()
    assert "tracking: yes" in out and "warning" not in out


# ---------------------------------------------------------------------------------- warnings

def _warnings(table: dict) -> dict[str, dict]:
    sc = scenario_from_dict(table)
    return {w["kind"]: w for w in scenario_metrics(sc, run(sc))["warnings"]}


def _beyond(w: dict) -> bool:
    return w["value"] < w["limit"] if w["kind"] == "tipping" else w["value"] >= w["limit"]


def test_the_heavy_mismatch_chatters_and_slips():
    ws = _warnings(_circle(duration_s=2.0, parameters=HEAVY, controller_model={"base": "paper"}))
    # measured: 31 reversals/s from 0.73 s, 9.1 m/s of slip at 0.83 s; the design's
    # prediction misses 99 % of the change
    for kind in ("voltage_chatter", "wheel_slip", "model_mismatch"):
        assert kind in ws and _beyond(ws[kind]), ws
        assert 0.0 <= ws[kind]["time_s"] <= 2.0 and ws[kind]["hint"]


def test_the_built_in_mismatch_is_a_model_mismatch():
    sc = load_scenario("heavy_payload_mismatch").with_changes(duration_s=2.0)
    ws = {w["kind"]: w for w in scenario_metrics(sc, run(sc))["warnings"]}
    assert list(ws) == ["model_mismatch"] and ws["model_mismatch"]["value"] > 0.9  # 1.08


@pytest.mark.parametrize("kind, tables", [
    # a 12 V plant under a design for 24 V on a circle of 0.73 m/s: clipped 3.35 s at a stretch
    ("voltage_saturation", {"duration_s": 4.0, "reference": {"type": "circle", "period_s": 6.0},
                            "parameters": {"supply_voltage_v": 12.0},
                            "controller_model": {"base": "paper"}}),
    # the centre of mass 2 cm ahead of the axle, the design assumes 5 cm: the caster lifts
    ("tipping", {"duration_s": 1.0, "parameters": {"com_offset_m": 0.02},
                 "controller_model": {"base": "paper"}}),
    # the launch draws 5.3 A (measured) through a 3 A limit
    ("current_limit", {"duration_s": 1.0, "parameters": {"current_limit_a": 3.0}}),
    # 0.7 m in 3 s: 1.47 m/s of path speed, above the 1.254 m/s the supply allows
    ("reference_too_fast", {"duration_s": 1.0,
                            "reference": {"type": "circle", "period_s": 3.0}}),
])
def test_each_warning_fires_on_a_case_built_for_it(kind, tables):
    ws = _warnings(_circle(**tables))
    assert kind in ws and _beyond(ws[kind]), ws
    w = ws[kind]
    assert set(w) == {"kind", "time_s", "value", "limit", "unit", "hint"}
    assert 0.0 <= w["time_s"] <= tables["duration_s"]


def test_a_current_limit_above_the_runs_current_raises_nothing():
    # the other way of the current-limit check (the paper's runs have no limit to judge):
    # the launch draws 5.3 A, the limit is 8 A
    sc = scenario_from_dict(_circle(duration_s=1.0, parameters={"current_limit_a": 8.0}))
    r = run(sc)
    m = scenario_metrics(sc, r)
    assert 0.5 < diagnostics.run_figures(sc, r)["current_limit"].value < 0.999  # 0.66
    assert m["warnings"] == []


def test_the_reference_warning_names_the_top_speed_it_exceeds():
    w = _warnings(_circle(duration_s=1.0, reference={"type": "circle", "period_s": 3.0}))[
        "reference_too_fast"]
    speed = 2.0 * math.pi * 0.7 / 3.0                  # the path's own speed [m/s]
    omega = 2.0 * math.pi / 3.0                         # its yaw rate [rad/s]
    assert w["value"] == pytest.approx((speed + 0.2 * omega) / 1.254, rel=2e-3)


def test_every_check_has_a_documented_limit():
    doc = (Path(__file__).resolve().parents[1] / "docs" / "warnings.md").read_text()
    for kind, limit, unit, _ in diagnostics.CHECKS:
        row = next((ln for ln in doc.splitlines() if ln.startswith(f"| `{kind}`")), "")
        assert f"{limit:g}" in row and unit in row, (kind, row)


# ------------------------------------------------------------------ no spin at a resting goal

def _heavy_spline(**controller) -> dict:
    return {"name": "heavy_spline", "mode": "tracking", "duration_s": 6.0,
            "initial_pose": {"x_m": 0.0, "y_m": -0.05, "theta_rad": 0.3},
            "reference": {"type": "spline", "times_s": [0.0, 2.0, 3.5],
                          "waypoints_m": [[0.0, 0.0], [1.0, 0.3], [2.0, 0.0]]},
            "controller": controller,
            "parameters": {"chassis_mass_kg": 47.0, "chassis_yaw_inertia_kgm2": 1.05},
            "controller_model": {"base": "paper"}}


def test_a_heavy_spline_does_not_turn_on_the_spot_at_its_goal():
    # the 3x heavier robot lags, overshoots the goal by ~1 cm as the spline stops at 3.5 s;
    # before, it turned round on the spot toward the goal and back: 6.27 rad
    sc = scenario_from_dict(_heavy_spline())
    r = run(sc)
    after = r.time_s >= 3.5
    turned = float(np.ptp(r.theta_rad[after]))
    assert turned < 0.3, turned                        # 0.024 rad measured
    final = math.hypot(r.x_m[-1] - 2.0, r.y_m[-1])
    assert final < sc.controller.goal_radius_m          # it stopped near the goal (10 mm)


def test_with_reversing_allowed_it_backs_onto_the_goal_without_turning():
    sc = scenario_from_dict(_heavy_spline(allow_reverse=True))
    r = run(sc)
    after = r.time_s >= 3.5
    assert float(np.ptp(r.theta_rad[after])) < 0.3
    assert np.min(r.nu_ref_m_s[after]) < 0.0           # it did back up
    assert math.hypot(r.x_m[-1] - 2.0, r.y_m[-1]) < 0.005   # onto the goal (within 5 mm)


def test_heading_is_scored_modulo_the_direction_of_travel_when_reversing():
    sc = load_scenario(str(Path(__file__).resolve().parents[1] / "examples" /
                           "circle_facing_away.toml"))
    import dataclasses

    sc = sc.with_changes(controller=dataclasses.replace(sc.controller, allow_reverse=True))
    r = run(sc)
    m = scenario_metrics(sc, r)
    nose = np.abs(wrap_angle(r.theta_rad - r.theta_ref_rad))
    assert np.mean(nose) > 2.5                         # it drives the circle backwards
    assert m["rmse"]["theta_rad"] < 0.3                # 0.21 rad: its axis follows the path
    assert abs(m["final_error"]["theta_rad"]) < 0.01
    assert m["tracking"] and m["warnings"] == []


# ------------------------------------------------------------------------------ control rates

@pytest.mark.parametrize("rate_hz", [45.0, 60.0])
def test_45_and_60_hz_circles_run_and_track(rate_hz, tmp_path):
    sc = _write(tmp_path, f"circle{rate_hz:g}", _circle(controller={"rate_hz": rate_hz}))
    js = tmp_path / "m.json"
    assert main([str(sc), "--json", str(js), "--quiet"]) == 0
    m = json.loads(js.read_text())
    period = 1.0 / rate_hz
    assert m["tracking"] is True and m["control_rate_hz"] == rate_hz
    # the largest step not above the default (2 ms) that divides the period: 22.2 ms / 12,
    # 16.7 ms / 9
    assert m["physics_timestep_s"] == pytest.approx(period / math.ceil(period / DEFAULT_TIMESTEP_S))
    assert m["physics_timestep_s"] <= DEFAULT_TIMESTEP_S
    assert "period/" in m["physics_timestep_note"]


def test_a_step_that_divides_the_period_is_kept_as_given():
    assert physics_timestep_s(0.002, 2.5e-4) == 2.5e-4
    assert physics_timestep_s(1.0 / 45.0, 2.5e-4) == pytest.approx(1.0 / 45.0 / 89)
    assert physics_timestep_s(0.002, 0.01) == 0.002     # a step above the period: the period


def test_only_a_rate_below_the_design_minimum_is_refused(tmp_path, capsys):
    low = min_rate_hz((-5.0, -6.0, -50.0, -52.0, -80.0, -84.0, -120.0, -124.0))
    assert low == pytest.approx(124.0 / math.pi)       # 39.5 Hz
    sc = _write(tmp_path, "slow", _circle(controller={"rate_hz": 39.0}))
    assert main([str(sc)]) == 2
    err = capsys.readouterr().err
    assert "too slow" in err and f"{low:.4g} Hz" in err


# ------------------------------------------------------------------ a user's robot, its own limits

CAR = Path(__file__).parent / "data" / "car" / "car.xml"
CAR_CIRCLE = CAR.parent / "car_circle.toml"


def test_a_user_robots_verdict_bounds_scale_with_its_size():
    from ddwmr_twin.cli.robot import robot_option

    paper = load_scenario("circle")
    assert paper.metrics.max_final_error_m == 0.1            # the paper's, W = 0.2 m
    for sc in (load_scenario(CAR_CIRCLE), load_scenario("circle", robot=robot_option(str(CAR)))):
        w = sc.params.half_track_m                           # the car's 0.06 m
        assert sc.robot is not None and w < paper.params.half_track_m
        assert sc.metrics.max_final_error_m == pytest.approx(0.5 * w)
        # the resting goal's radius too: within its final bound (paper: 5 cm, bound 10 cm)
        assert sc.controller.goal_radius_m == pytest.approx(0.25 * w)
    assert paper.controller.goal_radius_m == 0.05
    d = tomllib.loads(CAR_CIRCLE.read_text(encoding="utf-8"))
    d["robot"]["model"] = str(CAR)
    d["metrics"]["max_final_error_m"] = 0.2                  # a bound the user gives is kept
    d["controller"]["goal_radius_m"] = 0.07
    sc = scenario_from_dict(d)
    assert sc.metrics.max_final_error_m == 0.2 and sc.controller.goal_radius_m == 0.07


def test_the_tipping_margin_counts_a_user_robots_wheel_damping():
    """MuJoCo's car has 0.03 N·m·s/rad of damping on each wheel joint: the drive force
    estimate must take it off the motors' torque, else it sees 61 m/s² (margin −2.91: the
    caster 'lifts') where the car accelerates at 6 m/s² and MuJoCo's caster keeps its load."""
    from ddwmr_twin.cli.robot import robot_option

    sc = load_scenario("circle", robot=robot_option(str(CAR))).with_changes(duration_s=1.0)
    assert sc.params.right.wheel_damping_nms > 0.0
    r = run(sc, capture_rate_hz=500.0)
    caster = r.trace.contact_names.index("caster")
    loaded = r.trace.contact_normal_force_n[r.trace.time_s > 0.01, caster]
    assert loaded.min() > 0.0                                # MuJoCo: it never lifts
    figs = diagnostics.run_figures(sc, r)
    assert figs["tipping"].value > 0.5                        # measured 0.648
    dt = float(r.time_s[1] - r.time_s[0])
    est = diagnostics._drive_acceleration(r, diagnostics._params(r, sc))
    actual = diagnostics._smoothed(np.diff(r.nu_m_s) / dt, dt)
    # the peak forward acceleration: 5.50 m/s² estimated, 6.04 m/s² in MuJoCo (contacts)
    assert est.max() == pytest.approx(actual.max(), rel=0.3)
    assert "tipping" not in {w["kind"] for w in scenario_metrics(sc, r)["warnings"]}
