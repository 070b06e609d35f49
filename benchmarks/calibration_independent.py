"""The fit on logs of an independent model (tests/independent_robot.py: eq. 1–4 with scipy's
solve_ivp, exact stick-slip dry friction, an input delay, PWM and encoder quantisation),
20 robots; prints the largest error per parameter and the 95 % intervals' coverage.

Run from the repository root::

    PYTHONPATH=. python benchmarks/calibration_independent.py [--robots 20] [--seconds 10] \
        [--workers 2]

Each robot: drawn ±20 % off Table 2 (``calibration.trials.drawn_robot``, seed 100 + k), dry
friction 0.03–0.05 N·m per motor and a delay of 2–20 ms drawn from the same seed; driven
by a zero-mean multisine of 6 V peak per side (0.2–8 Hz, tones alternating between the
sides) at 250 Hz; logged through 1000-step PWM, 4096 counts per wheel turn (speeds from
count differences over one sample), 10 mA current noise and 1 mm pose noise. The fit is the
analytic one (``fit_log``: the independent model has no MuJoCo contacts to refine on).
Targets (the issue): R, L, K_e, K_t·η within 3 %, τ_c·η within 10 %, the delay within 1 ms,
coverage ≥ 90 %.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from independent_robot import Extras, multisine, simulate

from ddwmr_twin.calibration.fit import fit_log
from ddwmr_twin.calibration.trials import drawn_robot, fit_target

MOTOR = ("resistance_ohm", "inductance_h", "back_emf_constant_vs", "torque_constant_nm_per_a")


def robot(seed: int):
    import dataclasses

    rng = np.random.default_rng(seed)
    p = drawn_robot(seed)
    return dataclasses.replace(
        p, right=dataclasses.replace(p.right, coulomb_friction_nm=rng.uniform(0.03, 0.05)),
        left=dataclasses.replace(p.left, coulomb_friction_nm=rng.uniform(0.03, 0.05)),
        input_delay_s=rng.uniform(0.002, 0.02))


def one_robot(k: int, seconds: float) -> dict:
    """Robot k's log fitted: per free parameter its error and whether its 95 % interval
    covers the truth (``None``: no interval, a degenerate standard error), the fit's time
    [s], its misfit warnings and what it held of the motors, friction and delay."""
    seed = 100 + k
    truth = robot(seed)
    t, u = multisine(seconds, 250.0, amplitude_v=6.0, seed=seed)
    log = simulate(truth, t, u, extras=Extras(current_noise_a=0.01, pose_noise_m=0.001,
                                              seed=seed))
    t0 = time.perf_counter()
    f = fit_log(log)
    out = {"time_s": time.perf_counter() - t0, "warnings": len(f.warnings), "rows": [],
           "held": []}
    for n in f.free:
        v = fit_target(truth, n)
        key = n.rpartition(".")[2]
        err = abs(f.estimate[n] - v) if key == "input_delay_s" else abs(f.estimate[n] / v - 1)
        iv = f.interval_95.get(n)
        out["rows"].append((key, err, None if iv is None else bool(iv[0] <= v <= iv[1])))
    for n in f.held:
        if n.rpartition(".")[2] in (*MOTOR, "coulomb_friction_nm", "input_delay_s"):
            out["held"].append(f"robot {k}: {n} held ({f.held[n]})")
    return out


def progress(k: int, r: dict) -> dict:
    """Robot k's result, its line printed at once (a long run shows how far it got)."""
    worst = ", ".join(f"{key} {1e3 * e:.2f} ms" if key == "input_delay_s" else
                      f"{key} {100 * e:.2f} %" for key, e, _ in r["rows"]
                      if key in (*MOTOR, "coulomb_friction_nm", "input_delay_s"))
    print(f"robot {k}: fit {r['time_s']:.1f} s; {worst}", flush=True)
    return r


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=1,
                    help="processes fitting robots side by side (results in robot order)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            results = [progress(k, r) for k, r in enumerate(
                pool.map(one_robot, range(args.robots), [args.seconds] * args.robots))]
    else:
        results = [progress(k, one_robot(k, args.seconds)) for k in range(args.robots)]
    errors: dict[str, list[float]] = {}
    covered: dict[str, list[bool]] = {}
    no_interval = 0
    for r in results:
        for line in r["held"]:
            print(line)
        for key, err, cov in r["rows"]:
            errors.setdefault(key, []).append(err)
            covered.setdefault(key, []).append(bool(cov))
            no_interval += cov is None
    times = [r["time_s"] for r in results]
    warnings = sum(r["warnings"] for r in results)
    print(f"{args.robots} robots, {args.seconds:g} s at 250 Hz each; fit {min(times):.1f}–"
          f"{max(times):.1f} s per log; misfit warnings on these clean logs: {warnings}; "
          f"{time.perf_counter() - t0:.0f} s in all with {args.workers} worker(s)")
    print(f"{'parameter':<28}{'largest error':>16}{'median':>12}{'coverage':>12}")
    for key in errors:
        e = max(errors[key])
        m = float(np.median(errors[key]))
        text = f"{1e3 * e:.3f} ms" if key == "input_delay_s" else f"{100 * e:.2f} %"
        med = f"{1e3 * m:.3f} ms" if key == "input_delay_s" else f"{100 * m:.2f} %"
        c = covered[key]
        print(f"{key:<28}{text:>16}{med:>12}{sum(c):>6}/{len(c):<5}")
    allc = [x for c in covered.values() for x in c]
    print(f"pooled coverage of the 95 % intervals: {100 * np.mean(allc):.1f} % of {len(allc)}"
          f" ({no_interval} without an interval, counted as not covering)")


if __name__ == "__main__":
    main()
