"""Solve times of the built-in nonlinear MPC, and the best transient any controller can have
under the same bounds.

1. **Solve times**: the MPC (default options: 50 Hz, horizon 25 steps = 0.5 s, Gauss–Newton
   SQP with DAQP, warm-started) closes the loop of the built-in scenarios (MuJoCo twin,
   30 s, control loop at 500 Hz, the MPC solving every 10th period); for every solve its
   wall-clock time and the CPU time of this process are kept. Printed: the solve rate, the
   number of solves, median / p90 / max wall time, median / max CPU time, the solves whose
   QP failed, and the tracking figures of the run. On a shared machine the wall times are
   pessimistic (the process waits for a core); the CPU times are what a solve costs.
2. **Transient bound** (``--bound``): from the eight's start at rest, the open-loop plan that
   minimises ∫|p − p_ref|² dt over 3 s (MPC horizon 150 steps, IPOPT to convergence, only
   the tracking cost) with the same voltage, traction and acceleration bounds, simulated on
   the analytic plant: a lower bound of the position RMSE over the 30 s run that no
   controller within those bounds can beat (the error after 3 s is ≈ 0); and the same with
   the voltage bound alone.

Usage: python benchmarks/mpc_solve.py [--scenarios eight,circle] [--bound] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from ddwmr_twin import load_scenario
from ddwmr_twin.controllers.mpc import MpcController
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.sim.loop import make_plant


def solve_times(name: str) -> dict[str, float]:
    """Close the loop of scenario ``name`` with the MPC; its solve-time figures."""
    sc = load_scenario(name)
    ts = sc.controller.period_s
    n = round(sc.duration_s / ts)
    plant = make_plant(sc)
    plant.reset(sc.initial_pose)
    ctrl = MpcController(params=sc.params, reference=sc.reference, rate_hz=sc.controller.rate_hz,
                         options={})
    err2 = []
    for k in range(n):
        r = plant.read()
        ref = sc.reference.sample(k * ts)
        err2.append((r.x_m - ref.x) ** 2 + (r.y_m - ref.y) ** 2)
        plant.set_voltage(*ctrl.update(k * ts, r))
        plant.advance(ts)
    wall = np.array(ctrl.solve_times_s) * 1e3
    cpu = np.array(ctrl.solve_cpu_s) * 1e3
    e = np.sqrt(np.array(err2))
    steady = e[round(sc.metrics.settling_time_s / ts):]
    return {"scenario": name, "plant": plant.name, "solve_rate_hz": 1.0 / ctrl.step_s,
            "solves": int(wall.size), "failures": ctrl.failures,
            "wall_median_ms": float(np.median(wall)), "wall_p90_ms": float(np.percentile(wall, 90)),
            "wall_max_ms": float(wall.max()), "cpu_median_ms": float(np.median(cpu)),
            "cpu_max_ms": float(cpu.max()),
            "position_rmse_mm": float(1e3 * math.sqrt(np.mean(e**2))),
            "steady_position_rmse_mm": float(1e3 * math.sqrt(np.mean(steady**2)))}


def transient_bound(bounds: bool) -> dict[str, float]:
    """Open-loop optimum of ∫|p − p_ref|² over 3 s from the eight's start (module doc)."""
    sc = load_scenario("eight")
    steps = 150
    opts = {"solver": "ipopt", "horizon_steps": steps, "heading_tolerance_rad": 1e6,
            "speed_tolerance_m_s": 1e6, "yaw_rate_tolerance_rad_s": 1e6,
            "voltage_tolerance_v": 1e6, "voltage_step_tolerance_v": 1e6,
            "terminal_weight": 1.0, "disturbance_time_constant_s": 0.0}
    if not bounds:
        opts.update({"accel_max_m_s2": 1e3, "traction_fraction": 1e3})
    ctrl = MpcController(params=sc.params, reference=sc.reference, rate_hz=500.0, options=opts)
    plant = AnalyticPlant(sc.params)
    plant.reset(sc.initial_pose)
    t0 = time.perf_counter()
    ctrl.update(0.0, plant.read())
    solve = time.perf_counter() - t0
    plan = ctrl._plan.reshape(-1, 2)
    ts, every = 1.0 / 500.0, round(ctrl.step_s * 500.0)
    e2 = 0.0
    for k in range(steps * every):
        r, ref = plant.read(), sc.reference.sample(k * ts)
        e2 += ((r.x_m - ref.x) ** 2 + (r.y_m - ref.y) ** 2) * ts
        plant.set_voltage(*plan[k // every])
        plant.advance(ts)
    return {"bounds": "voltage, traction, acceleration" if bounds else "voltage only",
            "integral_e2_m2s": e2, "rmse_30s_lower_bound_mm": 1e3 * math.sqrt(e2 / 30.0),
            "failures": ctrl.failures, "solve_s": solve}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="eight,circle")
    ap.add_argument("--bound", action="store_true", help="also compute the transient bound")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    out: dict[str, object] = {"solve_times": [], "transient_bound": []}
    for name in args.scenarios.split(","):
        f = solve_times(name)
        out["solve_times"].append(f)   # type: ignore[union-attr]
        print(f"{name} ({f['plant']}, 30 s): MPC at {f['solve_rate_hz']:g} Hz, {f['solves']} "
              f"solves, {f['failures']} failed; wall median {f['wall_median_ms']:.2f} ms, p90 "
              f"{f['wall_p90_ms']:.2f} ms, max {f['wall_max_ms']:.2f} ms; CPU median "
              f"{f['cpu_median_ms']:.2f} ms, max {f['cpu_max_ms']:.2f} ms; position RMSE "
              f"{f['position_rmse_mm']:.1f} mm, steady {f['steady_position_rmse_mm']:.3f} mm")
    if args.bound:
        for b in (True, False):
            f = transient_bound(b)
            out["transient_bound"].append(f)   # type: ignore[union-attr]
            print(f"best transient of the eight from rest ({f['bounds']}): ∫e² dt = "
                  f"{f['integral_e2_m2s']:.4f} m²s, position RMSE over 30 s >= "
                  f"{f['rmse_30s_lower_bound_mm']:.1f} mm (IPOPT {f['solve_s']:.0f} s, "
                  f"{f['failures']} failed)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
