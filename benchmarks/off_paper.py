"""Off the paper's set-ups: the figures of issue 10's cases, printed (docs/controller.md).

Cases (controller defaults, MuJoCo twin unless said):

1. resting ends: a 7-waypoint spline with a hairpin (at rest at 18 s, ideal sensors, both
   plants), an S-curve (at rest at 16 s) with realistic sensors, and the same with a 300 N
   push at 8 s: final position and heading errors, the yaw turned after the reference stopped,
   the fault figures (deviation from the fault-free run);
2. start headings on the circle: full-scale voltage reversals, the largest wheel slip, twin vs
   analytic;
3. the control rate on the circle, 1 kHz down to the lowest rate the poles allow (45 and 60 Hz
   among them: the physics step is chosen to divide the period; and one
   below it, refused);
4. a reference faster than the robot can go: the tracking flag;
5. the heading RRMSE of one circle run with θ0 written 0, 2π, −2π;
6. the built-in model-mismatch scenario;
7. splines that stop faster than the robot, so that it overshoots its resting goal (Table 2
   and a 3x heavier robot, with and without reversing): the yaw turned after the goal.

Usage: python benchmarks/off_paper.py [--cases 1,2,3,4,5,6,7]

It also runs against an older checkout (``PYTHONPATH=<old tree> python
benchmarks/off_paper.py``) for the figures before: what that version does not report prints as
n/a.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math

import numpy as np

from ddwmr_twin import compare_plants, load_scenario, run, scenario_metrics
from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.plants.base import Pose
from ddwmr_twin.sim.scenario import scenario_from_dict

HAIRPIN = {"type": "spline", "times_s": [0, 3, 6, 9, 12, 15, 18],
           "waypoints_m": [[0, 0], [1.2, 0], [2, 0.6], [2.2, 1.4], [1.6, 1.6], [1.4, 0.9],
                           [0.4, 1.0]]}
S_CURVE = {"type": "spline", "times_s": [0, 4, 8, 12, 16],
           "waypoints_m": [[0, 0], [1, 0.6], [2, 0], [3, -0.6], [4, 0]]}


def _user(reference, duration_s, **tables):
    return scenario_from_dict({"name": "user", "mode": "tracking", "duration_s": duration_s,
                               "reference": reference, **tables})


def _reversals(voltage: np.ndarray, supply: float) -> int:
    hi = 0.99 * supply
    a, b = voltage[:-1], voltage[1:]
    return int(np.sum(((a >= hi) & (b <= -hi)) | ((a <= -hi) & (b >= hi))))


def _slip(m: dict, r, sc) -> str:
    """The largest wheel slip [m/s]: the metric, or (a version without it) the largest
    |r·φ̇ − (ν ± W ω)| of the result, marked "implied"."""
    if m.get("max_wheel_slip_m_s") is not None:
        return f"{m['max_wheel_slip_m_s']:.4f} m/s"
    if r.plant != "mujoco":
        return "n/a"
    p = sc.params
    v = (r.nu_m_s + p.half_track_m * r.omega_rad_s, r.nu_m_s - p.half_track_m * r.omega_rad_s)
    implied = max(float(np.abs(r.wheel_speed_rad_s[:, k] * d.wheel_radius_m - v[k]).max())
                  for k, d in enumerate((p.right, p.left)))
    return f"{implied:.4f} m/s (implied)"


def resting_ends() -> None:
    print("1. resting ends (final errors against the last waypoint and the path's last heading)")
    push = [{"type": "push", "time_s": 8.0, "force_n": [300.0, 0.0], "duration_s": 0.1}]
    cases = [("hairpin, ideal", HAIRPIN, 25.0, {}, ("mujoco", "analytic")),
             ("S-curve, realistic", S_CURVE, 24.0, {"sensors": {"mode": "realistic"}},
              ("mujoco",)),
             ("S-curve, realistic, push 8 s", S_CURVE, 24.0,
              {"sensors": {"mode": "realistic"}, "faults": push}, ("mujoco",))]
    for label, ref, dur, tables, plants in cases:
        sc = _user(ref, dur, **tables)
        t_end = ref["times_s"][-1]
        for plant in plants:
            r = run(sc, plant=plant)
            m = scenario_metrics(sc, r)
            k = round(t_end * sc.controller.rate_hz)
            head = math.remainder(r.theta_rad[-1] - r.theta_ref_rad[-1], 2 * math.pi)
            print(f"   {label:<30} {plant:<8} final {m['final_error']['position_m'] * 1e3:5.2f} mm"
                  f", heading {head:+.4f} rad, yaw turned after the end "
                  f"{abs(r.theta_rad[-1] - r.theta_rad[k]):.4f} rad (max |ω| "
                  f"{np.abs(r.omega_rad_s[k:]).max():.3f} rad/s), θ RMSE after 5 s "
                  f"{m['steady_rmse']['theta_rad']:.4f} rad, slip {_slip(m, r, sc)}")
            for ev in m.get("faults", {}).get("events", []):
                print(f"   {'':<30} {ev['kind']} at {ev['time_s']:g} s: peak "
                      f"{ev['peak_position_error_m'] * 1e3:.1f} mm at {ev['peak_time_s']:.2f} s, "
                      f"heading {ev['peak_heading_error_rad']:.3f} rad, recovery "
                      f"{ev['recovery_time_s']} s "
                      f"({m['faults'].get('attribution', 'tracking error')})")


def start_headings() -> None:
    print("2. circle, start headings: reversals (±24 V in consecutive periods), slip, "
          "twin vs analytic")
    base = load_scenario("circle")
    for theta0 in (0.0, -math.pi / 2, math.pi, 2.5, -2.5):
        sc = base.with_changes(initial_pose=Pose(0.8, 0.0, theta0))
        twin, analytic, ag = compare_plants(sc)
        m = scenario_metrics(sc, twin)
        supply = sc.params.supply_voltage_v
        print(f"   θ0 = {theta0:+.3f} rad: reversals twin {_reversals(twin.voltage_v, supply)}, "
              f"analytic {_reversals(analytic.voltage_v, supply)}; max |u| "
              f"{m['max_abs_voltage_v']:.1f} V; max wheel slip {_slip(m, twin, sc)}; "
              f"twin vs analytic {ag['position_rms_m'] * 1e3:.2f} mm RMS, "
              f"{ag['position_max_m'] * 1e3:.2f} mm max; θ RMSE {m['rmse']['theta_rad']:.4f} rad")


def rates() -> None:
    print("3. circle vs control rate: θ RMSE [rad], RRMSE X / Y / θ [%], max |u|, "
          "saturated periods")
    base = load_scenario("circle")
    for hz in (1000.0, 500.0, 250.0, 200.0, 100.0, 60.0, 50.0, 45.0, 40.0, 25.0):
        try:
            sc = base.with_changes(controller=dataclasses.replace(base.controller, rate_hz=hz))
        except (ParameterError, ScenarioError) as exc:
            print(f"   {hz:6g} Hz: refused: {exc}")
            continue
        row = []
        for plant in ("mujoco", "analytic"):
            r = run(sc, plant=plant)
            m = scenario_metrics(sc, r)
            rr = m["rrmse_percent"]
            sat = float(np.mean(np.abs(r.voltage_v).max(axis=1) >= 0.999 * 24.0))
            row.append(f"{plant} {m['rmse']['theta_rad']:.4f} | {rr['x']:.2f} / {rr['y']:.2f} / "
                       f"{rr['theta']:.2f} | {m['max_abs_voltage_v']:.1f} V | {100 * sat:.2f} %")
        print(f"   {hz:6g} Hz: " + "   ".join(row))


def too_fast() -> None:
    print("4. a circle of 0.7 m in 3 s (1.47 m/s > the 24 V top speed)")
    sc = _user({"type": "circle", "period_s": 3.0}, 10.0,
               initial_pose={"x_m": 0.8, "y_m": 0.0, "theta_rad": 0.0})
    m = scenario_metrics(sc, run(sc))
    print(f"   tracking {m.get('tracking', 'n/a')}: final error "
          f"{m['final_error']['position_m']:.3f} m (limit {m.get('max_final_error_m', 'n/a')} m)")


def heading_branch() -> None:
    print("5. the circle with θ0 written three ways: θ RMSE [rad], θ RRMSE [%]")
    base = load_scenario("circle")
    for theta0 in (0.0, 2 * math.pi, -2 * math.pi):
        sc = base.with_changes(initial_pose=Pose(0.8, 0.0, theta0))
        m = scenario_metrics(sc, run(sc))
        print(f"   θ0 = {theta0:+.4f}: {m['rmse']['theta_rad']:.4f} rad, "
              f"{m['rrmse_percent']['theta']:.2f} %")
    sc = _user({"type": "lissajous", "center_m": [0.0, 0.0], "amplitude_m": [1.0, 0.5],
                "angular_rate_rad_s": [0.3, 0.3], "phase_rad": [math.pi / 2, 0.0]}, 30.0,
               initial_pose={"x_m": 1.0, "y_m": -0.2, "theta_rad": 1.0})
    r = run(sc)
    m = scenario_metrics(sc, r)
    print(f"   an ellipse whose θ_ref climbs to {r.theta_ref_rad.max():.1f} rad: "
          f"{m['rmse']['theta_rad']:.4f} rad, {m['rrmse_percent']['theta']:.2f} %")


def mismatch() -> None:
    print("6. heavy_payload_mismatch: controller on Table 2, plant 25 kg heavier (eight)")
    try:
        sc = load_scenario("heavy_payload_mismatch")
    except ScenarioError as exc:
        print(f"   n/a: {exc}")
        return
    for label, s in (("mismatched", sc), ("designed on the plant", sc.with_changes(
            controller_model={}))):
        m = scenario_metrics(s, run(s))
        rr = m["rrmse_percent"]
        print(f"   {label:<22} θ RMSE {m['rmse']['theta_rad']:.4f} rad, RRMSE {rr['x']:.2f} / "
              f"{rr['y']:.2f} / {rr['theta']:.2f} %, steady "
              f"{m['steady_rmse']['position_m'] * 1e3:.2f}"
              f" mm, max |i| {m['max_abs_current_a']:.1f} A, tracking {m.get('tracking', 'n/a')}")


def overshoot() -> None:
    print("7. splines that stop faster than the robot: it overshoots the resting goal "
          "(yaw turned after the goal, final error, the most negative ν_ref)")
    splines = (("3.5 s, 2 m", [0.0, 2.0, 3.5], [[0, 0], [1.0, 0.3], [2.0, 0.0]]),
               ("6 s, 3 waypoints", [0.0, 2.0, 4.0, 6.0],
                [[0, 0], [0.8, 0.6], [1.4, -0.2], [2.0, 0.0]]))
    robots = (("Table 2", {}), ("3x heavier", {
        "parameters": {"chassis_mass_kg": 47.0, "chassis_yaw_inertia_kgm2": 1.05},
        "controller_model": {"base": "paper"}}))
    for (label, times, pts), (robot, tables) in itertools.product(splines, robots):
        for reverse in (False, True):
            try:
                sc = _user({"type": "spline", "times_s": times, "waypoints_m": pts},
                           times[-1] + 2.5, initial_pose={"x_m": 0.0, "y_m": -0.05,
                                                          "theta_rad": 0.3},
                           controller={"allow_reverse": reverse}, **tables)
            except ScenarioError as exc:
                print(f"   n/a: {exc}")
                return
            r = run(sc)
            after = r.time_s >= times[-1]
            goal = np.array(pts[-1], float)
            final = float(np.hypot(r.x_m[-1] - goal[0], r.y_m[-1] - goal[1]))
            print(f"   {label:<17} {robot:<11} reverse {reverse!s:<5}: turned "
                  f"{np.ptp(r.theta_rad[after]):.3f} rad after the goal, final "
                  f"{final * 1e3:5.1f} mm, min ν_ref {np.nanmin(r.nu_ref_m_s[after]):+.3f} m/s")


CASES = {"1": resting_ends, "2": start_headings, "3": rates, "4": too_fast,
         "5": heading_branch, "6": mismatch, "7": overshoot}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    for key in ap.parse_args().cases.split(","):
        CASES[key.strip()]()


if __name__ == "__main__":
    main()
