"""Progress of a study on stderr: runs done / total, failures and the time left.

A tqdm bar on a terminal; on anything else (a log file) a plain line at most every
:data:`LINE_INTERVAL_S`, so hours-long studies leave a readable trace; notes (a lost worker)
go the same way.

**The time left** is the runs left times the mean time one run took in its worker (the runs'
own measured wall times: a batched unit's shared among its runs), over the workers running in
parallel: ``left × mean(run time) / workers``. It does not count the start-up (pool, imports,
the first model compiled), which made a rate of runs per elapsed second overestimate early on
by the start-up's share, and it is said only once a run has finished ("not known yet" before).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

__all__ = ["LINE_INTERVAL_S", "Progress"]

LINE_INTERVAL_S = 30.0
"""Least time between two progress lines when stderr is not a terminal [s]."""


def _duration(seconds: float) -> str:
    s = round(seconds)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class Progress:
    """Runs done / total, failures and the time left: a tqdm bar (``"bar"``), a line at most
    every :data:`LINE_INTERVAL_S` for logs (``"lines"``), or nothing (``None``)."""

    def __init__(self, mode: str | None, *, total: int, initial: int, desc: str,
                 workers: int = 1, clock: Callable[[], float] = time.perf_counter) -> None:
        self.mode, self.total, self.done, self.initial = mode, total, initial, initial
        self.failed = 0
        self.desc = desc
        self.workers = max(1, int(workers))
        self._run_s = 0.0          # sum of the measured run times [s]
        self._runs = 0             # runs measured
        self._clock = clock
        self.t0 = self._last = clock()
        self._bar = None
        if mode == "bar":
            from tqdm import tqdm  # lazy: start-up

            # tqdm's own remaining time (runs per elapsed second) is left out: see the
            # module docstring
            self._bar = tqdm(total=total, initial=initial, desc=desc, unit="run",
                             file=sys.stderr, dynamic_ncols=True, leave=False,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt}"
                                        " [{elapsed}{postfix}]")
            self._bar.set_postfix_str(self._postfix(), refresh=False)

    def time_left_s(self) -> float | None:
        """The time left [s] (module docstring); ``None`` before a run's time is known."""
        if self._runs == 0:
            return None
        return (self.total - self.done) * (self._run_s / self._runs) / self.workers

    def _left_text(self) -> str:
        left = self.time_left_s()
        return "time left not known yet" if left is None else f"about {_duration(left)} left"

    def _postfix(self) -> str:
        return f"{self.failed} failed, {self._left_text()}"

    def update(self, *, failed: bool = False, run_time_s: float | None = None) -> None:
        """One more run done (``failed``: it could not finish), which took ``run_time_s``
        [s] in its worker (``None`` or NaN: not measured)."""
        self.done += 1
        self.failed += failed
        if run_time_s is not None and run_time_s == run_time_s and run_time_s >= 0.0:
            self._run_s += float(run_time_s)
            self._runs += 1
        if self._bar is not None:
            self._bar.set_postfix_str(self._postfix(), refresh=False)
            self._bar.update(1)
        elif self.mode == "lines":
            now = self._clock()
            if now - self._last >= LINE_INTERVAL_S and self.done < self.total:
                self._last = now
                print(f"{self.desc}: {self.done}/{self.total} runs done, {self.failed} failed, "
                      f"{_duration(now - self.t0)} so far, {self._left_text()}",
                      file=sys.stderr, flush=True)

    def note(self, text: str) -> None:
        """A line of its own (e.g. a lost worker), above the bar."""
        if self._bar is not None:
            self._bar.write(text, file=sys.stderr)
        elif self.mode == "lines":
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
