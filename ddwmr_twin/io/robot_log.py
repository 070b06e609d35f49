"""A robot's log in memory: what a differential-drive robot (or a twin run) recorded, in SI.

One row per sample, time strictly increasing. Required: the terminal voltages and the
*wheel* (not motor) speeds of both sides. Optional, each as a group: the armature currents,
and the planar pose of the axle midpoint (x, y in the world/``odom`` frame, heading θ
unwrapped or not). The same layout is the CSV file (:mod:`ddwmr_twin.io.log_csv`, column
names in :data:`COLUMNS`) and the ROS 2 bag (:mod:`ddwmr_twin.io.log_bag`).

Sample k's voltage is the one applied from t_k until t_{k+1} (zero-order hold), as a motor
driver holds a PWM duty between updates; the other signals are measured at t_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ddwmr_twin.errors import LogError

__all__ = ["RobotLog", "REQUIRED_COLUMNS", "CURRENT_COLUMNS", "POSE_COLUMNS", "COLUMNS"]

REQUIRED_COLUMNS = ("time_s", "voltage_right_v", "voltage_left_v", "wheel_speed_right_rad_s",
                    "wheel_speed_left_rad_s")
"""Columns every log has: time [s], terminal voltages [V], wheel speeds [rad/s]."""
CURRENT_COLUMNS = ("current_right_a", "current_left_a")
"""Optional armature currents [A] (both or neither)."""
POSE_COLUMNS = ("x_m", "y_m", "theta_rad")
"""Optional pose of the axle midpoint: x, y [m] and heading [rad] (all three or none)."""
COLUMNS = REQUIRED_COLUMNS + CURRENT_COLUMNS + POSE_COLUMNS
"""Every accepted column, in the order the writers use."""


def _pairs(value: np.ndarray | None, name: str, n: int, *, width: int) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.array(value, dtype=float)   # a copy: the log owns its arrays
    if arr.shape != (n, width):
        raise LogError(f"log {name} must have shape ({n}, {width}), got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class RobotLog:
    """A validated log (arrays are read-only copies).

    Attributes:
        time_s: sample times, shape (N,), strictly increasing [s].
        voltage_v: terminal voltages (right, left), shape (N, 2) [V].
        wheel_speed_rad_s: wheel speeds (right, left), shape (N, 2) [rad/s].
        current_a: armature currents (right, left), shape (N, 2) [A], or ``None``.
        pose: x [m], y [m], θ [rad] of the axle midpoint, shape (N, 3), or ``None``.
        source: the file it was read from, if any (for messages).

    Raises:
        LogError: a wrong shape, fewer than 2 samples, a non-finite value (naming the column
            and the row), or time not strictly increasing (naming the row).
    """

    time_s: np.ndarray
    voltage_v: np.ndarray
    wheel_speed_rad_s: np.ndarray
    current_a: np.ndarray | None = None
    pose: np.ndarray | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        t = np.array(self.time_s, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise LogError(f"{self._where()}needs at least 2 samples, got time of shape "
                           f"{t.shape}")
        t.setflags(write=False)
        n = t.size
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "voltage_v", _pairs(self.voltage_v, "voltage_v", n, width=2))
        object.__setattr__(self, "wheel_speed_rad_s",
                           _pairs(self.wheel_speed_rad_s, "wheel_speed_rad_s", n, width=2))
        object.__setattr__(self, "current_a", _pairs(self.current_a, "current_a", n, width=2))
        object.__setattr__(self, "pose", _pairs(self.pose, "pose", n, width=3))
        for name, col in self.columns().items():
            bad = np.flatnonzero(~np.isfinite(col))
            if bad.size:
                raise LogError(f"{self._where()}column {name} is {float(col[bad[0]])!r} at row "
                               f"{bad[0] + 1} (data rows counted from 1): every value must be "
                               "a finite number")
        steps = np.diff(t)
        bad = np.flatnonzero(~(steps > 0.0))
        if bad.size:
            k = int(bad[0]) + 1
            raise LogError(f"{self._where()}time_s must be strictly increasing: row {k + 1} has "
                           f"{t[k]!r} s after {t[k - 1]!r} s at row {k}")

    def _where(self) -> str:
        return f"log {self.source!r}: " if self.source else "log: "

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def sample_interval_s(self) -> float:
        """Median interval between samples [s]."""
        return float(np.median(np.diff(self.time_s)))

    @property
    def has_currents(self) -> bool:
        return self.current_a is not None

    @property
    def has_pose(self) -> bool:
        return self.pose is not None

    def columns(self) -> dict[str, np.ndarray]:
        """The log as named columns (:data:`COLUMNS` order, present ones only), shape (N,)."""
        out = {"time_s": self.time_s,
               "voltage_right_v": self.voltage_v[:, 0], "voltage_left_v": self.voltage_v[:, 1],
               "wheel_speed_right_rad_s": self.wheel_speed_rad_s[:, 0],
               "wheel_speed_left_rad_s": self.wheel_speed_rad_s[:, 1]}
        if self.current_a is not None:
            out["current_right_a"] = self.current_a[:, 0]
            out["current_left_a"] = self.current_a[:, 1]
        if self.pose is not None:
            for k, name in enumerate(POSE_COLUMNS):
                out[name] = self.pose[:, k]
        return out

    @classmethod
    def from_columns(cls, columns: dict[str, np.ndarray], *,
                     source: str | None = None) -> RobotLog:
        """A log from named columns (:data:`COLUMNS`); unknown or missing ones raise LogError
        naming them and the accepted names."""
        where = f"log {source!r}: " if source else "log: "
        unknown = [c for c in columns if c not in COLUMNS]
        if unknown:
            raise LogError(f"{where}unknown column {unknown[0]!r}; accepted: "
                           f"{', '.join(COLUMNS)}")
        missing = [c for c in REQUIRED_COLUMNS if c not in columns]
        if missing:
            raise LogError(f"{where}required column {missing[0]!r} is missing (required: "
                           f"{', '.join(REQUIRED_COLUMNS)})")
        groups = []
        for group, what in ((CURRENT_COLUMNS, "currents"), (POSE_COLUMNS, "pose")):
            have = [c for c in group if c in columns]
            if have and len(have) != len(group):
                lack = [c for c in group if c not in columns]
                raise LogError(f"{where}the {what} columns come together: {', '.join(have)} "
                               f"without {', '.join(lack)}")
            groups.append(np.column_stack([columns[c] for c in group]) if have else None)

        def pair(a: str, b: str) -> np.ndarray:
            return np.column_stack([columns[a], columns[b]])

        return cls(time_s=np.asarray(columns["time_s"], float),
                   voltage_v=pair("voltage_right_v", "voltage_left_v"),
                   wheel_speed_rad_s=pair("wheel_speed_right_rad_s", "wheel_speed_left_rad_s"),
                   current_a=groups[0], pose=groups[1], source=source)

    def same_samples(self, other: RobotLog, *, time_tol_s: float = 0.0,
                     heading_tol_rad: float = 0.0) -> bool:
        """True if ``other`` has the same columns and values: bit for bit, but for times
        within ``time_tol_s`` (a bag stores whole nanoseconds) and headings within
        ``heading_tol_rad`` (a bag stores a quaternion)."""
        a, b = self.columns(), other.columns()
        if a.keys() != b.keys() or self.n_samples != other.n_samples:
            return False
        tols = {"time_s": time_tol_s, "theta_rad": heading_tol_rad}
        for k in a:
            tol = tols.get(k, 0.0)
            if tol == 0.0:
                if not np.array_equal(a[k], b[k]):
                    return False
            elif not np.all(np.abs(a[k] - b[k]) <= tol):
                return False
        return True

    def describe(self) -> str:
        """One line for people: samples, duration, rate, the optional signals present."""
        rate = 1.0 / self.sample_interval_s
        extras = [w for w, have in (("currents", self.has_currents), ("pose", self.has_pose))
                  if have]
        return (f"{self.n_samples} samples over {self.duration_s:.3f} s ({rate:.4g} Hz), "
                f"voltages and wheel speeds" + "".join(f", {e}" for e in extras))
