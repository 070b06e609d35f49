"""Progress of a study on stderr: runs done / total, failures and the time left.

A tqdm bar on a terminal; on anything else (a log file) a plain line at most every
:data:`LINE_INTERVAL_S`, so hours-long studies leave a readable trace; notes (a lost worker)
go the same way.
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
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.mode, self.total, self.done, self.initial = mode, total, initial, initial
        self.failed = 0
        self.desc = desc
        self._clock = clock
        self.t0 = self._last = clock()
        self._bar = None
        if mode == "bar":
            from tqdm import tqdm  # lazy: start-up

            self._bar = tqdm(total=total, initial=initial, desc=desc, unit="run",
                             file=sys.stderr, dynamic_ncols=True, leave=False)
            self._bar.set_postfix(failed=0)

    def update(self, *, failed: bool = False) -> None:
        """One more run done (``failed``: it could not finish)."""
        self.done += 1
        self.failed += failed
        if self._bar is not None:
            if failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)
            self._bar.update(1)
        elif self.mode == "lines":
            now = self._clock()
            if now - self._last >= LINE_INTERVAL_S and self.done < self.total:
                self._last = now
                ran = self.done - self.initial
                left = (now - self.t0) / ran * (self.total - self.done)
                print(f"{self.desc}: {self.done}/{self.total} runs done, {self.failed} failed, "
                      f"{_duration(now - self.t0)} so far, about {_duration(left)} left",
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
