"""Two public real drivetrain logs (tests/data/real/README.md): train on the forward runs,
predict the backward runs; the twin's held-out wheel-speed RMS beside the kS/kV/kA baseline
fitted to the same forward runs. Prints one table row per log and plant.

Run from the repository root::

    PYTHONPATH=. python benchmarks/calibration_real.py

Per log: ``fit`` of its ``slow-forward`` and ``fast-forward`` runs (wheel radii from the
file's ``unitsPerRotation``, everything else from Table 2 as any user starts), then both
backward runs replayed as ``replay`` replays them, on the analytic plant (``--twin none``)
and on the MuJoCo twin (the refinement and the replay; its caster robot is not these
six-wheel drivetrains: where it tips or fails, it says so). "pooled" is the RMS over both
wheels and both held-out runs, sample-weighted; the ratio is twin/baseline (below 1: the twin
predicts better).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from ddwmr_twin.calibration.refine import fit_twin
from ddwmr_twin.calibration.validate import validate_runs
from ddwmr_twin.io.log_files import read_logs
from ddwmr_twin.model.params import PAPER_PARAMS

REAL = Path(__file__).resolve().parents[1] / "tests" / "data" / "real"
SPEEDS = ("wheel_speed_right_rad_s", "wheel_speed_left_rad_s")


def pooled(rows: list[dict], key: str) -> float:
    num = sum(row[key][s]["rms"] ** 2 * row["samples"] for row in rows for s in SPEEDS)
    den = sum(row["samples"] for row in rows for _ in SPEEDS)
    return float(np.sqrt(num / den))


def main() -> None:
    print("| log | plant | fit [s] | run | twin RMS R / L [rad/s] | baseline RMS R / L | "
          "twin/baseline |")
    print("|---|---|---|---|---|---|---|")
    for path in sorted(REAL.glob("*.json")):
        train = read_logs(f"{path}:slow-forward,fast-forward")
        held = read_logs(f"{path}:slow-backward,fast-backward").logs
        r = train.wheel_radius_m
        start = dataclasses.replace(
            PAPER_PARAMS, right=dataclasses.replace(PAPER_PARAMS.right, wheel_radius_m=r),
            left=dataclasses.replace(PAPER_PARAMS.left, wheel_radius_m=r))
        for plant in ("analytic", "mujoco"):
            t0 = time.perf_counter()
            f = fit_twin(train.logs, start=start, plant=None if plant == "analytic" else plant,
                         validate=held)
            fit_s = time.perf_counter() - t0
            note = ""
            if f.refinement is not None and not f.refinement["accepted"]:
                note = f" (not refined: {f.refinement['reason'][:60]}…)"
            try:
                rows = validate_runs(f, held, plant=plant)
            except Exception as exc:             # the twin failed on a held-out run
                print(f"| {path.stem} | {plant} | {fit_s:.1f} | – | replay failed: {exc} | | |")
                continue
            for row in rows:
                t, b = row["twin"], row["baseline"]
                print(f"| {path.stem} | {plant}{note} | {fit_s:.1f} | "
                      f"{row['run'].rsplit(':', 1)[1]} | {t[SPEEDS[0]]['rms']:.3f} / "
                      f"{t[SPEEDS[1]]['rms']:.3f} | {b[SPEEDS[0]]['rms']:.3f} / "
                      f"{b[SPEEDS[1]]['rms']:.3f} | {row['wheel_speed_rms_ratio']:.3f} |")
            tw, bl = pooled(rows, "twin"), pooled(rows, "baseline")
            print(f"| {path.stem} | {plant} | | pooled | {tw:.3f} | {bl:.3f} | {tw / bl:.3f} |")


if __name__ == "__main__":
    main()
