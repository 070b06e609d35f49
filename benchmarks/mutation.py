"""Mutation testing of the core packages with mutmut: how many one-line changes the tests catch.

Each package is mutated on its own, against the fast test files that exercise it (the
``PACKAGES`` table below), in a scratch copy of the repository (the worktree is never touched):
mutmut rewrites every function of the package into its mutants (an operator flipped, a
constant changed, an argument dropped…), runs the selected tests once to learn which tests
reach which function, then runs each mutant against those tests only. A mutant is *killed*
when a test fails, *survived* when every test passes; a survivor is either a gap in the tests
or an equivalent mutant (no behaviour changes: see docs/testing.md for the list).

Not part of the default CI (it takes minutes to hours per package). Needs the ``mutation``
extra: ``pip install -e '.[mutation]'``. Usage:

    python benchmarks/mutation.py controllers            # one package, its default tests
    python benchmarks/mutation.py model --files references.py params.py
    python benchmarks/mutation.py calibration --files parameters.py --max-children 2
    python benchmarks/mutation.py controllers --survivors  # also list the survivors' diffs

It prints, per package, the mutants by status and the score killed / (total − skipped), and
the wall time; ``--json PATH`` writes the same figures.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

PACKAGES: dict[str, tuple[str, ...]] = {
    # package (under ddwmr_twin/) -> the fast test files that exercise it
    "model": ("tests/test_model.py", "tests/test_params.py", "tests/test_references.py",
              "tests/test_uncertainty.py", "tests/test_regression_guards.py"),
    "controllers": ("tests/test_controller.py", "tests/test_batched.py",
                    "tests/test_builtin_controllers.py", "tests/test_tunables.py",
                    "tests/test_regression_guards.py"),
    "calibration": ("tests/test_calibration.py", "tests/test_calibration_runs.py",
                    "tests/test_dry_friction_delay.py", "tests/test_regression_guards.py"),
    "plants": ("tests/test_open_loop.py", "tests/test_plugin.py", "tests/test_robot_model.py",
               "tests/test_regression_guards.py"),
    "sim": ("tests/test_closed_loop.py", "tests/test_sensors.py", "tests/test_faults.py",
            "tests/test_divergence.py", "tests/test_batched.py"),
    "studies": ("tests/test_montecarlo.py", "tests/test_study_summary.py",
                "tests/test_study_resilience.py", "tests/test_compare.py"),
}
"""The core packages and the tests each is mutated against."""

COPY = ("ddwmr_twin", "tests", "models", "scenarios", "pyproject.toml", "README.md")
"""What the scratch copy holds (the tests read models/ and scenarios/)."""


def _setup_cfg(package: str, files: list[str], tests: list[str]) -> str:
    if files:
        only = [f"ddwmr_twin/{package}/{f}" for f in files]
    else:
        only = [f"ddwmr_twin/{package}/*"]
    lines = ["[mutmut]", "source_paths=ddwmr_twin", "only_mutate="]
    lines += [f"    {p}" for p in only]
    lines += ["also_copy=", "    models", "    scenarios", "    README.md",
              "pytest_add_cli_args=", "    -q", "    -p", "    no:cacheprovider",
              "    -x", "pytest_add_cli_args_test_selection="]
    lines += [f"    {t}" for t in tests]
    return "\n".join(lines) + "\n"


def _copy_repo(dest: Path) -> None:
    for name in COPY:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns(
                "__pycache__", "*.pyc", "mutants"))
        else:
            shutil.copy2(src, dest / name)


def _results(work: Path, env: dict[str, str]) -> dict[str, str]:
    out = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"],
                         cwd=work, env=env, capture_output=True, text=True, check=True)
    status: dict[str, str] = {}
    for line in out.stdout.splitlines():
        name, sep, st = line.strip().rpartition(": ")
        if sep:
            status[name] = st
    return status


def run_package(package: str, *, files: list[str], tests: list[str], max_children: int,
                workdir: Path | None, survivors: bool) -> dict:
    """Mutate ``ddwmr_twin/<package>`` (or only ``files`` of it) against ``tests``; returns
    the counts by status, the score and the wall time [s]."""
    work = Path(tempfile.mkdtemp(prefix=f"mutation-{package}-", dir=workdir))
    _copy_repo(work)
    (work / "setup.cfg").write_text(_setup_cfg(package, files, tests))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["MPLBACKEND"] = "Agg"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children",
                           str(max_children)], cwd=work, env=env, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-30:])
        raise SystemExit(f"mutation: mutmut run failed for {package} (exit "
                         f"{proc.returncode}) in {work}:\n{tail}")
    status = _results(work, env)
    counts = Counter(status.values())
    skipped = counts.get("skipped", 0)
    tested = len(status) - skipped
    killed = counts.get("killed", 0) + counts.get("timeout", 0)
    report = {"package": package, "files": files or ["*"], "tests": tests,
              "mutants": len(status), "by_status": dict(sorted(counts.items())),
              "killed": killed, "tested": tested,
              "score_percent": round(100.0 * killed / tested, 1) if tested else None,
              "wall_time_s": round(wall, 1), "workdir": str(work),
              "survived": sorted(k for k, v in status.items() if v != "killed"
                                 and v != "timeout")}
    if survivors:
        for name in report["survived"]:
            diff = subprocess.run([sys.executable, "-m", "mutmut", "show", name], cwd=work,
                                  env=env, capture_output=True, text=True)
            print(diff.stdout)
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("packages", nargs="+", choices=sorted(PACKAGES),
                    help="core packages to mutate (under ddwmr_twin/)")
    ap.add_argument("--files", nargs="*", default=[],
                    help="only these files of the package (e.g. limits.py); default all")
    ap.add_argument("--tests", nargs="*", default=None,
                    help="test files to run (default: the package's in PACKAGES)")
    ap.add_argument("--max-children", type=int, default=2,
                    help="mutants tested at once (processes; default 2)")
    ap.add_argument("--workdir", type=Path, default=None,
                    help="where the scratch copies go (default: the system's temp dir)")
    ap.add_argument("--survivors", action="store_true", help="print every survivor's diff")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = ap.parse_args(argv)
    try:
        import mutmut  # noqa: F401
    except ImportError:
        print("mutation: mutmut is not installed: pip install -e '.[mutation]'",
              file=sys.stderr)
        return 2
    reports = []
    for package in args.packages:
        tests = list(args.tests) if args.tests is not None else list(PACKAGES[package])
        r = run_package(package, files=args.files, tests=tests,
                        max_children=args.max_children, workdir=args.workdir,
                        survivors=args.survivors)
        reports.append(r)
        print(f"{package}: {r['killed']}/{r['tested']} killed ({r['score_percent']} %), "
              f"{r['mutants']} mutants {r['by_status']}, {r['wall_time_s']} s; "
              f"scratch copy {r['workdir']}")
        for name in r["survived"]:
            print(f"    not killed: {name}")
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if args.json is not None:
        args.json.write_text(json.dumps(reports, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
