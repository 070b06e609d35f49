"""Speed of the twin's 30 s circle against its C floor and a python-control peer.

Measured in one run, interleaved, each as the minimum and the median of --repeat repetitions
(wall time of the simulation loop alone: no imports, no model compilation):

- twin: ``ddwmr_twin.run`` of the built-in ``circle`` on the MuJoCo plant with our DC motors
  as the MuJoCo actuator plugin (the default: RK4 at 2 ms), controller at 500 Hz; its
  real-time factor 30 s / wall (target >= 100 on one core) and its Python per control tick
  ((twin − C replay) / ticks);
- the previous default setting: the same with ``implicitfast`` at 0.25 ms (this code), and
  with ``--baseline DIR`` the circle of the code in DIR at its own default (e.g. the tree
  before this work, ``git worktree add DIR main``), in a subprocess: target default /
  previous <= 0.5;
- twin, Python motor layer: the same with ``actuator = "python"`` (the motor equations in a
  Python loop around ``mj_step``, one iteration per physics step);
- C floor: one ``mujoco.mj_step(model, data, nstep=N)`` call on the twin's own model (plugin
  actuators, same timestep and integrator) for the run's N physics steps, the robot at rest
  under zero voltage: physics in C with nothing around it;
- C replay: ``mujoco.rollout`` of the same model under the twin run's own voltages, one per
  physics step: the run's physics (same motion, same contacts) in C, without the controller
  and without any Python per control period;
- twin, analytic plant: the same scenario on our analytic plant;
- python-control peer: what a python-control user writes for the same sampled loop: one
  discrete-time ``control.nlsys`` (dt = the control period) whose update holds the
  voltage over the period on eq. (4) + θ̇ = ω discretised exactly (``control.c2d``, zero-order
  hold, also at half the period for the midpoint), X, Y by Simpson's rule on the start,
  middle and end states (as the analytic plant), and the twin's own sampled
  ``CascadedController`` (same gains, same limits, same stop logic) fed the exact state;
  simulated with ``control.input_output_response`` over 30 s. Like with like: same model,
  same controller, same rate; its trajectory is printed against the analytic plant's.

The ratios use the minima (the least disturbed repetition on a shared machine); the medians
are printed beside them. Beside the wall times, the CPU time (``time.process_time``) of the
twin's and the previous default's simulation loops (the same span as ``wall_time_s``): on a
loaded machine the wall time counts other jobs' turns, the CPU time only this process's.
``--profile`` instead prints where one twin run spends its time
(cProfile, the functions by their own time).

Usage: python benchmarks/speed.py [--repeat N] [--baseline DIR] [--json PATH] [--profile]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import control
import mujoco
import numpy as np
from mujoco import rollout

from ddwmr_twin import load_scenario, run
from ddwmr_twin.controllers.cascaded import CascadedController
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.plants.base import Reading
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.sim.metrics import rrmse_percent


def _plant(scenario) -> MujocoPlant:
    plant = MujocoPlant(scenario.params, timestep_s=scenario.plant.timestep_s,
                        integrator=scenario.plant.integrator, actuator="plugin")
    if plant.actuator.name != "plugin":
        raise SystemExit("the DC-motor plugin is unavailable here: nothing to measure")
    plant.reset(scenario.initial_pose)
    return plant


def _c_floor(scenario, n_steps: int) -> float:
    """One mj_step(nstep=N) on the twin's model, at rest under zero voltage [s]."""
    plant = _plant(scenario)
    t0 = time.perf_counter()
    mujoco.mj_step(plant.model, plant.data, nstep=n_steps)
    return time.perf_counter() - t0


def _c_replay(scenario, result) -> tuple[float, float]:
    """mujoco.rollout of the twin's model under the run's voltages (one row per physics
    step): (wall time [s], largest |x|, |y| difference from the run's final pose [m])."""
    plant = _plant(scenario)
    m, d = plant.model, plant.data
    per = plant.steps_for(scenario.controller.period_s)
    controls = np.repeat(result.voltage_v[:-1], per, axis=0)[None]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    t0 = time.perf_counter()
    states, _ = rollout.rollout(m, mujoco.MjData(m), state0[None], controls)
    wall = time.perf_counter() - t0
    # the run's reading at its last tick is the state at its end (its pose sensor at the
    # chassis frame origin is the free joint's qpos)
    q = states[0, -1, 1 + plant.handles.free_qpos:3 + plant.handles.free_qpos]
    return wall, float(max(abs(q[0] - result.x_m[-1]), abs(q[1] - result.y_m[-1])))


def _baseline_wall(tree: str) -> tuple[float, float]:
    """The circle's loop (wall time, CPU time) [s] of the code in ``tree`` at its own
    defaults (its ``ddwmr_twin.sim.loop._loop`` timed as :class:`_LoopCpu` does)."""
    code = ("import time; import ddwmr_twin as dt; from ddwmr_twin.sim import loop; "
            "inner = loop._loop; cpu = []\n"
            "def timed(*a, **k):\n"
            "    c0 = time.process_time(); inner(*a, **k); cpu.append(time.process_time() - c0)\n"
            "loop._loop = timed; r = dt.run(dt.load_scenario('circle')); "
            "print(r.wall_time_s, cpu[-1])")
    env = dict(os.environ, PYTHONPATH=str(Path(tree).resolve()))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, cwd=tree)
    wall, cpu = out.stdout.split()[-2:]
    return float(wall), float(cpu)


class _LoopCpu:
    """The CPU time [s] of each simulation loop that runs (``ddwmr_twin.sim.loop._loop``,
    the span ``result.wall_time_s`` measures), appended to ``self.times``."""

    def __init__(self) -> None:
        from ddwmr_twin.sim import loop

        self.times: list[float] = []
        inner = loop._loop

        def timed(*args, **kwargs) -> None:
            c0 = time.process_time()
            inner(*args, **kwargs)
            self.times.append(time.process_time() - c0)

        loop._loop = timed


def _profile(sc) -> None:
    import cProfile
    import pstats

    run(sc)                              # compile and build the plugin outside the profile
    prof = cProfile.Profile()
    prof.enable()
    result = run(sc)
    prof.disable()
    ticks = round(sc.duration_s / sc.controller.period_s)
    print(f"one 30 s circle, {ticks} control ticks; loop {result.wall_time_s:.3f} s "
          "without the profiler; by own time:")
    pstats.Stats(prof).sort_stats("tottime").print_stats(20)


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
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--baseline", metavar="DIR")
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    sc = load_scenario("circle")
    if args.profile:
        _profile(sc)
        return
    python_layer = sc.with_changes(plant=dataclasses.replace(sc.plant, actuator="python"))
    previous = sc.with_changes(plant=dataclasses.replace(sc.plant, integrator="implicitfast",
                                                         timestep_s=2.5e-4))
    n_steps = round(sc.duration_s / sc.plant.timestep_s)
    ticks = round(sc.duration_s / sc.controller.period_s)
    twin, pyl, floor, replay, analytic, peer, prev, base = [], [], [], [], [], [], [], []
    twin_cpu, prev_cpu, base_cpu = [], [], []
    replay_dev = math.nan
    cpu = _LoopCpu()
    for _ in range(args.repeat):
        result = run(sc)
        if result.info.get("actuator") != "plugin":
            raise SystemExit("the twin did not run on the plugin: nothing to measure")
        twin.append(result.wall_time_s)
        twin_cpu.append(cpu.times[-1])
        prev.append(run(previous).wall_time_s)
        prev_cpu.append(cpu.times[-1])
        if args.baseline:
            w, c = _baseline_wall(args.baseline)
            base.append(w)
            base_cpu.append(c)
        pyl.append(run(python_layer).wall_time_s)
        floor.append(_c_floor(sc, n_steps))
        w, replay_dev = _c_replay(sc, result)
        replay.append(w)
        analytic.append(run(sc, plant="analytic").wall_time_s)
        w, peer_rrmse, peer_diff = python_control_peer(sc)
        peer.append(w)
    med = statistics.median
    fig = {
        "scenario": "circle", "sim_time_s": sc.duration_s,
        "physics_timestep_s": sc.plant.timestep_s, "physics_steps": n_steps,
        "control_rate_hz": sc.controller.rate_hz, "repeat": args.repeat,
        "mujoco_version": mujoco.mj_versionString(),
        "twin_plugin_s": {"min": min(twin), "median": med(twin)},
        "twin_python_layer_s": {"min": min(pyl), "median": med(pyl)},
        "c_floor_mj_step_nstep_s": {"min": min(floor), "median": med(floor)},
        "c_replay_rollout_s": {"min": min(replay), "median": med(replay)},
        "c_replay_final_pose_difference_m": replay_dev,
        "twin_over_c_floor": min(twin) / min(floor),
        "python_layer_over_c_floor": min(pyl) / min(floor),
        "twin_over_c_replay": min(twin) / min(replay),
        "twin_over_c_floor_medians": med(twin) / med(floor),
        "twin_analytic_s": med(analytic), "python_control_nlsys_s": med(peer),
        "analytic_over_python_control_ratio": med(analytic) / med(peer),
        "python_control_peer_rrmse_percent": peer_rrmse,
        "python_control_peer_vs_analytic_max_m": peer_diff,
        "real_time_factor": sc.duration_s / min(twin),
        "python_per_tick_s": (min(twin) - min(replay)) / ticks,
        "previous_default_setting_s": {"min": min(prev), "median": med(prev)},
        "twin_over_previous_default_setting": min(twin) / min(prev),
        "twin_plugin_cpu_s": {"min": min(twin_cpu), "median": med(twin_cpu)},
        "previous_default_setting_cpu_s": {"min": min(prev_cpu), "median": med(prev_cpu)},
        "real_time_factor_cpu": sc.duration_s / min(twin_cpu),
        "twin_over_previous_default_setting_cpu": min(twin_cpu) / min(prev_cpu),
        "load_average": list(os.getloadavg()),
    }
    if base:
        fig["baseline_s"] = {"min": min(base), "median": med(base)}
        fig["twin_over_baseline"] = min(twin) / min(base)
        fig["baseline_cpu_s"] = {"min": min(base_cpu), "median": med(base_cpu)}
        fig["twin_over_baseline_cpu"] = min(twin_cpu) / min(base_cpu)

    def row(label: str, key: str) -> str:
        v = fig[key]
        return f"  {label:<52}{v['min']:7.3f} / {v['median']:7.3f} s"

    print(f"30 s circle, dt {sc.plant.timestep_s * 1e3:g} ms ({n_steps} physics steps), "
          f"control {sc.controller.rate_hz:g} Hz, MuJoCo {fig['mujoco_version']}; "
          f"min / median of {args.repeat}")
    print(row("twin, DC motors as the MuJoCo plugin (default)", "twin_plugin_s")
          + f"   twin / C floor = {fig['twin_over_c_floor']:.2f}; "
          f"{fig['real_time_factor']:.0f}x real time (target >= 100); Python per tick "
          f"{fig['python_per_tick_s'] * 1e6:.1f} us")
    print(row("the previous default setting (implicitfast, 0.25 ms)",
              "previous_default_setting_s")
          + f"   default / previous = {fig['twin_over_previous_default_setting']:.3f} "
          "(target <= 0.5)")
    print(row("twin, CPU time of the loop", "twin_plugin_cpu_s")
          + f"   {fig['real_time_factor_cpu']:.0f}x real time per CPU-second")
    print(row("the previous default setting, CPU time of the loop",
              "previous_default_setting_cpu_s")
          + f"   default / previous = {fig['twin_over_previous_default_setting_cpu']:.3f}")
    if base:
        print(row(f"{args.baseline} at its own default (subprocess)", "baseline_s")
              + f"   default / baseline = {fig['twin_over_baseline']:.3f} (target <= 0.5)")
        print(row(f"{args.baseline} at its own default, CPU time of the loop", "baseline_cpu_s")
              + f"   default / baseline = {fig['twin_over_baseline_cpu']:.3f}")
    print(row("twin, Python motor layer", "twin_python_layer_s")
          + f"   Python layer / C floor = {fig['python_layer_over_c_floor']:.2f}")
    print(row(f"C floor: mj_step(nstep={n_steps}), same model, at rest",
              "c_floor_mj_step_nstep_s"))
    print(row("C replay of the run's voltages (mujoco.rollout)", "c_replay_rollout_s")
          + f"   twin / C replay = {fig['twin_over_c_replay']:.2f} (replay ends "
          f"{replay_dev * 1e3:.1g} mm from the run)")
    print(f"  twin, analytic plant                {fig['twin_analytic_s']:7.3f} s")
    print(f"  python-control discrete nlsys (same sampled loop) "
          f"{fig['python_control_nlsys_s']:7.3f} s"
          f"   analytic / peer = {fig['analytic_over_python_control_ratio']:.2f} (target < 1)")
    print(f"  peer vs analytic plant: largest position difference {peer_diff:.2e} m")
    print(f"  load average {fig['load_average']}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(fig, f, indent=2)


if __name__ == "__main__":
    main()
