"""How long ``fit`` takes on a 20 s log at 500 Hz (target ≤ 10 s on the project's 2-core
machine) and on a real drivetrain's 45 s at 200 Hz (target ≤ 30 s on one core); prints the
figures.

Run from the repository root::

    PYTHONPATH=. python benchmarks/fit_speed.py

The log: the ``excitation`` scenario (20 s, 500 Hz: 10 001 samples) on the MuJoCo twin of a
robot drawn ±20 % off nominal (seed 1), through the realistic sensor chain, written as CSV.
Timed: the whole command ``python -m ddwmr_twin fit LOG --json fit.json`` (start-up, reading
the CSV, the analytic fit, its refinement on the MuJoCo twin, the JSON), once; and in this
process, twice each, the analytic fit alone (``fit_log``) and with the refinement
(``fit_twin``). Then the four runs of ``tests/data/real/miamibeachbots_2023_drivetrain.json``
(WPILib SysId, 45.0 s at 200 Hz, 8996 samples, no currents, no pose) fitted together by the
whole command, with the MuJoCo refinement and without (``--twin none``), once each.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ddwmr_twin as dt
from ddwmr_twin.calibration.fit import fit_log
from ddwmr_twin.calibration.logs import log_from_result
from ddwmr_twin.calibration.refine import fit_twin
from ddwmr_twin.calibration.trials import drawn_robot, fit_target
from ddwmr_twin.io.log_csv import read_csv_log, write_csv_log
from ddwmr_twin.sim.sensors import SensorConfig

TARGET_S = 10.0
REAL_TARGET_S = 30.0
REAL_LOG = Path(__file__).resolve().parents[1] / "tests" / "data" / "real" / \
    "miamibeachbots_2023_drivetrain.json"


def main() -> None:
    truth = drawn_robot(1)
    sc = dt.load_scenario("excitation")
    sc = sc.with_changes(extra={**sc.extra, "sensors": SensorConfig.preset("realistic")})
    log = log_from_result(dt.run(sc, plant="mujoco", params=truth))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "excitation.csv"
        write_csv_log(log, path)
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-m", "ddwmr_twin", "fit", str(path), "--json",
                              str(Path(tmp) / "fit.json"), "--quiet"], capture_output=True,
                             text=True)
        command_s = time.perf_counter() - t0
        if out.returncode != 0:
            raise SystemExit(f"fit failed: {out.stderr}")
        log = read_csv_log(path)
    alone, refined = [], []
    for _ in range(2):
        t0 = time.perf_counter()
        f = fit_log(log)
        alone.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        g = fit_twin(log)
        refined.append(time.perf_counter() - t0)

    def worst(fit):
        return 100 * max(abs(fit.estimate[n] / fit_target(truth, n) - 1.0) for n in fit.free
                         if fit_target(truth, n) != 0.0)

    print(f"log: {log.describe()}")
    print(f"fit command (start-up, CSV, fit, JSON): {command_s:.1f} s (target <= "
          f"{TARGET_S:g} s): {'ok' if command_s <= TARGET_S else 'MISSED'}")
    print(f"fit_log alone: {min(alone):.1f} s / {max(alone):.1f} s "
          f"({f.optimizer['evaluations']} model evaluations, {len(f.free)} parameters + "
          f"{f.optimizer['nuisance_parameters']} nuisance)")
    print(f"fit_twin (refined on the MuJoCo twin): {min(refined):.1f} s / {max(refined):.1f} s "
          f"({g.refinement['steps']} steps)")
    print(f"largest error of a fitted parameter (MuJoCo-made log): analytic fit "
          f"{worst(f):.2f} %, refined {worst(g):.2f} %")
    with tempfile.TemporaryDirectory() as tmp:
        for twin in ("none", "mujoco"):
            t0 = time.perf_counter()
            out = subprocess.run([sys.executable, "-m", "ddwmr_twin", "fit", str(REAL_LOG),
                                  "--twin", twin, "--json", str(Path(tmp) / "real.json"),
                                  "--quiet"], capture_output=True, text=True)
            real_s = time.perf_counter() - t0
            if out.returncode != 0:
                raise SystemExit(f"fit of the real log failed: {out.stderr}")
            print(f"fit command, real drivetrain 45.0 s at 200 Hz (4 SysId runs), --twin {twin}: "
                  f"{real_s:.1f} s (target <= {REAL_TARGET_S:g} s): "
                  f"{'ok' if real_s <= REAL_TARGET_S else 'MISSED'}")


if __name__ == "__main__":
    main()
