"""The residual function of a fit over one or more runs (logs of the same robot).

The fit vector is θ = [free parameters / their scale, the wheel-speed averaging window in
samples, per run with a pose its initial pose (x, y, θ)]. Each run is simulated from its own
first row (:func:`~ddwmr_twin.calibration.model.predict`); the residuals are, per run and
logged signal, (model − log)/σ_signal, σ pooled over the runs (one weight per signal: the
runs are of one robot and one set of sensors).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ddwmr_twin.calibration.model import (
    SIGNAL_UNITS,
    measured_signals,
    pose_fresh_rows,
    predict,
)
from ddwmr_twin.calibration.parameters import NATURAL_ZERO, with_values
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.params import RobotParams

__all__ = ["Problem", "UPPER", "WINDOW_MAX_S", "DELAY_MAX_S"]

UPPER = {"wheel_radius_m": 2.0, "half_track_m": 10.0, "input_delay_s": 0.25}
"""Upper bounds of the fit (beyond them the robot is not a differential drive we model)."""
WINDOW_MAX_S = 0.2
"""Longest wheel-speed averaging window the fit considers [s] (a motor controller's velocity
filter: 100 ms on some; at least four samples)."""
DELAY_MAX_S = UPPER["input_delay_s"]

_DEFAULT_SCALE = 1e-3
_SCALE_FLOOR = {"rad/s": 1e-3, "A": 1e-3, "m": 1e-4, "rad": 1e-4}
"""Scale of a signal that barely moves (a straight run's heading), to judge what the log
sees: about a sensor's resolution."""
_POSE = ("x_m", "y_m", "theta_rad")


class Problem:
    """The residual function of one fit pass over ``logs`` and its bookkeeping."""

    def __init__(self, logs: Sequence[RobotLog], base: RobotParams, free: list[str],
                 start: dict[str, float]) -> None:
        self.logs = tuple(logs)
        self.base = base
        self.free = free
        self.scale = np.array([start[n] if start[n] > 0.0 else _DEFAULT_SCALE for n in free])
        self.ts = self.logs[0].sample_interval_s
        self.meas = [measured_signals(log) for log in self.logs]
        self.names = list(self.meas[0])
        self.masks = []
        rows = []
        offset = 0
        for log, meas in zip(self.logs, self.meas, strict=True):
            fresh = pose_fresh_rows(log)
            mask = {s: (fresh if s in _POSE else slice(None)) for s in meas}
            self.masks.append(mask)
            r = np.arange(log.n_samples) + offset
            rows.extend(r[mask[s]] for s in self.names)
            offset += log.n_samples
        self.n_rows = offset
        self.rows = np.concatenate(rows)
        pooled = {s: np.concatenate([m[s][k[s]] for m, k in zip(self.meas, self.masks,
                                                                  strict=True)])
                  for s in self.names}
        self.sigma = {s: max(float(np.sqrt(np.mean(v**2))), 1e-12) for s, v in pooled.items()}
        self.rms = {s: max(float(np.sqrt(np.mean(v**2))), _SCALE_FLOOR[SIGNAL_UNITS[s]])
                    for s, v in pooled.items()}
        self.has_pose = self.logs[0].pose is not None
        self.n_pose = 3 * len(self.logs) if self.has_pose else 0

    def theta0(self, start: dict[str, float]) -> np.ndarray:
        pose: list[float] = []
        if self.has_pose:
            for log, meas in zip(self.logs, self.meas, strict=True):
                pose += [float(log.pose[0, 0]), float(log.pose[0, 1]),
                         float(meas["theta_rad"][0])]
        return np.array([start[n] / s for n, s in zip(self.free, self.scale, strict=True)]
                        + [0.5] + pose)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [], []
        for n, s in zip(self.free, self.scale, strict=True):
            key = n.rpartition(".")[2]
            lo.append(0.0 if key in NATURAL_ZERO else 1e-6)
            hi.append(UPPER.get(key, 1e6) / s)
        lo += [-2.0] + [-np.inf] * self.n_pose
        hi += [max(4.0, WINDOW_MAX_S / self.ts)] + [np.inf] * self.n_pose
        return np.array(lo), np.array(hi)

    def unpack(self, theta: np.ndarray) -> tuple[RobotParams, float, list[tuple | None]]:
        nf = len(self.free)
        values = {n: float(v) for n, v in zip(self.free, theta[:nf] * self.scale,
                                              strict=True)}
        params = with_values(self.base, values)
        window = float(theta[nf]) * self.ts
        poses: list[tuple | None] = [None] * len(self.logs)
        if self.has_pose:
            for k in range(len(self.logs)):
                poses[k] = tuple(float(v) for v in theta[nf + 1 + 3 * k:nf + 4 + 3 * k])
        return params, window, poses

    def signals(self, theta: np.ndarray) -> list[dict[str, np.ndarray]]:
        params, window, poses = self.unpack(theta)
        return [predict(params, log, window_s=window, pose0=pose)
                for log, pose in zip(self.logs, poses, strict=True)]

    def residual(self, preds: list[dict[str, np.ndarray]]) -> np.ndarray:
        parts = []
        for pred, meas, mask in zip(preds, self.meas, self.masks, strict=True):
            for s in self.names:
                parts.append((pred[s][mask[s]] - meas[s][mask[s]]) / self.sigma[s])
        return np.concatenate(parts)

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        try:
            preds = self.signals(theta)
        except ParameterError:               # a trial point outside the physical ranges
            return np.full(self.rows.size, 1e6)
        out = self.residual(preds)
        if not np.all(np.isfinite(out)):
            return np.full(self.rows.size, 1e6)
        return out

    def rms_of(self, preds: list[dict[str, np.ndarray]]) -> dict[str, float]:
        """Per signal, the RMS of model − log over every run's used rows (SI)."""
        out = {}
        for s in self.names:
            d = np.concatenate([(p[s][k[s]] - m[s][k[s]]) for p, m, k in
                                zip(preds, self.meas, self.masks, strict=True)])
            out[s] = float(np.sqrt(np.mean(d**2)))
        return out

    def design_factor(self) -> np.ndarray:
        """Per residual, σ/RMS: the Jacobian on the fixed scale of each signal's RMS."""
        parts = []
        for mask, log in zip(self.masks, self.logs, strict=True):
            for s in self.names:
                size = np.arange(log.n_samples)[mask[s]].size
                parts.append(np.full(size, self.sigma[s] / self.rms[s]))
        return np.concatenate(parts)
