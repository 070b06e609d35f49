"""Where a run's samples go while it runs: one preallocated array of per-tick rows
(:class:`TickStore`) and MuJoCo's own state at the capture rate (:class:`TraceStore`).

Rows are written straight from Python floats, so the loop allocates nothing per tick; the
result (:mod:`ddwmr_twin.sim.result`) is built from views of them at the end.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.plants.base import Plant
from ddwmr_twin.sim.result import PlantTrace, capture_indices

__all__ = ["TickStore", "TraceStore", "check_capture_rate", "make_tracer"]


class TickStore:
    """Samples of a run in one preallocated array, a row per control tick written straight
    from its Python floats (``struct.pack_into``, ~1 k instructions a row against ~6 k for
    NumPy's conversion of a list of tuples).

    Row layout of a tick (15 values, then 7 measured ones with a sensor chain or faults): the
    true reading (7), ν, ω, ν_ref, ω_ref, u_R, u_L, wheel slip (right, left).
    """

    def __init__(self, n_rows: int, measured: bool) -> None:
        width = 15 + (7 if measured else 0)
        self.rows = np.empty((n_rows, width))
        self.row_bytes = 8 * width
        self.write = partial(struct.Struct(f"{width}d").pack_into, memoryview(self.rows))
        """``write(k * row_bytes, *values)``: row k."""
        self.measured = measured
        self.k = 0                      # rows filled

    @classmethod
    def filled(cls, rows: np.ndarray) -> TickStore:
        """A store of rows already simulated (shape (m, 15), true values only; copied into
        a C-contiguous array), e.g. one run of a batch."""
        if rows.ndim != 2 or rows.shape[1] != 15:
            raise ValueError(f"rows must have shape (m, 15), got {rows.shape}")
        store = cls(rows.shape[0], measured=False)
        store.rows[...] = rows
        store.k = rows.shape[0]
        return store

    def columns(self, m: int) -> dict[str, np.ndarray]:
        """The first ``m`` samples by name: x, y, θ, ν, ω, ν_ref, ω_ref, shape (m,); ws, i, u,
        slip, shape (m, 2) (right, left); with measured ones mx, my, mθ and mws, mi. Views of
        the rows: the result's arrays share this one buffer (strided, not copied, so a run's
        peak memory is its rows once, not twice)."""
        r = self.rows[:m]
        cols = {name: r[:, j] for j, name in enumerate(("x", "y", "th"))}
        cols.update(ws=r[:, 3:5], i=r[:, 5:7])
        cols.update({name: r[:, 7 + j] for j, name in enumerate(("nu", "om", "nu_ref",
                                                                  "om_ref"))})
        cols.update(u=r[:, 11:13], slip=r[:, 13:15])
        if self.measured:
            cols.update({name: r[:, 15 + j] for j, name in enumerate(("mx", "my", "mth"))})
            cols.update(mws=r[:, 18:20], mi=r[:, 20:22])
        return cols


class TraceStore:
    """Rows of :meth:`MujocoPlant.capture` at the samples ``idx``, in preallocated arrays
    (written in place by ``MujocoPlant.capture_into``)."""

    def __init__(self, capture: Callable[[Sequence[np.ndarray], int], None],
                 layout: tuple[tuple[str, ...], tuple[str, ...]], idx: np.ndarray,
                 chassis: str = "chassis") -> None:
        self.capture = capture
        self.chassis = chassis
        self.bodies, self.contacts = layout
        self.idx = idx
        m, b, c = idx.size, len(self.bodies), len(self.contacts)
        self.arrays = (np.empty((m, b, 3)), np.empty((m, b, 4)), np.empty((m, 2)),
                       np.empty((m, c, 3)), np.empty((m, c, 3)), np.empty((m, c)),
                       np.empty((m, 2, 3)))
        self.j = 0

    @property
    def first(self) -> int:
        return int(self.idx[0])

    def take(self, k: int) -> int:
        """Capture sample ``k``; returns the next sample to capture (−1: none left)."""
        j = self.j
        self.capture(self.arrays, j)
        self.j = j + 1
        return int(self.idx[j + 1]) if j + 1 < self.idx.size else -1

    def trace(self, ts: float) -> PlantTrace:
        """The rows captured so far as a :class:`PlantTrace` (views)."""
        j = self.j
        pos, quat, wheel, point, force, normal, slip = (a[:j] for a in self.arrays)
        sample = self.idx[:j]
        return PlantTrace(sample_index=sample, time_s=sample * ts, body_names=self.bodies,
                          body_pos_m=pos, body_quat_wxyz=quat, wheel_angle_rad=wheel,
                          contact_names=self.contacts, contact_point_m=point,
                          contact_force_n=force, contact_normal_force_n=normal,
                          wheel_slip_velocity_m_s=slip, chassis_name=self.chassis)


def check_capture_rate(rate_hz: Any) -> None:
    if rate_hz is not None and not (isinstance(rate_hz, (int, float))
                                    and not isinstance(rate_hz, bool)
                                    and math.isfinite(rate_hz) and rate_hz > 0):
        raise ParameterError(f"capture_rate_hz must be a finite number > 0 [Hz] or None, got "
                             f"{rate_hz!r}")


def make_tracer(plant: Plant, n: int, rate_hz: float | None, control_rate_hz: float
            ) -> TraceStore | None:
    if rate_hz is None:
        return None
    capture = getattr(plant, "capture_into", None)
    if capture is None:   # the analytic plant: its planar pose is all it has
        return None
    names = getattr(plant, "names", None)
    return TraceStore(capture, plant.trace_layout(),  # type: ignore[attr-defined]
                      capture_indices(n + 1, control_rate_hz, float(rate_hz)),
                      chassis=names.chassis if names is not None else "chassis")
