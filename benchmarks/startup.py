"""Start-up time of the command line and of ``import ddwmr_twin``, against their targets.

Each command runs as a fresh subprocess (a new interpreter, as a user starts it), ``--repeat``
times after one unmeasured warm-up (file caches, ``.pyc`` files); the medians are reported:

- ``python -m ddwmr_twin --help``  (target ≤ 0.3 s)
- ``python -m ddwmr_twin --list``  (target ≤ 0.3 s: it reads and validates every built-in
  scenario)
- ``python -c "import ddwmr_twin"`` (target ≤ 0.5 s)
- ``python -c "pass"``: the bare interpreter, for scale (no target).

It also names the heavy libraries (mujoco, control, scipy, rerun, matplotlib) each command
imports, so a regression shows where it comes from. The machine is shared: run it on an idle
machine for figures to quote. Exit code 1 if a median misses its target.

Usage::

    PYTHONPATH=. python benchmarks/startup.py [--repeat 7] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

HEAVY = ("mujoco", "control", "scipy", "rerun", "matplotlib", "numpy")
"""Libraries whose import is reported per command."""

_PROBE = ("import atexit, sys\n"
          "def _heavy():\n"
          "    names = {HEAVY!r}\n"
          "    got = sorted(n for n in names if n in sys.modules)\n"
          "    sys.__stderr__.write('HEAVY:' + ','.join(got) + '\\n')\n"
          "atexit.register(_heavy)\n")

COMMANDS: tuple[tuple[str, list[str], float | None], ...] = (
    ("python -c pass", ["-c", "pass"], None),
    ("import ddwmr_twin", ["-c", "import ddwmr_twin"], 0.5),
    ("python -m ddwmr_twin --help", ["-m", "ddwmr_twin", "--help"], 0.3),
    ("python -m ddwmr_twin --list", ["-m", "ddwmr_twin", "--list"], 0.3),
)
"""(label, interpreter arguments, target [s] or None)."""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _once(args: list[str], env: dict[str, str]) -> float:
    """Wall time of one ``python *args`` [s]; raises if it fails."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env,
                         timeout=120)
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"python {' '.join(args)} failed ({out.returncode}): "
                           f"{out.stderr.strip()[-500:]}")
    return dt


def _heavy_imports(args: list[str], env: dict[str, str]) -> list[str]:
    """The :data:`HEAVY` libraries loaded by the end of ``python *args`` (a separate,
    unmeasured run with an exit hook)."""
    probe = _PROBE.format(HEAVY=HEAVY)
    if args[0] == "-c":
        cmd = ["-c", probe + args[1]]
    else:  # -m module argv...
        cmd = ["-c", probe + "import runpy, sys; sys.argv = ['x', *" + repr(args[2:]) + "]; "
               "runpy.run_module(" + repr(args[1]) + ", run_name='__main__')"]
    out = subprocess.run([sys.executable, *cmd], capture_output=True, text=True, env=env,
                         timeout=120)
    for line in out.stderr.splitlines():
        if line.startswith("HEAVY:"):
            return [n for n in line[6:].split(",") if n]
    return []


def measure(repeat: int) -> dict[str, Any]:
    """Median wall times [s] of :data:`COMMANDS` and their targets."""
    env = _env()
    rows = []
    for label, args, target in COMMANDS:
        _once(args, env)  # warm-up
        runs = [_once(args, env) for _ in range(repeat)]
        med = statistics.median(runs)
        rows.append({"command": label, "runs_s": runs, "median_s": med, "target_s": target,
                     "within_target": target is None or med <= target,
                     "heavy_imports": _heavy_imports(args, env)})
    return {"repeat": repeat, "python": sys.version.split()[0], "cpu_count": os.cpu_count(),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
            "commands": rows}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the figures; exit code 1 if a target is missed."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=7, help="runs of each command (default 7)")
    p.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error("--repeat must be >= 1")
    r = measure(args.repeat)
    load = r["load_average"]
    print(f"start-up, median of {r['repeat']} fresh interpreters (Python {r['python']}, "
          f"{r['cpu_count']} cores, load average {load[0]:.2f} at the end)" if load else "")
    for row in r["commands"]:
        target = f"target <= {row['target_s']:g} s" if row["target_s"] is not None else ""
        verdict = "" if row["target_s"] is None else ("  ok" if row["within_target"]
                                                      else "  MISSED")
        heavy = ", ".join(row["heavy_imports"]) or "none"
        print(f"  {row['command']:<30} {row['median_s']:6.3f} s  {target:<16}{verdict:<8}"
              f" imports: {heavy}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n", encoding="utf-8")
    return 0 if all(row["within_target"] for row in r["commands"]) else 1


if __name__ == "__main__":
    sys.exit(main())
