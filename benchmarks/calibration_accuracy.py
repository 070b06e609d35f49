"""How well ``fit`` recovers robots drawn ±20 % off nominal, and how a held-out log replays
with the fitted parameters; prints the figures.

Run from the repository root::

    PYTHONPATH=. python benchmarks/calibration_accuracy.py

1. Logs of the analytic plant (the model class the fit assumes: the truth is exactly
   representable), the ``excitation`` scenario (20 s, 500 Hz), 20 robots (seeds 0-19):
   noiseless, and through the realistic sensor chain (4096-count encoders, current noise
   σ 0.02 A, pose fixes at 100 Hz σ 1 mm / 2 mrad, one period of latency; seed k): the
   largest error of any fitted parameter, and how often the 95 % intervals cover the truth.
   (tests/test_calibration.py runs the realistic case on 6 s logs.)
2. The same on logs of the MuJoCo twin (20 robots, noiseless and realistic): the twin has
   what the fit's model lacks (contact compliance, the centre-of-mass offset, the motor
   layer's per-step update). Each log is fitted as ``fit`` does (``fit_twin``: the analytic
   fit refined on the MuJoCo twin, :mod:`ddwmr_twin.calibration.refine`); the figures are
   given for the refined fit and, from the same runs, for the analytic fit before the
   refinement (its intervals are the refined ones moved back), whose errors are the model
   gap.
3. Held-out logs of 3 robots on the MuJoCo twin, replayed on the MuJoCo twin with the
   parameters fitted (``fit_twin``) to their (MuJoCo, realistic-sensor) excitation log and
   with Table 2:
   wheel-speed RMS error in % of the logged peak, for the eight (closed loop) with ideal
   sensors, a PRBS excitation with ideal sensors, and the eight through the realistic
   sensors (whose encoder noise alone is about 0.16 rad/s RMS).
"""

from __future__ import annotations

import time

import numpy as np

import ddwmr_twin as dt
from ddwmr_twin.calibration.fit import fit_log
from ddwmr_twin.calibration.logs import log_from_result
from ddwmr_twin.calibration.refine import fit_twin
from ddwmr_twin.calibration.replay import replay_log
from ddwmr_twin.calibration.trials import drawn_robot, fit_target
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.sim.sensors import SensorConfig


def log_of(truth, scenario, *, plant, sensors=None, seed=0):
    if sensors:
        scenario = scenario.with_changes(extra={**scenario.extra, "sensors":
                                                SensorConfig.preset(sensors, seed=seed)})
    return log_from_result(dt.run(scenario, plant=plant, params=truth))


def _summary(label: str, n: int, cover: dict[str, list[bool]], by_key: dict[str, float]) -> str:
    keys = sorted(by_key, key=by_key.get, reverse=True)
    pooled = [c for cs in cover.values() for c in cs]
    worst = min(cover, key=lambda p: sum(cover[p]))
    return (f"{label:38s} {n:3d} robots: 95 % intervals cover the truth in "
            f"{100 * np.mean(pooled):.1f} % of {len(pooled)} (fewest: {worst} "
            f"{sum(cover[worst])}/{len(cover[worst])}); largest error per parameter: "
            + ", ".join(f"{k} {100 * by_key[k]:.2f} %" for k in keys))


def accuracy(plant: str, n: int, sensors: str | None) -> list[str]:
    sc = dt.load_scenario("excitation")
    refine = plant == "mujoco"
    stats = {"refined": ({}, {}), "analytic fit": ({}, {})} if refine else {"": ({}, {})}
    times = []
    refused = []
    for k in range(n):
        truth = drawn_robot(k)
        log = log_of(truth, sc, plant=plant, sensors=sensors, seed=k)
        t0 = time.perf_counter()
        f = fit_twin(log) if refine else fit_log(log)
        times.append(time.perf_counter() - t0)
        if refine and not f.refinement["accepted"]:
            refused.append(f"robot {k}: {f.refinement['reason']}")
        for label, (cover, by_key) in stats.items():
            est = f.refinement["analytic_estimate"] if label == "analytic fit" else f.estimate
            for p in f.free:
                v = fit_target(truth, p)
                key = p.rpartition(".")[2]
                by_key[key] = max(by_key.get(key, 0.0), abs(est[p] / v - 1.0))
                lo, hi = (x - f.estimate[p] + est[p] for x in f.interval_95[p])
                cover.setdefault(p, []).append(lo <= v <= hi)
    rows = [_summary(f"{plant} {sensors or 'noiseless'} {label}".strip(), n, cover, by_key)
            for label, (cover, by_key) in stats.items()]
    rows.append(f"  (fit time per log {min(times):.1f}-{max(times):.1f} s)")
    if refine:
        rows.append(f"  refinement refused on {len(refused)} of {n} logs"
                    + "".join(f"\n    {r}" for r in refused))
    return rows


def prbs():
    return dt.scenario_from_dict({
        "mode": "open_loop", "duration_s": 20.0,
        "open_loop": {"excitation": {"type": "prbs", "amplitude_v": 1.5,
                                     "bit_period_s": 0.05, "order": 9}}}, name="prbs")


def held_out() -> list[str]:
    rows = []
    eight = dt.load_scenario("eight").with_changes(duration_s=20.0)
    for k in (100, 101, 102):
        truth = drawn_robot(k)
        f = fit_twin(log_of(truth, dt.load_scenario("excitation"), plant="mujoco",
                            sensors="realistic", seed=k))
        for label, sc, sensors in (("eight, ideal sensors", eight, None),
                                   ("PRBS 1.5 V, ideal sensors", prbs(), None),
                                   ("eight, realistic sensors", eight, "realistic")):
            log = log_of(truth, sc, plant="mujoco", sensors=sensors, seed=k)
            rep = replay_log(log, nominal=PAPER_PARAMS, fitted=f.params, plant="mujoco")
            d = rep.differences
            pct = {lb: max(d[lb][f"wheel_speed_{s}_rad_s"]["rms_percent_of_peak"]
                           for s in ("right", "left")) for lb in d}
            rows.append(f"robot {k}  {label:27s} wheel-speed RMS error (worse side): fitted "
                        f"{pct['fitted']:.2f} %, nominal {pct['nominal']:.2f} % of peak")
    return rows


def main() -> None:
    t0 = time.perf_counter()
    print("1-2. fit of excitation logs (20 s, 500 Hz), robots drawn ±20 % off nominal")
    for plant in ("analytic", "mujoco"):
        for sensors in (None, "realistic"):
            for row in accuracy(plant, 20, sensors):
                print("  " + row, flush=True)
    print("3. held-out logs (20 s) replayed on the MuJoCo twin")
    for row in held_out():
        print("  " + row, flush=True)
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
