"""Speed of the twin's 30 s circle against its floor and a python-control peer.

Measured in one run, each the median of --repeat repetitions (wall time of the simulation
loop alone: no imports, no model compilation):

- twin: ``ddwmr_twin.run`` of the built-in ``circle`` on the MuJoCo plant with our DC-motor
  layer (the default), controller at 500 Hz;
- bare mj_step: a plain Python loop of ``mujoco.mj_step`` on the same model and timestep for
  the same number of steps (the floor for this design: physics with nothing around it);
- twin, analytic plant: the same scenario on our analytic plant;
- python-control peer: what a python-control user writes for the same sampled loop: one
  discrete-time ``control.nlsys`` (dt = the control period) whose update holds the
  voltage over the period on eq. (4) + θ̇ = ω discretised exactly (``control.c2d``, zero-order
  hold, also at half the period for the midpoint), X, Y by Simpson's rule on the start,
  middle and end states (as the analytic plant), and the twin's own sampled
  ``CascadedController`` (same gains, same limits, same stop logic) fed the exact state;
  simulated with ``control.input_output_response`` over 30 s. Like with like: same model,
  same controller, same rate; its trajectory is printed against the analytic plant's.

Usage: python benchmarks/speed.py [--repeat N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import control
import mujoco
import numpy as np

from ddwmr_twin import load_scenario, run
from ddwmr_twin.controllers.cascaded import CascadedController
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.plants.base import Reading
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.sim.metrics import rrmse_percent


def _bare_mj_step(scenario, n_steps: int) -> float:
    plant = MujocoPlant(scenario.params, timestep_s=scenario.plant.timestep_s,
                        integrator=scenario.plant.integrator)
    m, d = plant.model, plant.data
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(n_steps):
        step(m, d)
    return time.perf_counter() - t0


def python_control_peer(scenario) -> tuple[float, dict[str, float], float]:
    """The sampled closed loop as one discrete-time python-control nlsys.

    Returns (wall time [s], RRMSE X, Y [%], largest position difference to the twin's
    analytic plant [m]).
    """
    p = scenario.params
    cfg = scenario.controller
    ts = cfg.period_s
    ctrl = CascadedController(scenario.controller_params, scenario.reference, cfg)
    ctrl.reset()
    a, b, c = state_matrices(p)
    # eq. (4) with θ̇ = ω appended: state [i_R, ω_R, i_L, ω_L, θ], input [u_R, u_L]
    a5 = np.zeros((5, 5))
    a5[:4, :4], a5[4, :4] = a, c[1]
    b5 = np.vstack([b, np.zeros((1, 2))])
    full, half = (control.c2d(control.ss(a5, b5, np.eye(5), 0), h, method="zoh")
                  for h in (ts, 0.5 * ts))
    ad, bd, ah, bh = full.A, full.B, half.A, half.B
    c_nu = c[0]
    ratio = (p.right.gear_ratio, p.left.gear_ratio)
    umax = p.supply_voltage_v

    def update(t, x, u, params):
        z, pos_x, pos_y = x[:5], x[5], x[6]
        reading = Reading(pos_x, pos_y, z[4], z[1] / ratio[0], z[3] / ratio[1], z[0], z[2])
        volts = np.clip(ctrl.update(t, reading), -umax, umax)
        zm = ah @ z + bh @ volts
        z1 = ad @ z + bd @ volts
        v0, vm, v1 = c_nu @ z[:4], c_nu @ zm[:4], c_nu @ z1[:4]
        th0, thm, th1 = z[4], zm[4], z1[4]
        pos_x += ts / 6.0 * (v0 * math.cos(th0) + 4.0 * vm * math.cos(thm)
                             + v1 * math.cos(th1))
        pos_y += ts / 6.0 * (v0 * math.sin(th0) + 4.0 * vm * math.sin(thm)
                             + v1 * math.sin(th1))
        return np.concatenate([z1, [pos_x, pos_y]])

    sys = control.nlsys(update, None, states=7, inputs=0, outputs=7, dt=ts,
                        name="sampled_closed_loop")
    t = np.arange(round(scenario.duration_s / ts) + 1) * ts
    x0 = np.zeros(7)
    x0[4] = scenario.initial_pose.theta_rad
    x0[5], x0[6] = scenario.initial_pose.x_m, scenario.initial_pose.y_m
    t0 = time.perf_counter()
    resp = control.input_output_response(sys, t, 0, x0)
    wall = time.perf_counter() - t0
    xr, yr, _, _, _, _ = scenario.reference.evaluate(t)
    y = resp.states
    ours = run(scenario, plant="analytic")
    diff = float(np.max(np.hypot(y[5] - ours.x_m, y[6] - ours.y_m)))
    return wall, {"x": rrmse_percent(xr, y[5]), "y": rrmse_percent(yr, y[6])}, diff


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    sc = load_scenario("circle")
    n_steps = round(sc.duration_s / sc.plant.timestep_s)
    twin, bare, analytic, peer = [], [], [], []
    for _ in range(args.repeat):
        twin.append(run(sc).wall_time_s)
        bare.append(_bare_mj_step(sc, n_steps))
        analytic.append(run(sc, plant="analytic").wall_time_s)
        w, peer_rrmse, peer_diff = python_control_peer(sc)
        peer.append(w)
    med = statistics.median
    fig = {
        "scenario": "circle", "sim_time_s": sc.duration_s,
        "physics_timestep_s": sc.plant.timestep_s, "physics_steps": n_steps,
        "control_rate_hz": sc.controller.rate_hz, "repeat": args.repeat,
        "twin_mujoco_s": med(twin), "bare_mj_step_loop_s": med(bare),
        "twin_over_bare_ratio": med(twin) / med(bare),
        "twin_analytic_s": med(analytic), "python_control_nlsys_s": med(peer),
        "analytic_over_python_control_ratio": med(analytic) / med(peer),
        "python_control_peer_rrmse_percent": peer_rrmse,
        "python_control_peer_vs_analytic_max_m": peer_diff,
    }
    print(f"30 s circle, dt {sc.plant.timestep_s * 1e3:g} ms ({n_steps} physics steps), "
          f"control {sc.controller.rate_hz:g} Hz, median of {args.repeat}")
    print(f"  twin (MuJoCo + our DC-motor layer)  {fig['twin_mujoco_s']:7.3f} s")
    print(f"  bare Python mj_step loop            {fig['bare_mj_step_loop_s']:7.3f} s"
          f"   twin / bare = {fig['twin_over_bare_ratio']:.2f} (target <= 2)")
    print(f"  twin, analytic plant                {fig['twin_analytic_s']:7.3f} s")
    print(f"  python-control discrete nlsys (same sampled loop) "
          f"{fig['python_control_nlsys_s']:7.3f} s"
          f"   analytic / peer = {fig['analytic_over_python_control_ratio']:.2f} (target < 1)")
    print(f"  peer vs analytic plant: largest position difference {peer_diff:.2e} m")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(fig, f, indent=2)


if __name__ == "__main__":
    main()
