"""Behaviour snapshot: the JSON of a fixed set of CLI runs, wall times stripped.

Used to show that a refactoring changes nothing: run it on two checkouts and compare.

    python benchmarks/behaviour_snapshot.py --out before/      # on the old checkout
    python benchmarks/behaviour_snapshot.py --out after/       # on the new one
    python benchmarks/behaviour_snapshot.py --compare before/ after/

Each case is one command line of ``python -m ddwmr_twin``; its ``--json`` output is kept with
every ``wall_time_s`` key removed (the only figure that legitimately differs between runs).
The comparison is exact (the JSON text, bit for bit).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

CASES: dict[str, list[str]] = {
    "circle": ["circle"],
    "eight": ["eight"],
    "step": ["step"],
    "eight_realistic": ["eight_realistic"],
    "fault_push": ["fault_push"],
    "circle_compare": ["circle", "--compare"],
    "eight_study8": ["eight", "--samples", "8", "--seed", "1", "--workers", "2",
                     "--no-progress"],
}


def _strip(value):
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k != "wall_time_s"}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def snapshot(out: Path, only: list[str] | None) -> int:
    out.mkdir(parents=True, exist_ok=True)
    for name, argv in CASES.items():
        if only and name not in only:
            continue
        raw = out / f"{name}.raw.json"
        cmd = [sys.executable, "-m", "ddwmr_twin", *argv, "--json", str(raw), "--quiet"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            print(f"{name}: exit {done.returncode}: {done.stderr.strip()}")
            return 1
        data = _strip(json.loads(raw.read_text()))
        (out / f"{name}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        raw.unlink()
        print(f"{name}: ok")
    return 0


def compare(a: Path, b: Path) -> int:
    bad = 0
    for name in CASES:
        fa, fb = a / f"{name}.json", b / f"{name}.json"
        if not fa.exists() or not fb.exists():
            print(f"{name}: missing in {'first' if not fa.exists() else 'second'} snapshot")
            bad += 1
            continue
        same = fa.read_bytes() == fb.read_bytes()
        print(f"{name}: {'identical' if same else 'DIFFERENT'}")
        bad += not same
    print(f"{len(CASES) - bad}/{len(CASES)} identical")
    return 1 if bad else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, help="write a snapshot into this folder")
    p.add_argument("--only", nargs="*", help="case names (default: all)")
    p.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"))
    args = p.parse_args()
    if args.compare:
        return compare(*args.compare)
    if not args.out:
        p.error("give --out DIR or --compare A B")
    return snapshot(args.out, args.only)


if __name__ == "__main__":
    sys.exit(main())
