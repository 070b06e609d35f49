"""Long run: a one-hour simulated eight on the MuJoCo twin, twice, no recording.

Measures, per run, the wall time of ``ddwmr_twin.run`` and the process's peak resident memory
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``, the high-water mark since start: the first
run's figure is the one that counts, later runs can only raise it), and reports the tracking
errors after the start transient (max and RMS, and the max over the first and the last tenth
of the run, to show the error does not drift) and the size of the result arrays. The runs use
the same seed and must agree bit for bit (a SHA-256 of every time series of the result, the
measured ones included).

Usage: python benchmarks/long_run.py [--duration S] [--repeat N] [--plant P]
       [--sensors ideal|realistic] [--seed K] [--json PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import resource
import sys
import time
from typing import Any

import numpy as np

from ddwmr_twin import load_scenario, run
from ddwmr_twin.sim.sensors import SensorConfig

_ARRAYS = ("time_s", "x_m", "y_m", "theta_rad", "nu_m_s", "omega_rad_s", "nu_ref_m_s",
           "omega_ref_rad_s", "voltage_v", "current_a", "wheel_speed_rad_s")


def _rss_mb() -> float:
    """Peak resident set size of this process so far [MB] (ru_maxrss is in kB on Linux)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform != "darwin" else peak / 2**20


def _errors(result: Any, settle_s: float) -> dict[str, float]:
    t = result.time_s
    ep = np.hypot(result.x_m - result.x_ref_m, result.y_m - result.y_ref_m)
    et = np.abs(np.remainder(result.theta_rad - result.theta_ref_rad + math.pi, 2 * math.pi)
                - math.pi)
    ss = t >= settle_s
    span = t[-1] - settle_s
    first = ss & (t < settle_s + 0.1 * span)
    last = t >= t[-1] - 0.1 * span
    return {
        "max_position_error_m": float(ep[ss].max()),
        "rms_position_error_m": float(np.sqrt(np.mean(ep[ss] ** 2))),
        "max_heading_error_rad": float(et[ss].max()),
        "max_position_error_first_tenth_m": float(ep[first].max()),
        "max_position_error_last_tenth_m": float(ep[last].max()),
        "final_position_error_m": float(ep[-1]),
    }


def _array_bytes(result: Any) -> int:
    """Bytes of every NumPy array the result holds (its fields and the measured series)."""
    fields = (getattr(result, f.name) for f in dataclasses.fields(result))
    measured = result.info.get("measured", {}).values()
    return sum(a.nbytes for a in (*fields, *measured) if isinstance(a, np.ndarray))


def _digest(result: Any) -> str:
    """SHA-256 of every time series of the run (bytes of the float64 arrays, in order), so
    runs compare bit for bit without keeping two results in memory."""
    h = hashlib.sha256()
    for name in _ARRAYS:
        h.update(np.ascontiguousarray(getattr(result, name)).tobytes())
    for name in sorted(result.info.get("measured", {})):
        h.update(np.ascontiguousarray(result.info["measured"][name]).tobytes())
    return h.hexdigest()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="simulated time [s]")
    ap.add_argument("--repeat", type=int, default=2, help="runs to compare (default 2)")
    ap.add_argument("--plant", default="mujoco", choices=("mujoco", "analytic"))
    ap.add_argument("--sensors", default="realistic", choices=("ideal", "realistic"))
    ap.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    ap.add_argument("--settle", type=float, default=5.0, help="start transient to skip [s]")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()

    base = load_scenario("eight")
    sc = base.with_changes(
        duration_s=args.duration,
        extra={**base.extra, "sensors": SensorConfig.preset(args.sensors, seed=args.seed)})
    rss0 = _rss_mb()
    runs: list[dict[str, Any]] = []
    first: str | None = None
    for i in range(args.repeat):
        t0 = time.perf_counter()
        res = run(sc, plant=args.plant)
        wall = time.perf_counter() - t0
        fig = {"run": i + 1, "wall_time_s": wall, "loop_wall_time_s": res.wall_time_s,
               "peak_rss_mb": _rss_mb(), "samples": res.n_samples,
               "result_arrays_mb": _array_bytes(res) / 2**20,
               **_errors(res, args.settle)}
        digest = _digest(res)
        fig["sha256"] = digest
        if first is None:
            first = digest
        else:
            fig["identical_to_run_1"] = digest == first
        runs.append(fig)
        print(f"run {i + 1}: {args.duration:g} s {args.plant} eight ({args.sensors} sensors, "
              f"seed {args.seed}) in {wall:.1f} s wall ({args.duration / wall:.0f}× real "
              f"time), peak RSS {fig['peak_rss_mb']:.0f} MB (before: {rss0:.0f} MB), "
              f"result arrays {fig['result_arrays_mb']:.0f} MB")
        print(f"   position error after {args.settle:g} s: max "
              f"{fig['max_position_error_m'] * 1e3:.2f} mm, RMS "
              f"{fig['rms_position_error_m'] * 1e3:.3f} mm; first/last tenth max "
              f"{fig['max_position_error_first_tenth_m'] * 1e3:.2f} / "
              f"{fig['max_position_error_last_tenth_m'] * 1e3:.2f} mm; heading max "
              f"{fig['max_heading_error_rad']:.4f} rad")
        if "identical_to_run_1" in fig:
            print(f"   bit-for-bit identical to run 1: {fig['identical_to_run_1']}")
        del res
    out = {"scenario": "eight", "plant": args.plant, "duration_s": args.duration,
           "sensors": args.sensors, "seed": args.seed, "rss_before_mb": rss0, "runs": runs}
    if args.json:
        from ddwmr_twin.io.outputs import atomic_write_text

        atomic_write_text(args.json, json.dumps(out, indent=2) + "\n")
    if any(r.get("identical_to_run_1") is False for r in runs):
        sys.exit(1)


if __name__ == "__main__":
    main()
