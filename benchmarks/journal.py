"""What the study journal costs: time to journal one finished run, its size, time to read it
back on ``--resume``.

Runs one real sample of ``eight`` (default 30 s, analytic plant: the physics does not matter
here, only the size of the outcome) with and without its decimated series (the series are
journaled only when ``--record``/``--plots`` want them), then appends that outcome ``--count``
times to a journal in a temporary folder of the same file system as ``--dir`` (each append is
encoded, written, flushed and fsynced, as in a study), and resumes the journal once. Prints
the median append time [ms], the bytes per record and the read time per record [ms], next to
the wall time of the run itself, so the overhead is a share of a run.

Usage::

    PYTHONPATH=. python benchmarks/journal.py [--duration 30] [--count 50] [--dir .]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

from ddwmr_twin.sim.scenario import load_scenario
from ddwmr_twin.studies.journal import Journal
from ddwmr_twin.studies.sample import run_sample, spec_for


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated time [s]")
    ap.add_argument("--count", type=int, default=50, help="appends timed per case")
    ap.add_argument("--dir", default=".", help="folder whose file system holds the journal")
    args = ap.parse_args(argv)
    sc = load_scenario("eight")
    sc = sc.with_changes(duration_s=args.duration,
                         plant=dataclasses.replace(sc.plant, type="analytic"))
    spec = spec_for(sc, samples=args.count, seed=1)
    print(f"eight {args.duration:g} s (analytic), {args.count} appends per case, journal in "
          f"{Path(args.dir).resolve()}")
    for rate in (None, 50.0):
        t0 = time.perf_counter()
        outcome = run_sample(sc, spec, 0, series_rate_hz=rate)
        run_s = time.perf_counter() - t0
        with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
            path = Path(tmp) / "study.json.samples.jsonl"
            jr = Journal.open(path, scenario=sc, spec=spec, plant="analytic",
                              series_rate_hz=rate, resume=False)
            times = []
            for k in range(args.count):
                one = dataclasses.replace(outcome, index=k, factors=spec.factors(k))
                t0 = time.perf_counter()
                jr.append(one, elapsed_s=float(k))
                times.append(time.perf_counter() - t0)
            jr.close()
            size = path.stat().st_size
            t0 = time.perf_counter()
            back = Journal.open(path, scenario=sc, spec=spec, plant="analytic",
                                series_rate_hz=rate, resume=True)
            read_s = time.perf_counter() - t0
            back.close()
            assert len(back.done) == args.count
            header = len(path.read_bytes().split(b"\n")[0]) + 1
        what = "with series at 50 Hz" if rate else "without series"
        per = (size - header) / args.count
        print(f"{what:>22}: append median {1e3 * statistics.median(times):.2f} ms "
              f"(max {1e3 * max(times):.2f} ms), {per / 1e3:.1f} kB per record, read back "
              f"{1e3 * read_s / args.count:.2f} ms per record; the run itself {run_s:.2f} s "
              f"-> append = {100 * statistics.median(times) / run_s:.2f} % of a run")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
