"""Recordings in tests: an .rrd read back (every chunk of the first recording, grouped by
entity) and a headless Rerun receiver standing in for a live viewer."""

from __future__ import annotations

import contextlib
import shutil
import signal
import socket
import subprocess
import time
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest

from ddwmr_twin.sinks.rerun.style import TIMELINE

__all__ = ["Rrd", "free_port", "rerun_receiver", "timed_rows"]


class Rrd:
    """All chunks of the first recording of an .rrd, grouped by entity path."""

    def __init__(self, path: Path) -> None:
        from rerun.chunk import RrdReader

        reader = RrdReader(path)
        self.blueprints = reader.blueprints()
        self.chunks: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.rows: dict[str, int] = defaultdict(int)
        for ch in reader.stream():
            self.chunks[ch.entity_path].append(ch.to_record_batch())
            self.rows[ch.entity_path] += ch.num_rows

    @property
    def paths(self) -> set[str]:
        return set(self.chunks)

    def batch(self, path: str, column: str) -> pa.RecordBatch:
        """The one chunk of ``path`` that holds ``column``."""
        found = [b for b in self.chunks[path] if column in b.schema.names]
        assert len(found) == 1, f"{path}: {len(found)} chunks hold {column}"
        return found[0]

    def times(self, path: str, column: str) -> np.ndarray:
        """``sim_time`` [s] of the rows of ``column`` at ``path``."""
        b = self.batch(path, column)
        ns = b.column(TIMELINE).cast(pa.int64()).to_numpy()
        return ns * 1e-9

    def values(self, path: str, column: str) -> np.ndarray:
        """Rows of a fixed-width numeric column as an array (rows, instances[, width])."""
        col = self.batch(path, column).column(column)
        flat = pc.list_flatten(col)
        n = len(col)
        if pa.types.is_fixed_size_list(flat.type):
            width = flat.type.list_size
            return pc.list_flatten(flat).to_numpy().reshape(n, -1, width)
        return flat.to_numpy(zero_copy_only=False).reshape(n, -1)

    def strips(self, path: str, column: str) -> list[np.ndarray]:
        """Each row's first line strip, as (points, dim) arrays."""
        col = self.batch(path, column).column(column)
        out = []
        for row in col.to_pylist():
            assert len(row) == 1
            out.append(np.array(row[0], float))
        return out

    def text(self, path: str, column: str) -> list[str]:
        return [v for row in self.batch(path, column).column(column).to_pylist() for v in row]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def timed_rows(path: Path) -> dict[str, int] | None:
    """Rows on the ``sim_time`` timeline per entity of the .rrd at ``path`` (all its
    recordings; 0 for an entity with static rows only); ``None`` while the file cannot be
    read whole (being written)."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    try:
        with warnings.catch_warnings():     # a file being written has no footer yet
            warnings.simplefilter("ignore")
            for ch in RrdReader(str(path)).stream():
                timed = TIMELINE in ch.to_record_batch().schema.names
                rows[ch.entity_path] = rows.get(ch.entity_path, 0) + (ch.num_rows if timed
                                                                       else 0)
    except Exception:       # absent, or its last message half written
        return None
    return rows


def _wait_for(save_to: Path, like: Path, server: subprocess.Popen, deadline_s: float) -> None:
    """Until the receiver's file ``save_to`` holds every entity of ``like`` (but the
    recording's ``/__properties``) with every row ``like`` holds on the ``sim_time`` timeline
    (``like``: the file the sender wrote beside the stream; once the sender returned it is
    complete and the stream sent, but the receiver may still be writing). The deadline only
    turns a hang into a failure."""
    want = timed_rows(like)
    assert want, f"the reference recording {like} cannot be read or is empty"
    want.pop("/__properties", None)
    end = time.monotonic() + deadline_s
    while True:
        got = timed_rows(save_to) or {}
        short = {e: got.get(e) for e, n in want.items() if e not in got or got[e] < n}
        if not short:
            return
        if server.poll() is not None or time.monotonic() > end:
            pytest.fail(f"the live viewer did not receive the recording within {deadline_s:g} "
                        f"s (server exit {server.poll()}); short (rows received of "
                        f"{like.name}'s, None: absent): {short}")
        time.sleep(0.05)


@contextlib.contextmanager
def rerun_receiver(save_to: Path, *, like: Path, deadline_s: float = 120.0):
    """A headless `rerun --save FILE` viewer on a free local port (yields the port); it
    stands in for a live viewer and writes what it received to ``save_to``.

    The block streams a run to the port and writes the same run to the file ``like``; on
    leaving it, the receiver is stopped only once ``save_to`` holds every entity of ``like``
    and every row it holds on the ``sim_time`` timeline (polled every 50 ms; ``deadline_s``
    [s] only turns a hang into a failure): no sleep that a loaded machine could outlast.
    """
    exe = shutil.which("rerun")
    if exe is None:
        pytest.fail("the `rerun` CLI (installed with rerun-sdk, a dependency) is not on PATH")
    port = free_port()
    server = subprocess.Popen([exe, "--bind", "127.0.0.1", "--port", str(port), "--save",
                               str(save_to)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              start_new_session=True)
    try:
        end = time.monotonic() + deadline_s
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                assert server.poll() is None, server.stderr.read().decode()[-1000:]
                assert time.monotonic() < end, "the rerun server did not start"
                time.sleep(0.1)
        yield port
        _wait_for(save_to, like, server, deadline_s)
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(timeout=15)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(timeout=5)
