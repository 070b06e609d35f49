"""The MuJoCo plant's timestep chosen by measurement: error, cost and real-time factor of each
timestep × integrator × actuator on the paper's circle and eight and a fast off-paper case.

Accuracy budget (docs/model.md §2): against the converged run of the same case (RK4 at
0.025 ms, the plugin motors), position RMS ≤ 0.05 mm and the largest wheel-speed error ≤ 0.3 %
of the run's peak wheel speed, on every case. The default is the cheapest setting (lowest
circle cost, plugin motors) inside the budget on all three; the script prints which one that
is and whether it is the shipped default (``ddwmr_twin.model.names``).

Cases (controller defaults, 500 Hz, ideal sensors, from rest):

- ``circle`` and ``eight``: the built-in scenarios (30 s, start off the path);
- ``fast``: a Lissajous X = 0.8 sin(0.6 t), Y = 0.4 sin(1.2 t) [m], 20 s, from rest on the
  path heading along it: ν up to 0.81 m/s, yaw rate up to 1.9 rad/s, 16 V (off the paper).

Per setting: position RMS and max [mm], largest wheel-speed error [% of peak] against the
converged run; cost: the circle's simulation loop (``result.wall_time_s``: no imports, no
compilation), min of ``--repeat`` rounds in which every setting runs once, in turn; the
real-time factor 30 s / cost. The ``python`` actuator gives the plugin's numbers bit for bit
(checked), so its rows show cost only. The shipped default is also timed against the
previous default setting (implicitfast at 0.25 ms) in the same rounds, and with
``--baseline DIR`` against the code in DIR (e.g. ``git worktree add DIR main``) running the
circle with its own default, in a subprocess in each round.

``--ablation`` measures the design one change at a time instead, with the motor equations in
Python (:class:`VariantMotor`, the previous design available): the previous design (sensors
of the start of the last physics step, torque from the end-of-step current at the start
speed), + the reading at the tick, + the step's mean current, + the mid-step speed (the
shipped motor), + RK4; and the changes tried and dropped (the motor's velocity derivative as
implicit joint damping, the contact time constant matched to the step, noslip iterations, a
half-step position estimate).

Usage: python benchmarks/timestep.py [--repeat N] [--cases circle,eight,fast]
       [--integrators ...] [--timesteps-ms 0.25,0.5,1,2] [--actuators plugin,native,python]
       [--baseline DIR] [--ablation] [--json PATH] [--markdown PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from ddwmr_twin import load_scenario
from ddwmr_twin.model.names import DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S
from ddwmr_twin.plants.mujoco.actuators import PythonDCMotor
from ddwmr_twin.sim import loop
from ddwmr_twin.sim.scenario import Scenario, scenario_from_dict

BUDGET_POSITION_RMS_M = 0.05e-3
BUDGET_WHEEL_SPEED_PERCENT = 0.3
REFERENCE = ("rk4", 2.5e-5)
PREVIOUS_DEFAULT = ("implicitfast", 2.5e-4)


def fast_case() -> Scenario:
    """The fast off-paper case (module docstring)."""
    amp, rate = (0.8, 0.4), (0.6, 1.2)
    return scenario_from_dict({
        "name": "fast", "mode": "tracking", "duration_s": 20.0,
        "initial_pose": {"x_m": 0.0, "y_m": 0.0,
                         "theta_rad": math.atan2(amp[1] * rate[1], amp[0] * rate[0])},
        "reference": {"type": "lissajous", "center_m": [0.0, 0.0], "amplitude_m": list(amp),
                      "angular_rate_rad_s": list(rate)}})


def cases(names: list[str]) -> dict[str, Scenario]:
    out = {}
    for name in names:
        out[name] = fast_case() if name == "fast" else load_scenario(name)
    return out


def configured(sc: Scenario, integrator: str, timestep_s: float,
               actuator: str = "plugin") -> Scenario:
    return sc.with_changes(plant=dataclasses.replace(
        sc.plant, integrator=integrator, timestep_s=timestep_s, actuator=actuator))


def errors(run, ref) -> dict[str, float]:
    """Position RMS / max [m] and the largest wheel-speed error [% of the reference's peak]."""
    dp = np.hypot(run.x_m - ref.x_m, run.y_m - ref.y_m)
    peak = float(np.max(np.abs(ref.wheel_speed_rad_s)))
    dw = float(np.max(np.abs(run.wheel_speed_rad_s - ref.wheel_speed_rad_s)))
    return {"position_rms_m": float(np.sqrt(np.mean(dp * dp))),
            "position_max_m": float(dp.max()),
            "wheel_speed_max_percent": 100.0 * dw / peak}


def within(e: dict[str, float]) -> bool:
    return (e["position_rms_m"] <= BUDGET_POSITION_RMS_M
            and e["wheel_speed_max_percent"] <= BUDGET_WHEEL_SPEED_PERCENT)


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k))
               for k in ("x_m", "y_m", "theta_rad", "wheel_speed_rad_s", "current_a"))


# ------------------------------------------------------------------------------ the table

def _baseline_wall(tree: str) -> float:
    """The circle's loop wall time [s] of the code in ``tree`` with its own defaults."""
    code = ("import ddwmr_twin as dt; r = dt.run(dt.load_scenario('circle')); "
            "print(r.wall_time_s)")
    env = dict(os.environ, PYTHONPATH=str(Path(tree).resolve()))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, cwd=tree)
    return float(out.stdout.split()[-1])


def table(args) -> dict:
    scs = cases(args.cases)
    settings = [(a, i, dt) for a in args.actuators for i in args.integrators
                for dt in args.timesteps]
    refs = {name: loop.run(configured(sc, *REFERENCE)) for name, sc in scs.items()}
    # how far the converged run is from the same step with implicitfast (its own spread)
    spread = {name: errors(loop.run(configured(sc, "implicitfast", REFERENCE[1])), refs[name])
              for name, sc in scs.items()}
    rows, runs = [], {}
    for act, integ, dt in settings:
        row = {"actuator": act, "integrator": integ, "timestep_s": dt, "errors": {}}
        for name, sc in scs.items():
            res = loop.run(configured(sc, integ, dt, act))
            runs[(act, integ, dt, name)] = res
            if act == "python":
                row["errors"][name] = {"same_as_plugin": _same(
                    res, runs.get(("plugin", integ, dt, name), res))}
            else:
                row["errors"][name] = errors(res, refs[name])
        row["within_budget"] = act != "python" and all(within(e)
                                                        for e in row["errors"].values())
        rows.append(row)
        print(f"  {act:6s} {integ:12s} {dt * 1e3:5.3g} ms  "
              + "  ".join(f"{n}: " + (f"{e['position_rms_m'] * 1e3:.4f} mm "
                                      f"{e['wheel_speed_max_percent']:.3f} %"
                                      if "position_rms_m" in e else
                                      f"same as plugin {e['same_as_plugin']}")
                          for n, e in row["errors"].items()), flush=True)
    # cost on the circle: every setting (and the previous default) once per round, in turn
    circle = scs.get("circle", load_scenario("circle"))
    timed = [(r["actuator"], r["integrator"], r["timestep_s"]) for r in rows]
    prev = ("plugin", *PREVIOUS_DEFAULT)
    if prev not in timed:
        timed.append(prev)
    walls: dict[tuple, list[float]] = {k: [] for k in timed}
    base: list[float] = []
    for rnd in range(args.repeat):
        for key in timed:
            walls[key].append(loop.run(configured(circle, key[1], key[2], key[0])).wall_time_s)
        if args.baseline:
            base.append(_baseline_wall(args.baseline))
        print(f"  cost round {rnd + 1}/{args.repeat} done (load {os.getloadavg()[0]:.1f})",
              flush=True)
    for r in rows:
        w = min(walls[(r["actuator"], r["integrator"], r["timestep_s"])])
        r["circle_wall_s"] = w
        r["real_time_factor"] = circle.duration_s / w
    prev_wall = min(walls[prev])
    inside = [r for r in rows if r["within_budget"] and r["actuator"] == "plugin"]
    best = min(inside, key=lambda r: r["circle_wall_s"]) if inside else None
    shipped = next((r for r in rows if r["actuator"] == "plugin"
                    and r["integrator"] == DEFAULT_INTEGRATOR
                    and r["timestep_s"] == DEFAULT_TIMESTEP_S), None)
    out = {"mujoco_version": mujoco.mj_versionString(), "repeat": args.repeat,
           "load_average": list(os.getloadavg()), "reference": list(REFERENCE),
           "budget": {"position_rms_m": BUDGET_POSITION_RMS_M,
                      "wheel_speed_max_percent": BUDGET_WHEEL_SPEED_PERCENT},
           "reference_vs_implicitfast_same_step": spread, "rows": rows,
           "previous_default_circle_wall_s": prev_wall,
           "cheapest_within_budget": None if best is None else
           {k: best[k] for k in ("actuator", "integrator", "timestep_s")},
           "shipped_default": {"integrator": DEFAULT_INTEGRATOR,
                               "timestep_s": DEFAULT_TIMESTEP_S}}
    if shipped is not None:
        out["shipped_over_previous_default"] = shipped["circle_wall_s"] / prev_wall
        if base:
            out["baseline_circle_wall_s"] = min(base)
            out["shipped_over_baseline"] = shipped["circle_wall_s"] / min(base)
    return out


def table_markdown(fig: dict) -> str:
    names = list(fig["rows"][0]["errors"])
    head = ("| actuator | integrator | dt [ms] | "
            + " | ".join(f"{n}: pos RMS / max [mm], ω_wheel [%]" for n in names)
            + " | budget | circle loop [s] | real time × |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in fig["rows"]:
        cells = []
        for n in names:
            e = r["errors"][n]
            cells.append("= plugin" if e.get("same_as_plugin") else
                         ("≠ plugin!" if "same_as_plugin" in e else
                          f"{e['position_rms_m'] * 1e3:.4f} / {e['position_max_m'] * 1e3:.3f},"
                          f" {e['wheel_speed_max_percent']:.3f}"))
        ok = "—" if r["actuator"] == "python" else ("yes" if r["within_budget"] else "no")
        lines.append(f"| {r['actuator']} | {r['integrator']} | {r['timestep_s'] * 1e3:g} | "
                     + " | ".join(cells)
                     + f" | {ok} | {r['circle_wall_s']:.3f} | {r['real_time_factor']:.0f} |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------- ablation

class VariantMotor(PythonDCMotor):
    """Our motor in Python with each change of the design switchable (``--ablation``).

    Args:
        params: robot parameters.
        fresh: end each period with ``mj_step1`` (the reading at the tick) instead of plain
            ``mj_step`` (the sensors of the start of the period's last step).
        mean: torque from the step's mean current (else from the end-of-step current).
        mid: the mid-step motor speed (else the speed at the step's start).
        damping: the motor's velocity derivative dτ/dq̇ as joint damping of the wheel (treated
            implicitly by MuJoCo) with the same amount fed back in the torque.
    """

    def __init__(self, params, *, fresh: bool, mean: bool, mid: bool,
                 damping: bool = False) -> None:
        super().__init__(params)
        self._flags = (fresh, mean, mid, damping)

    def bind(self, model, data, handles) -> None:
        super().bind(model, data, handles)
        dt = float(model.opt.timestep)
        self._dampings = []
        for side, dof, st in zip(("right", "left"), self._dof, self._steps, strict=True):
            d = self._params.side(side)
            s = -math.expm1(-dt / st.tau_e)
            c = d.gear_efficiency * d.gear_ratio ** 2 * (
                d.torque_constant_nm_per_a * d.ke_vs / d.resistance_ohm * s
                + d.viscous_friction_nms)
            self._dampings.append(c)
            if self._flags[3]:
                model.dof_damping[dof] = c

    def advance(self, nstep: int) -> None:
        fresh, mean, mid, damping = self._flags
        m, d = self._model, self._data
        qvel, ctrl = d.qvel, d.ctrl
        first = self._first if fresh else mujoco.mj_step
        dt = m.opt.timestep                 # the plant steps finely while a wheel slides
        steps = self._steps_for(dt)
        prev = self._w_prev if self._w_prev is not None and self._w_prev[2] == dt else None
        for k in range(nstep):
            w_now = []
            for s, (dof, act, st) in enumerate(zip(self._dof, self._act, steps, strict=True)):
                w = st.ratio * qvel[dof]
                wm = w + 0.5 * (w - prev[s]) if (mid and prev is not None) else w
                i0 = self._i[s]
                ss = (self._u[s] - st.ke * wm) * st.ginv
                end = ss + (i0 - ss) * st.decay
                cur = ss + (i0 - ss) * st.gain if mean else end
                tau = st.eta_ratio * (st.kt * cur - st.bm * wm)
                if damping:
                    tau += self._dampings[s] * qvel[dof]
                ctrl[act] = tau
                self._i[s] = end
                w_now.append(w)
            prev = (*w_now, dt)
            (first if k == 0 else mujoco.mj_step)(m, d)
        if fresh:
            mujoco.mj_step1(m, d)
        self._w_prev = prev


def _ablation_run(sc: Scenario, dt: float, integ: str, motor: dict | None,
                  opt: dict | None = None, solref: float | None = None,
                  half_step: bool = False):
    """The run of a variant; ``motor=None``: the shipped plugin (a converged run of a model
    change)."""
    if solref is not None:
        p = sc.params
        sc = sc.with_changes(params=dataclasses.replace(
            p, contact=dataclasses.replace(p.contact, wheel_solref_timeconst_s=solref)))
    sc = configured(sc, integ, dt, "python" if motor is not None else "plugin")
    make = loop.make_plant

    def plant(scenario, **kw):
        pl = make(scenario, **kw)
        if motor is not None:
            mot = VariantMotor(pl.params, **motor)
            mot.bind(pl.model, pl.data, pl.handles)
            pl.actuator, pl._advance, pl._period = mot, mot.advance, None
            pl.set_voltage = mot.set_voltage
        for k, v in (opt or {}).items():
            setattr(pl.model.opt, k, v)
        if half_step:          # the reading's pose moved back half a step: q − (h/2) v
            observe, h = pl.observe, dt

            def shifted(observe=observe, pl=pl) -> tuple:
                r, v, w, sr, sl = observe()
                qv = pl.data.qvel
                return (r._replace(x_m=r.x_m - 0.5 * h * qv[0], y_m=r.y_m - 0.5 * h * qv[1],
                                   theta_rad=r.theta_rad - 0.5 * h * w), v, w, sr, sl)
            pl.observe = shifted
        return pl

    loop.make_plant = plant
    try:
        return loop.run(sc)
    finally:
        loop.make_plant = make


def ablation(args) -> dict:
    scs = cases(args.cases)
    refs = {name: loop.run(configured(sc, *REFERENCE)) for name, sc in scs.items()}
    prev = {"fresh": False, "mean": False, "mid": False}
    fresh = {**prev, "fresh": True}
    new = {"fresh": True, "mean": True, "mid": True}
    variants: list[tuple[str, str, dict, dict]] = [
        ("previous design (stale sensors, end-of-step current)", "implicitfast", prev, {}),
        ("+ reading at the tick", "implicitfast", fresh, {}),
        ("+ torque from the step's mean current", "implicitfast", {**fresh, "mean": True}, {}),
        ("+ mid-step motor speed (the shipped motor)", "implicitfast", new, {}),
        ("+ RK4 (the shipped default family)", "rk4", new, {}),
        ("RK4 with the previous motor, reading at the tick", "rk4", fresh, {}),
        ("dropped: shipped motor + implicit velocity derivative (joint damping)",
         "implicitfast", {**new, "damping": True}, {}),
        ("dropped: shipped motor, contact solref 2 ms", "implicitfast", new, {"solref": 0.002}),
        ("dropped: shipped motor, contact solref 20 ms", "implicitfast", new,
         {"solref": 0.02}),
        ("dropped: shipped motor, noslip 20 iterations", "implicitfast", new,
         {"opt": {"noslip_iterations": 20}}),
        ("dropped: shipped motor, pose read half a step back (q − h v/2)", "implicitfast", new,
         {"half_step": True}),
    ]
    rows = []
    for label, integ, motor, extra in variants:
        # a change of the model (contact time constant, noslip) against its own converged run
        model_change = {k: v for k, v in extra.items() if k in ("solref", "opt")}
        own = {name: _ablation_run(sc, REFERENCE[1], REFERENCE[0], None, **model_change)
               for name, sc in scs.items()} if model_change else refs
        for dt in args.timesteps:
            row = {"variant": label, "integrator": integ, "timestep_s": dt, "errors": {}}
            for name, sc in scs.items():
                row["errors"][name] = errors(_ablation_run(sc, dt, integ, motor, **extra),
                                             own[name])
            row["within_budget"] = all(within(e) for e in row["errors"].values())
            rows.append(row)
            print(f"  {label[:60]:60s} {integ:12s} {dt * 1e3:5.3g} ms  "
                  + "  ".join(f"{n}: {e['position_rms_m'] * 1e3:.4f} mm "
                              f"{e['wheel_speed_max_percent']:.3f} %"
                              for n, e in row["errors"].items()), flush=True)
    return {"mujoco_version": mujoco.mj_versionString(), "load_average": list(os.getloadavg()),
            "reference": list(REFERENCE), "rows": rows}


def ablation_markdown(fig: dict) -> str:
    names = list(fig["rows"][0]["errors"])
    head = ("| change | integrator | dt [ms] | "
            + " | ".join(f"{n}: pos RMS / max [mm], ω_wheel [%]" for n in names)
            + " | budget |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in fig["rows"]:
        cells = [f"{e['position_rms_m'] * 1e3:.4f} / {e['position_max_m'] * 1e3:.3f}, "
                 f"{e['wheel_speed_max_percent']:.3f}" for e in r["errors"].values()]
        lines.append(f"| {r['variant']} | {r['integrator']} | {r['timestep_s'] * 1e3:g} | "
                     + " | ".join(cells) + f" | {'yes' if r['within_budget'] else 'no'} |")
    return "\n".join(lines) + "\n"


def _floats(text: str, scale: float = 1.0) -> list[float]:
    return [float(v) * scale for v in text.split(",")]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cases", default="circle,eight,fast", type=lambda s: s.split(","))
    ap.add_argument("--integrators", default="euler,implicitfast,implicit,rk4",
                    type=lambda s: s.split(","))
    ap.add_argument("--timesteps-ms", dest="timesteps", default=[2.5e-4, 5e-4, 1e-3, 2e-3],
                    type=lambda s: _floats(s, 1e-3))
    ap.add_argument("--actuators", default="plugin,native,python", type=lambda s: s.split(","))
    ap.add_argument("--baseline", metavar="DIR")
    ap.add_argument("--ablation", action="store_true")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--markdown", metavar="PATH")
    args = ap.parse_args(argv)
    if "plugin" in args.actuators and args.actuators[0] != "plugin":
        args.actuators = ["plugin"] + [a for a in args.actuators if a != "plugin"]
    print(f"MuJoCo {mujoco.mj_versionString()}, load {os.getloadavg()[0]:.1f}; reference: "
          f"{REFERENCE[0]} at {REFERENCE[1] * 1e3:g} ms; budget: position RMS <= "
          f"{BUDGET_POSITION_RMS_M * 1e3:g} mm, wheel speed <= {BUDGET_WHEEL_SPEED_PERCENT:g} % "
          "of peak", flush=True)
    build: Callable[[argparse.Namespace], dict] = ablation if args.ablation else table
    fig = build(args)
    text = (ablation_markdown if args.ablation else table_markdown)(fig)
    print(text)
    if not args.ablation:
        spread = fig["reference_vs_implicitfast_same_step"]
        print("converged run (RK4) vs implicitfast at the same step: "
              + ", ".join(f"{n} {e['position_rms_m'] * 1e3:.4f} mm "
                          f"{e['wheel_speed_max_percent']:.3f} %" for n, e in spread.items()))
        best = fig["cheapest_within_budget"]
        print(f"cheapest setting within the budget: {best}; shipped default "
              f"{DEFAULT_INTEGRATOR} at {DEFAULT_TIMESTEP_S * 1e3:g} ms: "
              + ("the same" if best and best["integrator"] == DEFAULT_INTEGRATOR
                 and best["timestep_s"] == DEFAULT_TIMESTEP_S else "NOT the same"))
        if "shipped_over_previous_default" in fig:
            print(f"circle loop, shipped default / previous default setting (implicitfast "
                  f"0.25 ms, this code), min of {args.repeat} interleaved: "
                  f"{fig['shipped_over_previous_default']:.3f}")
        if "shipped_over_baseline" in fig:
            print(f"circle loop, shipped default / {args.baseline} at its own default: "
                  f"{fig['shipped_over_baseline']:.3f} ({fig['baseline_circle_wall_s']:.3f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=2, default=float) + "\n")
    if args.markdown:
        Path(args.markdown).write_text(text)


if __name__ == "__main__":
    main()
