"""The figures behind the run warnings' thresholds (docs/warnings.md), measured.

For each case: every check's figure (:func:`ddwmr_twin.sim.diagnostics.run_figures`, the
value a warning compares with its limit) and which warnings fire. The cases are the paper's
runs (which must raise none), ±10 % plant samples of the eight (the paper's own uncertainty:
the worst of N samples), other controllers and starts, and cases built to trip each check:
the heavy mismatch, a reference faster than the robot, a centre of mass near the axle
(tipping), a current limit, a push and a slippery patch.

Usage: python benchmarks/warning_figures.py [--samples 20] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
import tomllib

from ddwmr_twin import load_scenario, run
from ddwmr_twin.io.resources import scenario_dir
from ddwmr_twin.sim.diagnostics import CHECKS, run_figures, run_warnings
from ddwmr_twin.sim.scenario import Scenario, scenario_from_dict
from ddwmr_twin.studies.sample import spec_for

HEAVY = {"chassis_mass_kg": 47.0, "chassis_yaw_inertia_kgm2": 1.5}
"""A robot 3× heavier than Table 2's (48 kg in all) with 32 kg of payload spread over the
chassis (yaw inertia 1.5 kg·m²), the controller designed on Table 2."""
DASH = {"type": "spline", "times_s": [0.0, 3.0, 4.0, 8.0],
        "waypoints_m": [[0.0, 0.0], [0.8, 0.0], [4.0, 0.0], [4.5, 0.3]]}
"""A spline that asks for an impossible dash (3.2 m in 1 s) and then comes to rest."""


def _table(name: str) -> dict:
    return tomllib.loads((scenario_dir() / f"{name}.toml").read_text(encoding="utf-8"))


def _with(name: str, **tables) -> Scenario:
    d = _table(name)
    d.update(tables)
    d["name"] = f"{name}+"
    return scenario_from_dict(d)


def _controller(sc: Scenario, **changes) -> Scenario:
    return sc.with_changes(controller=dataclasses.replace(sc.controller, **changes))


def cases(samples: int, quick: bool) -> list[tuple[str, Scenario, dict]]:
    """(label, scenario, run() keywords)."""
    circle, eight = load_scenario("circle"), load_scenario("eight")
    out: list[tuple[str, Scenario, dict]] = [
        ("paper circle (twin)", circle, {}),
        ("paper eight (twin)", eight, {}),
        ("paper circle (analytic)", circle, {"plant": "analytic"}),
        ("paper eight (analytic)", eight, {"plant": "analytic"}),
        ("circle_realistic", load_scenario("circle_realistic"), {}),
        ("eight_realistic", load_scenario("eight_realistic"), {}),
    ]
    spec = spec_for(eight).with_overrides(samples=samples, seed=1)
    out += [(f"eight ±10 % sample {k}", eight, {"params": spec.sample_params(eight.params, k)})
            for k in range(samples)]
    out += [
        ("eight, kanayama", _controller(eight, type="kanayama"), {}),
        ("circle, kanayama", _controller(circle, type="kanayama"), {}),
        ("circle facing away, reversing",
         _controller(_with("circle", initial_pose={"x_m": 0.8, "y_m": 0.0,
                                                   "theta_rad": math.pi}),
                     allow_reverse=True), {}),
    ]
    if not quick:
        out.append(("eight, mpc (15 s)", _controller(eight, type="mpc"), {"duration_s": 15.0}))
    out += [
        ("heavy_payload_mismatch", load_scenario("heavy_payload_mismatch"), {}),
        ("circle, 3x heavier, design Table 2",
         _with("circle", parameters=HEAVY, controller_model={"base": "paper"}), {}),
        ("dash then rest", scenario_from_dict({"name": "dash", "mode": "tracking",
                                               "duration_s": 20.0, "reference": DASH}), {}),
        ("circle, CoM 2 cm ahead, design Table 2",
         _with("circle", parameters={"com_offset_m": 0.02},
               controller_model={"base": "paper"}), {}),
        ("circle, current limit 3 A", _with("circle", parameters={"current_limit_a": 3.0}), {}),
        ("fault_push", load_scenario("fault_push"), {}),
        ("fault_slip_patch", load_scenario("fault_slip_patch"), {}),
    ]
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=20, help="±10 %% samples of the eight")
    p.add_argument("--quick", action="store_true", help="leave the MPC out")
    args = p.parse_args()
    kinds = [k for k, *_ in CHECKS]
    short = {"voltage_chatter": "chatter/s", "voltage_saturation": "sat s",
             "wheel_slip": "slip m/s", "tipping": "tip margin", "current_limit": "I/I_lim",
             "model_mismatch": "mismatch", "reference_too_fast": "ref/limit"}
    limits = {k: lim for k, lim, *_ in CHECKS}
    t0 = time.perf_counter()
    print(f"{'case':<40}" + "".join(f"{short[k]:>11}" for k in kinds) + "  warnings")
    print(f"{'limit':<40}" + "".join(f"{limits[k]:>11.3g}" for k in kinds))
    worst_samples: dict[str, float] = {}
    for label, sc, kw in cases(args.samples, args.quick):
        result = run(sc, **kw)
        figs = run_figures(sc, result)
        fired = [w["kind"] for w in run_warnings(sc, result)]
        cells = "".join(f"{figs[k].value:>11.3g}" if k in figs else f"{'-':>11}" for k in kinds)
        print(f"{label:<40}{cells}  {', '.join(fired) or 'none'}", flush=True)
        if label.startswith("eight ±10 %"):
            for k, f in figs.items():
                worse = min if k == "tipping" else max
                worst_samples[k] = worse(worst_samples.get(k, f.value), f.value)
    if worst_samples:
        cells = "".join(f"{worst_samples[k]:>11.3g}" if k in worst_samples else f"{'-':>11}"
                        for k in kinds)
        print(f"{f'worst of the {args.samples} ±10 % samples':<40}{cells}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"({time.perf_counter() - t0:.0f} s, load average {load:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
