"""Wall time of the whole command with and without ``--record``, and the overhead [%].

Times ``python -m ddwmr_twin SCENARIO`` (default ``circle``: 30 s simulated on the MuJoCo
twin) as a subprocess, alternating runs without and with ``--record OUT.rrd`` so drifting
machine load hits both alike, and reports the medians. Interpreter start-up, imports
(``rerun`` is imported only when recording), the simulation, the recording and the file
write are all inside the timing, as a user would see them.

Usage::

    PYTHONPATH=. python benchmarks/recording_overhead.py [--scenario circle] [--repeat 5]
        [--log-rate 50] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

BUDGET_PERCENT = 25.0
"""Accepted overhead of recording on the whole command [%]."""


def _time_command(args: list[str], env: dict[str, str]) -> float:
    """Wall time of one run of ``python -m ddwmr_twin *args`` [s]; raises if it fails."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "ddwmr_twin", *args], capture_output=True,
                         text=True, env=env, timeout=600)
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"ddwmr_twin {' '.join(args)} failed ({out.returncode}): "
                           f"{out.stderr.strip()[-500:]}")
    return dt


def measure(scenario: str, repeat: int, log_rate_hz: float) -> dict[str, Any]:
    """Median wall times [s] of the command without and with ``--record`` and the overhead.

    Args:
        scenario: built-in scenario name or TOML path.
        repeat: runs of each variant (after one unmeasured warm-up of each).
        log_rate_hz: ``--log-rate`` of the recorded runs [Hz].
    """
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with tempfile.TemporaryDirectory() as tmp:
        rrd = str(Path(tmp) / "bench.rrd")
        base = [scenario, "--quiet"]
        rec = [*base, "--record", rrd, "--log-rate", f"{log_rate_hz:g}"]
        _time_command(base, env)  # warm-up: file caches, .pyc files
        _time_command(rec, env)
        plain: list[float] = []
        recorded: list[float] = []
        for _ in range(repeat):
            plain.append(_time_command(base, env))
            recorded.append(_time_command(rec, env))
        size = Path(rrd).stat().st_size
    t_plain = statistics.median(plain)
    t_rec = statistics.median(recorded)
    overhead = 100.0 * (t_rec - t_plain) / t_plain
    return {
        "scenario": scenario,
        "repeat": repeat,
        "log_rate_hz": log_rate_hz,
        "command": f"python -m ddwmr_twin {scenario} --quiet",
        "plain_s": plain,
        "recorded_s": recorded,
        "median_plain_s": t_plain,
        "median_recorded_s": t_rec,
        "overhead_s": t_rec - t_plain,
        "overhead_percent": overhead,
        "budget_percent": BUDGET_PERCENT,
        "within_budget": overhead <= BUDGET_PERCENT,
        "rrd_bytes": size,
        "python": sys.version.split()[0],
        "cpu_count": os.cpu_count(),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the figures; exit code 1 if over the budget."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="circle", help="scenario (default circle)")
    p.add_argument("--repeat", type=int, default=5, help="runs of each variant (default 5)")
    p.add_argument("--log-rate", type=float, default=50.0, help="logging rate [Hz] (50)")
    p.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error("--repeat must be >= 1")
    r = measure(args.scenario, args.repeat, args.log_rate)
    print(f"{r['command']}  ({r['repeat']} runs each, medians)")
    print(f"  without --record : {r['median_plain_s']:.3f} s   "
          f"runs {', '.join(f'{v:.2f}' for v in r['plain_s'])}")
    print(f"  with --record    : {r['median_recorded_s']:.3f} s   "
          f"runs {', '.join(f'{v:.2f}' for v in r['recorded_s'])}")
    print(f"  overhead         : {r['overhead_s']:+.3f} s = {r['overhead_percent']:+.1f} % "
          f"(budget {r['budget_percent']:g} %)  recording {r['rrd_bytes'] / 1e6:.2f} MB "
          f"at {r['log_rate_hz']:g} Hz")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2) + "\n", encoding="utf-8")
    return 0 if r["within_budget"] else 1


if __name__ == "__main__":
    sys.exit(main())
