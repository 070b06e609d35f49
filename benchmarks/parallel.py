"""Scale-out of a Monte Carlo study: N samples on W worker processes vs N sequential runs.

Both sides do the same work: the nominal plant and N sampled plants (±10 %, the paper's eight
parameters per side, seed 1) of the built-in ``eight`` (30 s, MuJoCo plant, controller at
500 Hz).

- sequential: a plain loop of ``ddwmr_twin.run`` in this process (no study machinery);
- parallel: ``run_study`` through :func:`ddwmr_twin.studies.runner.process_executor` with W
  workers, the pool's start-up included (the time a user waits for ``--workers W``).

It prints both wall times and their ratio (target ≤ 0.55 for W = 2 on 2 cores), the load
average before and after and the CPU the workers actually got (other processes on the machine
slow both sides), and checks that the parallel statistics equal the sequential ones.

Usage: python benchmarks/parallel.py [--samples N] [--workers W] [--duration S]
                                     [--plant mujoco|analytic] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time

from ddwmr_twin import load_scenario, run
from ddwmr_twin.api import scenario_metrics
from ddwmr_twin.studies.runner import process_executor, run_study, spec_for


def _load() -> list[float]:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:  # pragma: no cover - not on every platform
        return []


def _cpu_s(who: int) -> float:
    """User + system CPU time [s] of this process (RUSAGE_SELF) or its reaped children."""
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100, help="samples N (default 100)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes W (default 2)")
    ap.add_argument("--duration", type=float, default=None, help="simulated time [s] "
                    "(default: the scenario's 30 s)")
    ap.add_argument("--plant", choices=("mujoco", "analytic"), default="mujoco")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    args = ap.parse_args(argv)
    if args.samples < 1 or args.workers < 1:
        ap.error("--samples and --workers must be >= 1")

    sc = load_scenario("eight")
    if args.duration is not None:
        sc = sc.with_changes(duration_s=args.duration)
    spec = spec_for(sc, samples=args.samples, seed=args.seed)
    print(f"eight {sc.duration_s:g} s on {args.plant}: nominal + {args.samples} samples; "
          f"{os.cpu_count()} CPUs; load average before {_load()}")

    load_before = _load()
    c0 = _cpu_s(resource.RUSAGE_SELF)
    t0 = time.perf_counter()
    seq_rrmse = []
    for k in [None, *range(args.samples)]:
        params = None if k is None else spec.sample_params(sc.params, k)
        result = run(sc, plant=args.plant, params=params)
        seq_rrmse.append(scenario_metrics(sc, result)["rrmse_percent"])
    t_seq = time.perf_counter() - t0
    cores_seq = (_cpu_s(resource.RUSAGE_SELF) - c0) / t_seq
    print(f"sequential: {args.samples + 1} runs in {t_seq:.1f} s "
          f"({t_seq / (args.samples + 1):.2f} s per run; {cores_seq:.2f} cores busy)")

    c0 = _cpu_s(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with process_executor(args.workers) as pool:
        study = run_study(sc, spec=spec, executor=pool, plant=args.plant,
                          series_rate_hz=None, workers=args.workers)
    t_par = time.perf_counter() - t0
    cores_par = (_cpu_s(resource.RUSAGE_CHILDREN) - c0) / t_par  # workers reaped at shutdown
    load_after = _load()
    same = ([o.metrics["rrmse_percent"] for o in (study.nominal, *study.outcomes)]
            == seq_rrmse)
    ratio = t_par / t_seq
    print(f"parallel ({args.workers} workers): {t_par:.1f} s (pool start-up included; "
          f"the workers got {cores_par:.2f} cores on average: below {args.workers} means "
          "other processes took CPU)")
    print(f"ratio parallel / sequential: {ratio:.3f} (target <= 0.55 for 2 workers); "
          f"speed-up {1.0 / ratio:.2f}x; identical RRMSE: {same}")
    # if the workers had had W idle cores: their CPU time spread over W cores
    projected = t_par * cores_par / args.workers / t_seq
    print(f"projected ratio with {args.workers} idle cores (worker CPU time / {args.workers}, "
          f"a projection, not a measurement): {projected:.3f}")
    print(f"load average after {load_after}")
    if args.json:
        from ddwmr_twin.io.outputs import atomic_write_text

        out = {"scenario": "eight", "duration_s": sc.duration_s, "plant": args.plant,
               "samples": args.samples, "workers": args.workers, "cpus": os.cpu_count(),
               "sequential_s": t_seq, "parallel_s": t_par, "ratio": ratio,
               "sequential_cores": cores_seq, "parallel_worker_cores": cores_par,
               "projected_ratio_idle_cores": projected,
               "speedup": 1.0 / ratio, "identical_statistics": same,
               "load_average_before": load_before, "load_average_after": load_after}
        atomic_write_text(args.json, json.dumps(out, indent=2) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
