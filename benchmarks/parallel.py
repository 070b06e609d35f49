"""A 100-sample Monte Carlo study of the eight: today's per-sample study against the fast path.

Both sides do the same work: the nominal plant and N sampled plants (±10 %, the paper's eight
parameters per side, seed 1) of the built-in ``eight`` (30 s, MuJoCo plant, controller at
500 Hz), with W workers on this machine:

- per-sample (the study before the plugin): the motors as the Python layer
  (``actuator = "python"``), one ``sim.loop.run`` per sample in a pool of W processes
  (:func:`ddwmr_twin.studies.runner.process_executor`, the pool's start-up included);
- batched (the default now): the motors as the MuJoCo actuator plugin, all samples in one
  ``mujoco.batch`` stepped in C on W threads, the controller evaluated for all samples at once
  (:mod:`ddwmr_twin.studies.batched`).

It prints both wall times, their ratio (target: the batched study at least 2x faster on 2
cores), the CPU time each used and the load average (other processes on the machine slow
both sides), and checks that the two studies' statistics agree to 1e-9 relative (every
number of the summary but the wall times) and sample by sample (RRMSE).

Usage: python benchmarks/parallel.py [--samples N] [--workers W] [--duration S] [--seed S]
                                     [--json PATH]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import resource
import time

from ddwmr_twin import load_scenario
from ddwmr_twin.studies.batched import unsupported_reason
from ddwmr_twin.studies.runner import process_executor, run_study, spec_for


def _load() -> list[float]:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:  # pragma: no cover - not on every platform
        return []


def _cpu_s() -> float:
    """User + system CPU time [s] of this process and its reaped children."""
    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        r = resource.getrusage(who)
        total += r.ru_utime + r.ru_stime
    return total


def _numbers(d, out=None, pre=""):
    out = {} if out is None else out
    for k, v in d.items():
        if isinstance(v, dict):
            _numbers(v, out, f"{pre}{k}.")
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[pre + k] = float(v)
    return out


def _agreement(a, b) -> float:
    """Largest relative difference between the two studies' figures (wall times excluded)."""
    na, nb = _numbers(a.summary(per_sample=False)), _numbers(b.summary(per_sample=False))
    worst = 0.0
    for k in sorted(set(na) | set(nb)):
        if "wall_time" in k or k == "workers":
            continue
        x, y = na.get(k, math.nan), nb.get(k, math.nan)
        if math.isnan(x) and math.isnan(y):
            continue
        if math.isnan(x) or math.isnan(y):
            return math.inf
        worst = max(worst, abs(x - y) / max(abs(y), 1e-300) if x != y else 0.0)
    return worst


def _study(sc, spec, workers: int):
    c0, t0 = _cpu_s(), time.perf_counter()
    with process_executor(workers) as pool:
        study = run_study(sc, spec=spec, executor=pool, series_rate_hz=None, workers=workers)
    return study, time.perf_counter() - t0, _cpu_s() - c0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100, help="samples N (default 100)")
    ap.add_argument("--workers", type=int, default=2, help="workers W (default 2)")
    ap.add_argument("--duration", type=float, default=None, help="simulated time [s] "
                    "(default: the scenario's 30 s)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    args = ap.parse_args(argv)
    if args.samples < 1 or args.workers < 1:
        ap.error("--samples and --workers must be >= 1")

    sc = load_scenario("eight")
    if args.duration is not None:
        sc = sc.with_changes(duration_s=args.duration)
    why = unsupported_reason(sc)
    if why is not None:
        ap.exit(1, f"the batched path is unavailable here: {why}\n")
    old = sc.with_changes(plant=dataclasses.replace(sc.plant, actuator="python"))
    spec = spec_for(sc, samples=args.samples, seed=args.seed)
    print(f"eight {sc.duration_s:g} s: nominal + {args.samples} samples, {args.workers} "
          f"workers; {os.cpu_count()} CPUs; load average before {_load()}")

    load_before = _load()
    ref, t_old, cpu_old = _study(old, spec, args.workers)
    print(f"per-sample, Python motor layer, {args.workers} processes: {t_old:.1f} s "
          f"({cpu_old:.1f} CPU-s); load average {_load()}")
    fast, t_new, cpu_new = _study(sc, spec, args.workers)
    print(f"batched, plugin motors, {args.workers} threads:              {t_new:.1f} s "
          f"({cpu_new:.1f} CPU-s); load average {_load()}")
    load_after = _load()
    rel = _agreement(fast, ref)
    same_rrmse = ([o.metrics["rrmse_percent"] for o in (fast.nominal, *fast.outcomes)]
                  == [o.metrics["rrmse_percent"] for o in (ref.nominal, *ref.outcomes)])
    speedup = t_old / t_new
    ok = rel <= 1e-9
    print(f"speed-up batched / per-sample: {speedup:.2f}x (target >= 2 on 2 cores); "
          f"CPU time {cpu_old / cpu_new:.2f}x less")
    print(f"statistics: largest relative difference {rel:.1e} (target <= 1e-9); per-sample "
          f"RRMSE identical: {same_rrmse}; stable {fast.summary()['stable_fraction']:.2f} vs "
          f"{ref.summary()['stable_fraction']:.2f}")
    if args.json:
        from ddwmr_twin.io.outputs import atomic_write_text

        out = {"scenario": "eight", "duration_s": sc.duration_s, "samples": args.samples,
               "workers": args.workers, "cpus": os.cpu_count(), "seed": args.seed,
               "per_sample_python_layer_s": t_old, "batched_plugin_s": t_new,
               "per_sample_cpu_s": cpu_old, "batched_cpu_s": cpu_new,
               "speedup": speedup, "largest_relative_difference": rel,
               "identical_per_sample_rrmse": same_rrmse,
               "load_average_before": load_before, "load_average_after": load_after}
        atomic_write_text(args.json, json.dumps(out, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
