"""A 100-sample Monte Carlo study of the eight: the batched fast path against the per-sample study.

Every variant is the command a user runs, ``python -m ddwmr_twin eight --samples N --spread
0.10 --seed 1 --workers W --json ...`` (nominal + N sampled plants, ±10 % on the paper's eight
parameters per side, the built-in ``eight``: 30 s, MuJoCo plant at its default step, control at
500 Hz), each in its own process, one after the other:

- ``batched`` (the default): plugin motors, each of the W worker processes stepping its share
  of the runs together in one ``mujoco.batch`` in C, the controller evaluated for all of them
  at once (:mod:`ddwmr_twin.studies.batched`);
- ``per-sample``: the same tree with ``--no-batch`` (plugin motors, one ``sim.loop.run`` per
  sample on a pool of W processes);
- ``python``: ``--actuator python --no-batch``, the motors as the Python layer (the
  reference the figures are checked against);
- ``baseline`` (with ``--baseline DIR``): the same command run from the source tree DIR, e.g.
  the code before this work (``git worktree add DIR fd85676``).

With ``--repeat R`` the variants alternate R times (interleaved, the order rotated each
round), and each figure is reported as the least and the median of its R. It prints each
study's wall time (the JSON's ``wall_time_s``: the study alone), the whole command's wall time
(imports and pool start-up included), the CPU time the command used (its processes and their
workers), the load average (other processes on the machine slow every variant), and checks
the figures: the batched study must equal the per-sample one exactly and the Python layer's
to 1e-9 relative (every number of the JSON but the wall times, per-sample rows included).

Last, two physics floors, measured in the same run, in this process:

- ``at rest``: one ``mujoco.mj_step(model, data, nstep=n)`` per run, on the same N+1 per-sample
  models (plugin motors, same timestep), the robot at rest under zero voltage;
- ``moving``: the CPU time spent inside ``mujoco.batch``'s ``step`` while one process runs the
  whole study batched (the runs' own motion, state copies included).

A study on W cores cannot take less wall time than floor / W.

Usage: python benchmarks/parallel.py [--samples N] [--workers W] [--duration S] [--seed S]
                                     [--repeat R] [--baseline DIR] [--variants A,B,...]
                                     [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
VARIANTS = {"batched": [], "per-sample": ["--no-batch"],
            "python": ["--actuator", "python", "--no-batch"], "baseline": []}


def _load() -> list[float]:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:  # pragma: no cover - not on every platform
        return []


def _children_cpu_s() -> float:
    """User + system CPU time [s] of the reaped child processes (and their reaped workers)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _numbers(d, out=None, pre=""):
    out = {} if out is None else out
    if isinstance(d, dict):
        for k, v in d.items():
            _numbers(v, out, f"{pre}{k}.")
    elif isinstance(d, list):
        for i, v in enumerate(d):
            _numbers(v, out, f"{pre}{i}.")
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        out[pre.rstrip(".")] = float(d)
    return out


def _agreement(a: dict, b: dict) -> tuple[float, str]:
    """Largest relative difference between two study JSONs (wall times and the worker
    count excluded), and the key where it is."""
    na, nb = _numbers(a), _numbers(b)
    worst, where = 0.0, ""
    for k in sorted(set(na) | set(nb)):
        if "wall_time" in k or k == "workers":
            continue
        x, y = na.get(k, math.nan), nb.get(k, math.nan)
        if x == y or (math.isnan(x) and math.isnan(y)):
            continue
        rel = abs(x - y) / max(abs(y), 1e-300) if math.isfinite(x - y) else math.inf
        if rel > worst:
            worst, where = rel, k
    return worst, where


def _study(args: argparse.Namespace, extra: list[str], out: Path,
           tree: Path | None = None) -> tuple[dict, float, float]:
    """Run the study command (from the source tree ``tree`` if given); (JSON, wall, CPU)."""
    env = {**os.environ, "PYTHONPATH": str(tree if tree is not None else REPO)}
    cmd = [sys.executable, "-m", "ddwmr_twin", "eight", "--samples", str(args.samples),
           "--spread", "0.10", "--seed", str(args.seed), "--workers", str(args.workers),
           "--no-progress", "--quiet", "--json", str(out), *extra]
    if args.duration is not None:
        cmd += ["--duration", repr(args.duration)]
    c0, t0 = _children_cpu_s(), time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, env=env,
                          cwd=tree if tree is not None else REPO)
    wall, cpu = time.perf_counter() - t0, _children_cpu_s() - c0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed (exit {done.returncode}): "
                         f"{done.stderr.strip()}")
    if done.stderr.strip():
        print(f"  (stderr: {done.stderr.strip()})")
    return json.loads(out.read_text()), wall, cpu


def _scenario_and_spec(args: argparse.Namespace):
    from ddwmr_twin import load_scenario
    from ddwmr_twin.studies.sample import spec_for

    sc = load_scenario("eight")
    if args.duration is not None:
        sc = sc.with_changes(duration_s=args.duration)
    return sc, spec_for(sc, samples=args.samples, seed=args.seed)


def _floor_at_rest(args: argparse.Namespace) -> float:
    """CPU time [s] of mj_step(nstep=n) on each run's model, at rest, in this process."""
    import mujoco

    from ddwmr_twin.plants.mujoco.plant import MujocoPlant

    sc, spec = _scenario_and_spec(args)
    n = round(sc.duration_s / sc.plant.timestep_s)
    total = 0.0
    for k in [None, *range(args.samples)]:
        params = sc.params if k is None else spec.sample_params(sc.params, k)
        plant = MujocoPlant(params, timestep_s=sc.plant.timestep_s,
                            integrator=sc.plant.integrator, actuator="plugin")
        plant.reset(sc.initial_pose)
        c0 = time.process_time()
        mujoco.mj_step(plant.model, plant.data, nstep=n)
        total += time.process_time() - c0
    return total


def _floor_moving(args: argparse.Namespace) -> tuple[float, float]:
    """(CPU time [s] inside mujoco.batch's step, CPU time of the whole batched study) of the
    study run batched in one process (one unit of every run)."""
    from mujoco import batch as mjbatch

    from ddwmr_twin.studies.batched import run_unit

    sc, spec = _scenario_and_spec(args)
    inside = [0.0]
    real = mjbatch.Batch.step

    def timed(self, *a, **kw):
        c0 = time.process_time()
        try:
            return real(self, *a, **kw)
        finally:
            inside[0] += time.process_time() - c0

    mjbatch.Batch.step = timed
    try:
        c0 = time.process_time()
        run_unit(sc, spec, [None, *range(args.samples)], series_rate_hz=None)
        whole = time.process_time() - c0
    finally:
        mjbatch.Batch.step = real
    return inside[0], whole


def _summary(values: list[float]) -> str:
    return f"{min(values):.1f} (median {statistics.median(values):.1f})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100, help="samples N (default 100)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes W (default 2)")
    ap.add_argument("--duration", type=float, default=None, help="simulated time [s] "
                    "(default: the scenario's 30 s)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1, help="alternate the variants R times "
                    "(default 1)")
    ap.add_argument("--baseline", type=Path, metavar="DIR", help="also run the study from the "
                    "source tree DIR (the code before, e.g. commit fd85676)")
    ap.add_argument("--variants", default=None, help="comma-separated among "
                    f"{', '.join(VARIANTS)} (default: all; baseline only with --baseline)")
    ap.add_argument("--no-floor", action="store_true", help="skip the physics floors")
    ap.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    args = ap.parse_args(argv)
    if args.baseline is not None and not (args.baseline / "ddwmr_twin").is_dir():
        ap.error(f"--baseline {args.baseline} holds no ddwmr_twin package")
    if args.samples < 1 or args.workers < 1:
        ap.error("--samples and --workers must be >= 1")
    names = args.variants.split(",") if args.variants else \
        [v for v in VARIANTS if v != "baseline" or args.baseline is not None]
    for v in names:
        if v not in VARIANTS or (v == "baseline" and args.baseline is None):
            ap.error(f"unknown variant {v!r} (baseline needs --baseline)")
    print(f"eight{'' if args.duration is None else f' {args.duration:g} s'}: nominal + "
          f"{args.samples} samples, {args.workers} workers; {os.cpu_count()} CPUs; load "
          f"average before {_load()}")
    load_before = _load()
    runs: dict[str, list[tuple[float, float, float]]] = {v: [] for v in names}
    jsons: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(max(1, args.repeat)):
            order = names[r % len(names):] + names[:r % len(names)]
            for v in order:
                tree = args.baseline if v == "baseline" else None
                js, wall, cpu = _study(args, VARIANTS[v], Path(tmp) / f"{v}.json", tree)
                jsons[v] = js
                runs[v].append((js["wall_time_s"], wall, cpu))
                print(f"{v:>10}: study {js['wall_time_s']:6.1f} s, command {wall:6.1f} s, "
                      f"{cpu:6.1f} CPU-s; load average {_load()}", flush=True)
    floor_rest = floor_moving = whole_one = math.nan
    if not args.no_floor:
        floor_rest = _floor_at_rest(args)
        floor_moving, whole_one = _floor_moving(args)
    load_after = _load()
    print(f"\nleast (median) of {max(1, args.repeat)}: study wall [s], command wall [s], "
          f"command CPU [CPU-s]")
    table = {}
    for v in names:
        study, wall, cpu = (list(col) for col in zip(*runs[v], strict=True))
        table[v] = {"study_s": study, "command_s": wall, "cpu_s": cpu}
        print(f"{v:>10}: {_summary(study)}, {_summary(wall)}, {_summary(cpu)}")
    if "batched" in table:
        b = table["batched"]
        for v in names:
            if v == "batched":
                continue
            o = table[v]
            print(f"batched vs {v}: study {min(o['study_s']) / min(b['study_s']):.2f}x "
                  f"faster, command {min(o['command_s']) / min(b['command_s']):.2f}x, CPU "
                  f"{min(o['cpu_s']) / min(b['cpu_s']):.2f}x less (least of each)")
    if not args.no_floor:
        w = args.workers
        print(f"physics floor at rest: {floor_rest:.1f} CPU-s ({floor_rest / w:.1f} s on {w} "
              f"cores); moving (inside mujoco.batch step, one process): {floor_moving:.1f} "
              f"CPU-s ({floor_moving / w:.1f} s on {w} cores); that one-process batched "
              f"study: {whole_one:.1f} CPU-s = {whole_one / floor_moving:.2f}x its physics")
        for v in names:
            print(f"{v:>10}: command CPU = {min(table[v]['cpu_s']) / floor_moving:.2f}x the "
                  f"moving floor, study wall = {min(table[v]['study_s']) / (floor_moving / w):.2f}"
                  f"x floor / {w}")
    status = 0
    checks = {}
    if "batched" in jsons:
        for v in names:
            if v == "batched":
                continue
            rel, where = _agreement(jsons["batched"], jsons[v])
            target = 0.0 if v == "per-sample" else 1e-9
            ok = rel <= target
            status |= 0 if ok or v == "baseline" else 1
            checks[v] = {"largest_relative_difference": rel, "where": where}
            if v == "baseline":     # other code: equal only if it simulates the same way
                print(f"figures, batched vs baseline: largest relative difference {rel:.1e}"
                      f"{f' ({where})' if where else ''} (informative: the baseline is other "
                      f"code)")
                continue
            print(f"figures, batched vs {v}: largest relative difference {rel:.1e}"
                  f"{f' ({where})' if where else ''} (target {'0' if target == 0 else '1e-9'})"
                  f"{'' if ok else '  FAILED'}")
    if args.json:
        out = {"scenario": "eight", "duration_s": args.duration or 30.0,
               "samples": args.samples, "workers": args.workers, "cpus": os.cpu_count(),
               "seed": args.seed, "baseline": str(args.baseline) if args.baseline else None,
               "repeat": max(1, args.repeat), "runs": table, "checks": checks,
               "physics_floor_at_rest_cpu_s": floor_rest,
               "physics_floor_moving_cpu_s": floor_moving,
               "one_process_batched_cpu_s": whole_one,
               "load_average_before": load_before, "load_average_after": load_after}
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
