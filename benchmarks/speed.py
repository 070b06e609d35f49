"""Speed of the twin's 30 s circle against its floor and a python-control peer.

Measured in one run, each the median of --repeat repetitions (wall time of the simulation
loop alone: no imports, no model compilation):

- twin: ``ddwmr_twin.run`` of the built-in ``circle`` on the MuJoCo plant with our DC-motor
  layer (the default), controller at 500 Hz;
- bare mj_step: a plain Python loop of ``mujoco.mj_step`` on the same model and timestep for
  the same number of steps (the floor for this design: physics with nothing around it);
- twin, analytic plant: the same scenario on our analytic plant;
- python-control peer: the analytic model and the same cascaded controller (continuous-time)
  as one ``control.nlsys``, simulated with ``control.input_output_response`` over 30 s with
  output at 500 Hz (what a python-control user would write).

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


def python_control_peer(scenario) -> tuple[float, dict[str, float]]:
    """The closed loop as one python-control nlsys; returns (wall time [s], RRMSE [%])."""
    p = scenario.params
    cfg = scenario.controller
    ctrl = CascadedController(p, scenario.reference, cfg)     # for its gains only
    k1, k2 = ctrl.inner.k1, ctrl.inner.k2
    kx = ctrl.outer.k_fl
    a, b, c = state_matrices(p)
    ref = scenario.reference
    umax = p.supply_voltage_v

    def update(t, x, u, params):
        xm, pos_x, pos_y, th, nu_c, xi = x[:4], x[4], x[5], x[6], x[7], x[8:10]
        nu, om = c @ xm
        r = ref.sample(t)
        ct, st = math.cos(th), math.sin(th)
        ux = kx[0, 0] * (r.x - pos_x) + kx[0, 1] * (r.dx - nu * ct) + r.ddx
        uy = kx[1, 2] * (r.y - pos_y) + kx[1, 3] * (r.dy - nu * st) + r.ddy
        a_al, a_no = ct * ux + st * uy, -st * ux + ct * uy
        om_c = float(np.clip(a_no / max(nu_c, cfg.nu_min_m_s), -cfg.omega_max_rad_s,
                             cfg.omega_max_rad_s))
        nu_dot = float(np.clip(a_al, -cfg.accel_max_m_s2, cfg.accel_max_m_s2))
        if nu_c <= 0.0 and nu_dot < 0.0:
            nu_dot = 0.0
        e = np.array([nu_c - nu, om_c - om])
        v = -k1 @ xi - k2 @ xm
        us = np.clip(v, -umax, umax)
        xi_dot = np.where(np.abs(v) > umax, 0.0, e)
        return np.concatenate([a @ xm + b @ us, [nu * ct, nu * st, om, nu_dot], xi_dot])

    sys = control.nlsys(update, None, states=10, inputs=0, outputs=10, name="closed_loop")
    t = np.arange(0.0, scenario.duration_s + 1e-9, cfg.period_s)
    x0 = np.zeros(10)
    x0[4:7] = scenario.initial_pose
    t0 = time.perf_counter()
    resp = control.input_output_response(sys, t, 0, x0)
    wall = time.perf_counter() - t0
    xr, yr, _, _, _, _ = ref.evaluate(t)
    y = resp.states
    return wall, {"x": rrmse_percent(xr, y[4]), "y": rrmse_percent(yr, y[5])}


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
        w, peer_rrmse = python_control_peer(sc)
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
    }
    print(f"30 s circle, dt {sc.plant.timestep_s * 1e3:g} ms ({n_steps} physics steps), "
          f"control {sc.controller.rate_hz:g} Hz, median of {args.repeat}")
    print(f"  twin (MuJoCo + our DC-motor layer)  {fig['twin_mujoco_s']:7.3f} s")
    print(f"  bare Python mj_step loop            {fig['bare_mj_step_loop_s']:7.3f} s"
          f"   twin / bare = {fig['twin_over_bare_ratio']:.2f} (target <= 2)")
    print(f"  twin, analytic plant                {fig['twin_analytic_s']:7.3f} s")
    print(f"  python-control nlsys + input_output_response {fig['python_control_nlsys_s']:7.3f} s"
          f"   analytic / peer = {fig['analytic_over_python_control_ratio']:.2f} (target < 1)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(fig, f, indent=2)


if __name__ == "__main__":
    main()
