"""The stored summary of the paper's robot that ``test_paper_regression`` compares against.

A summary is what the command line gives for a fixed set of runs of the shipped robot
(``models/ddwmr.xml``): the metrics JSON of each (every float written exactly, as
``float.hex``, ``wall_time_s`` left out: the one figure that legitimately differs) and the
SHA-256 of its robot log (``--log``: every sample of the run, each float as ``repr``, so the
digest covers the whole trajectory bit for bit), with the versions of the libraries that
produced it.

Regenerate (only after a change meant to alter the physics, which then says so):

    python tests/paper_summary.py --write
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

STORE = Path(__file__).parent / "data" / "paper_robot_summary.json"

CASES: dict[str, list[str]] = {
    "circle_compare": ["circle", "--compare"],
    "eight": ["eight"],
    "step": ["step"],
    "fault_payload": ["fault_payload", "--duration", "12"],
    "eight_study3": ["eight", "--samples", "3", "--seed", "1", "--duration", "10",
                     "--no-progress"],
}
"""Case name → command line (scenario and options) of ``python -m ddwmr_twin``: the payload
(a change of the chassis' inertial at run time) and a batched Monte Carlo study (the plants
stepped together by ``mujoco.batch``) besides the plain runs. A study has no robot log."""

LIBRARIES = ("mujoco", "numpy", "scipy", "control")
"""Libraries whose version can legitimately change the last bits of a run."""


def versions() -> dict[str, str]:
    """Installed versions of :data:`LIBRARIES`."""
    from importlib.metadata import version

    return {name: version(name) for name in LIBRARIES}


def exact(value: Any) -> Any:
    """``value`` (JSON data) with every float as its ``float.hex`` string and every
    ``wall_time_s`` key removed."""
    if isinstance(value, dict):
        return {k: exact(v) for k, v in value.items() if k != "wall_time_s"}
    if isinstance(value, list):
        return [exact(v) for v in value]
    if isinstance(value, float):
        return value.hex()
    return value


def summary() -> dict[str, Any]:
    """Run every case through the CLI (in this process) and collect its summary."""
    from ddwmr_twin.cli.main import main

    out: dict[str, Any] = {"versions": versions(), "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name, argv in CASES.items():
            js, log = Path(tmp) / f"{name}.json", Path(tmp) / f"{name}.csv"
            study = "--samples" in argv
            logs = [] if study else ["--log", str(log)]
            code = main([*argv, "--json", str(js), *logs, "--quiet"])
            if code != 0:
                raise RuntimeError(f"{' '.join(argv)} exited with {code}")
            data = json.loads(js.read_text())
            for key in ("workers",):          # how it ran, not what it computed
                data.pop(key, None)
            out["cases"][name] = {
                "argv": argv,
                "metrics": exact(data),
                "log_sha256": None if study else hashlib.sha256(log.read_bytes()).hexdigest(),
            }
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help=f"write {STORE.name}")
    args = p.parse_args()
    s = summary()
    text = json.dumps(s, indent=1, sort_keys=True) + "\n"
    if args.write:
        STORE.write_text(text)
        print(f"wrote {STORE}")
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
