"""Mutation testing of the core packages with mutmut: how many one-line changes the tests catch.

Each package is mutated on its own, against the fast test files that exercise it (the
``PACKAGES`` table below), in a scratch copy of the repository (the worktree is never touched):
mutmut rewrites every function of the package into its mutants (an operator flipped, a
constant changed, an argument dropped…), runs the selected tests once to learn which tests
reach which function, then runs each mutant against those tests only. A mutant is *killed*
when a test fails, *survived* when every test passes; a survivor is either a gap in the tests
or an equivalent mutant (no behaviour changes: see docs/testing.md for the list).

Not part of the default CI (it takes minutes to hours per package). Needs the ``mutation``
extra: ``pip install -e '.[test,mutation]'`` (the tests' own dependencies too). Usage:

    python benchmarks/mutation.py controllers            # one package, its default tests
    python benchmarks/mutation.py model --files references.py params.py
    python benchmarks/mutation.py calibration --files parameters.py --max-children 2
    python benchmarks/mutation.py controllers --survivors  # also list the survivors' diffs
    python benchmarks/mutation.py plants --sample 50 --seed 22   # a random sample of 50
    python benchmarks/mutation.py --check WORKDIR --mutants NAME... \
        --tests tests/test_faults.py        # re-check mutants of a run against other tests

(WORKDIR: the scratch copy a run printed, ``mutation-<package>-<random>`` in the temporary
directory; NAME: a mutant's name as ``mutmut results`` lists it there.)

It prints, per package, the mutants by status and the score killed / (total − skipped), and
the wall time; ``--json PATH`` writes the same figures.

``--sample N`` tests a seeded uniform random sample of N of the package's mutants instead of
all of them (a full run of a package is hours on a shared 2-core machine): the mutants are
generated, listed (sorted by name), N drawn without replacement with ``random.Random(seed)``
(same seed and code → same sample), and only those run (``mutmut run NAME…``). The score is
then an estimate of the package's: killed / tested with its 95 % Wilson interval, printed
beside the seed, N, the package's total mutant count, the wall and CPU time per mutant and
the time a full run would take at that rate. A run stopped with Ctrl-C (SIGINT to mutmut)
reports the mutants it tested; the rest are "not checked" and left out of the score (mutmut
tests the mutants with the fastest tests first, so a cut-short sample leans to those).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import resource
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
               "tests/test_regression_guards.py", "tests/test_robot_report.py",
               "tests/test_divergence_messages.py", "tests/test_capture_forces.py",
               "tests/test_faults.py", "tests/test_recording_physics.py"),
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
              "    -x", "    -n", "    0", "pytest_add_cli_args_test_selection="]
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


_GENERATE = """
import os
import mutmut.__main__ as m
m.config()
os.makedirs(m.get_mutants_dir(), exist_ok=True)
m.copy_src_dir()
m.copy_also_copy_files()
m.setup_source_paths()
m.store_lines_covered_by_tests()
m.create_mutants(MAX_CHILDREN)
"""
"""Generate the mutants only (mutmut's first phase of ``run``), so they can be listed."""


def wilson_interval(killed: int, tested: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of the binomial proportion ``killed / tested``
    (``scipy.stats.binomtest``), as fractions in [0, 1]; (0, 1) when nothing was tested."""
    if tested == 0:
        return 0.0, 1.0
    from scipy.stats import binomtest

    ci = binomtest(killed, tested).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def sample_mutants(names: list[str], *, n: int, seed: int) -> list[str]:
    """A uniform random sample of ``n`` of ``names`` without replacement (all when fewer),
    drawn from the sorted names with ``random.Random(seed)``: the same names and seed give
    the same sample, whatever the order they were listed in."""
    pool = sorted(set(names))
    return sorted(random.Random(seed).sample(pool, min(n, len(pool))))


def _mutant_names(work: Path) -> list[str]:
    names: list[str] = []
    for meta in sorted((work / "mutants").rglob("*.meta")):
        names += json.loads(meta.read_text())["exit_code_by_key"]
    return names


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _fail(package: str, what: str, work: Path, proc: subprocess.CompletedProcess) -> None:
    tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-30:])
    raise SystemExit(f"mutation: {what} failed for {package} (exit {proc.returncode}) in "
                     f"{work}:\n{tail}")


def run_package(package: str, *, files: list[str], tests: list[str], max_children: int,
                workdir: Path | None, survivors: bool, sample: int | None = None,
                seed: int = 0) -> dict:
    """Mutate ``ddwmr_twin/<package>`` (or only ``files`` of it) against ``tests``: every
    mutant, or a seeded random sample of ``sample`` of them; returns the counts by status,
    the score (with its 95 % Wilson interval), the wall and CPU times [s]."""
    work = Path(tempfile.mkdtemp(prefix=f"mutation-{package}-", dir=workdir))
    _copy_repo(work)
    (work / "setup.cfg").write_text(_setup_cfg(package, files, tests))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["MPLBACKEND"] = "Agg"
    t0 = time.perf_counter()
    cpu0 = _children_cpu_s()
    chosen: list[str] = []
    total = None
    if sample is not None:
        gen = subprocess.run([sys.executable, "-c",
                              _GENERATE.replace("MAX_CHILDREN", str(max_children))],
                             cwd=work, env=env, capture_output=True, text=True)
        if gen.returncode != 0:
            _fail(package, "mutant generation", work, gen)
        names = _mutant_names(work)
        total = len(names)
        chosen = sample_mutants(names, n=sample, seed=seed)
        if not chosen:
            raise SystemExit(f"mutation: {package} {files or ''} has no mutants to sample")
    proc = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children",
                           str(max_children), *chosen], cwd=work, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    cpu = _children_cpu_s() - cpu0
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-30:])
        raise SystemExit(f"mutation: mutmut run failed for {package} (exit "
                         f"{proc.returncode}) in {work}:\n{tail}")
    status = _results(work, env)
    if total is None:
        total = len(status)
    if chosen:
        status = {name: status.get(name, "not checked") for name in chosen}
    counts = Counter(status.values())
    # skipped: excluded by mutmut; not checked: the run was interrupted (Ctrl-C) before them
    skipped = counts.get("skipped", 0) + counts.get("not checked", 0)
    tested = len(status) - skipped
    killed = counts.get("killed", 0) + counts.get("timeout", 0)
    lo, hi = wilson_interval(killed, tested)
    rate = re.search(r"([0-9.]+) mutations/second", proc.stdout)
    per_mutant = 1.0 / float(rate.group(1)) if rate and float(rate.group(1)) > 0 else None
    report = {"package": package, "files": files or ["*"], "tests": tests,
              "total_mutants": total, "sample": sample, "seed": seed if chosen else None,
              "mutants": len(status), "by_status": dict(sorted(counts.items())),
              "killed": killed, "tested": tested,
              "score_percent": round(100.0 * killed / tested, 1) if tested else None,
              "wilson95_percent": [round(100.0 * lo, 1), round(100.0 * hi, 1)],
              "wall_time_s": round(wall, 1), "cpu_time_s": round(cpu, 1),
              "wall_per_mutant_s": round(per_mutant, 2) if per_mutant else None,
              "full_run_estimate_s": round(wall - len(status) * per_mutant
                                           + total * per_mutant) if per_mutant else None,
              "max_children": max_children,
              "load_avg_1_5_15": [round(x, 2) for x in os.getloadavg()], "workdir": str(work),
              "survived": sorted(k for k, v in status.items()
                                 if v not in ("killed", "timeout", "not checked"))}
    if survivors:
        for name in report["survived"]:
            diff = subprocess.run([sys.executable, "-m", "mutmut", "show", name], cwd=work,
                                  env=env, capture_output=True, text=True)
            print(diff.stdout)
    return report


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {text!r}")
    return value


def check_mutants(work: Path, names: list[str], tests: list[str]) -> dict[str, str]:
    """Run ``tests`` (paths of the worktree, copied in afresh) against each mutant ``names``
    of an earlier run's scratch copy ``work``, with pytest directly (``-x``: the first failure
    kills it): the re-check of a survivor against tests other than its package's, or against
    a test added to kill it. Returns each mutant's status, killed or survived."""
    mutants = work / "mutants"
    if not mutants.is_dir():
        raise SystemExit(f"mutation: {work} holds no mutants/ (not a scratch copy of a run)")
    shutil.rmtree(mutants / "tests")
    shutil.copytree(REPO / "tests", mutants / "tests", ignore=shutil.ignore_patterns(
        "__pycache__", "*.pyc"))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["MPLBACKEND"] = "Agg"
    status: dict[str, str] = {}
    for name in names:
        env["MUTANT_UNDER_TEST"] = name
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-n", "0",
                               "-p", "no:cacheprovider", *tests], cwd=mutants, env=env,
                              capture_output=True, text=True)
        status[name] = {0: "survived", 1: "killed"}.get(proc.returncode,
                                                        f"error (pytest exit {proc.returncode})")
        print(f"    {status[name]}: {name}", flush=True)
    return status


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("packages", nargs="*", metavar="PACKAGE",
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
    ap.add_argument("--sample", type=_positive, default=None, metavar="N",
                    help="test a seeded uniform random sample of N mutants per package "
                         "(default: every mutant)")
    ap.add_argument("--seed", type=int, default=22,
                    help="the sample's random seed (default 22; same seed, same sample)")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    ap.add_argument("--check", type=Path, default=None, metavar="WORKDIR",
                    help="re-check the mutants named by --mutants of an earlier run's scratch "
                         "copy against --tests (the worktree's test files), without mutmut")
    ap.add_argument("--mutants", nargs="*", default=[], help="mutant names for --check")
    args = ap.parse_args(argv)
    if args.check is not None:
        if not args.mutants or not args.tests:
            print("mutation: --check needs --mutants NAME... and --tests FILE...",
                  file=sys.stderr)
            return 2
        if not (args.check / "mutants").is_dir():
            print(f"mutation: --check {args.check} holds no mutants/ (expected the scratch copy "
                  "of an earlier run)", file=sys.stderr)
            return 2
        status = check_mutants(args.check, list(args.mutants), list(args.tests))
        killed = sum(v == "killed" for v in status.values())
        print(f"{killed}/{len(status)} killed")
        return 0
    try:
        import mutmut  # noqa: F401
    except ImportError:
        print("mutation: mutmut is not installed: pip install -e '.[test,mutation]'",
              file=sys.stderr)
        return 2
    unknown = [p for p in args.packages if p not in PACKAGES]
    if unknown or not args.packages:
        print(f"mutation: unknown or no package {' '.join(unknown)!r}; expected one or more "
              f"of {', '.join(sorted(PACKAGES))}", file=sys.stderr)
        return 2
    reports = []
    for package in args.packages:
        tests = list(args.tests) if args.tests is not None else list(PACKAGES[package])
        r = run_package(package, files=args.files, tests=tests,
                        max_children=args.max_children, workdir=args.workdir,
                        survivors=args.survivors, sample=args.sample, seed=args.seed)
        reports.append(r)
        lo, hi = r["wilson95_percent"]
        drawn = (f"a sample of {r['mutants']} (seed {r['seed']}) of {r['total_mutants']} "
                 f"mutants" if r["seed"] is not None else f"{r['mutants']} mutants")
        print(f"{package}: {r['killed']}/{r['tested']} killed ({r['score_percent']} %, 95 % "
              f"Wilson {lo}-{hi} %), {drawn} {r['by_status']}, {r['wall_time_s']} s wall, "
              f"{r['cpu_time_s']} s CPU, {r['wall_per_mutant_s']} s per mutant at "
              f"{r['max_children']} at once (full run ~{r['full_run_estimate_s']} s), load "
              f"{r['load_avg_1_5_15']}; "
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
