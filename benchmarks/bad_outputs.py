"""How fast a bad output path or bad calibration input is refused, against the 0.3 s target.

Each command runs as a fresh interpreter (as a user starts it), ``--repeat`` times after one
unmeasured warm-up; the median wall time is reported with the exit code (it must be 2) and
the heavy libraries it loaded (none of mujoco, control, scipy, rerun, matplotlib may load
before the refusal). The unwritable folder is ``/sys`` (sysfs refuses even root, who passes
``os.access``). The machine is shared: say the load beside the figures (printed).

Usage::

    PYTHONPATH=. python benchmarks/bad_outputs.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CAR = Path(__file__).resolve().parents[1] / "tests" / "data" / "car" / "car.xml"
"""A user's robot (MuJoCo's car): its outputs are refused before its file is read."""
HEAVY = ("mujoco", "control", "scipy", "rerun", "matplotlib", "numpy")
TARGET_S = 0.3

_PROBE = ("import atexit, runpy, sys\n"
          "names = {names!r}\n"
          "atexit.register(lambda: sys.__stderr__.write("
          "'LOADED:' + ','.join(n for n in names if n in sys.modules) + '\\n'))\n"
          "sys.argv = ['ddwmr_twin', *{argv!r}]\n"
          "runpy.run_module('ddwmr_twin', run_name='__main__')\n")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _once(argv: list[str], env: dict[str, str]) -> tuple[float, int, str]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "ddwmr_twin", *argv], capture_output=True,
                         text=True, env=env, timeout=300)
    return time.perf_counter() - t0, out.returncode, out.stderr.strip()


def _loaded(argv: list[str], env: dict[str, str]) -> list[str]:
    code = _PROBE.format(names=HEAVY, argv=argv)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=300)
    for line in out.stderr.splitlines():
        if line.startswith("LOADED:"):
            return [n for n in line[7:].split(",") if n]
    return []


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    env = _env()
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "log.csv"
        made = subprocess.run([sys.executable, "-m", "ddwmr_twin", "excitation", "--plant",
                               "analytic", "--duration", "1", "--log", str(log), "--quiet"],
                              env=env, capture_output=True, text=True, timeout=300)
        if made.returncode != 0:
            print(f"could not make the log: {made.stderr.strip()}")
            return 1
        cases = [
            ("run --json /sys/x.json", ["circle", "--json", "/sys/x.json"]),
            ("run --log /sys/x.csv", ["circle", "--log", "/sys/x.csv"]),
            ("run --plots /sys/figs", ["circle", "--plots", "/sys/figs"]),
            ("study --json /sys/x.json", ["eight", "--samples", "4", "--json", "/sys/x.json"]),
            ("compare-controllers --json /sys/x.json",
             ["compare-controllers", "eight", "--json", "/sys/x.json"]),
            ("fit --json /sys/x.json", ["fit", str(log), "--json", "/sys/x.json"]),
            ("fit (no such log)", ["fit", str(Path(tmp) / "none.csv")]),
            ("fit --fix no_such_name", ["fit", str(log), "--fix", "no_such_name"]),
            ("fit --validate (no such log)",
             ["fit", str(log), "--validate", str(Path(tmp) / "none.csv")]),
            ("fit --robot car.xml --toml /sys/x.toml",
             ["fit", str(log), "--robot", str(CAR), "--toml", "/sys/x.toml"]),
            ("replay --record /sys/x.rrd", ["replay", str(log), "--record", "/sys/x.rrd"]),
            ("replay --robot car.xml --json /sys/x.json",
             ["replay", str(log), "--robot", str(CAR), "--json", "/sys/x.json"]),
            ("tune --out /sys/x.toml", ["tune", "circle", "--out", "/sys/x.toml"]),
            ("tune --export /sys/g.h",
             ["tune", "circle", "--out", str(Path(tmp) / "t.toml"), "--export", "/sys/g.h"]),
            ("robot car.xml --json /sys/x.json", ["robot", str(CAR), "--json", "/sys/x.json"]),
            ("run --robot car.xml --record /sys/x.rrd",
             ["circle", "--robot", str(CAR), "--record", "/sys/x.rrd"]),
        ]
        ok = True
        print(f"refusals, median of {args.repeat} fresh interpreters (target <= {TARGET_S} s)")
        _once(["--help"], env)
        base = statistics.median(_once(["--help"], env)[0] for _ in range(args.repeat))
        print(f"  {'(for scale: --help)':<40} {base:6.3f} s")
        for label, argv in cases:
            _once(argv, env)                       # warm-up
            runs = [_once(argv, env) for _ in range(args.repeat)]
            med = statistics.median(r[0] for r in runs)
            codes = {r[1] for r in runs}
            heavy = [n for n in _loaded(argv, env) if n != "numpy"]
            good = codes == {2} and med <= TARGET_S and not heavy
            ok &= good
            print(f"  {label:<40} {med:6.3f} s  exit {','.join(map(str, sorted(codes)))}  "
                  f"heavy imports: {', '.join(heavy) or 'none'}  {'ok' if good else 'MISSED'}")
            print(f"      {runs[0][2].splitlines()[-1][:150]}")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(load average {load:.2f})")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
