"""Reference trajectories for the flat outputs X, Y, with analytic first and second derivatives.

Every reference answers :meth:`Reference.sample` (one instant, plain floats: the controller's
hot path) and :meth:`Reference.evaluate` (arrays, for metrics and sinks). The reference
heading is θ_ref = atan2(Ẏ_ref, Ẋ_ref), unwrapped; where the reference is at rest it holds
the nearest defined direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from ddwmr_twin.errors import ScenarioError

__all__ = ["RefSample", "Reference", "Lissajous", "circle", "eight", "WaypointSpline",
           "heading_of"]


class RefSample(NamedTuple):
    """Reference at one instant: position [m], velocity [m/s], acceleration [m/s²]."""

    x: float
    y: float
    dx: float
    dy: float
    ddx: float
    ddy: float


_new_tuple = tuple.__new__
"""``_new_tuple(RefSample, values)``: a RefSample without the NamedTuple's Python-level
__new__ (a third of the cost of a sample)."""


class Reference(Protocol):
    """A C² planar reference X_ref(t), Y_ref(t)."""

    def sample(self, t: float) -> RefSample:
        """Position, velocity and acceleration at time ``t`` [s]."""

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """(x, y, dx, dy, ddx, ddy) at times ``t`` (shape (N,)), each shape (N,)."""


def heading_of(dx: np.ndarray, dy: np.ndarray, *, speed_eps: float = 1e-9) -> np.ndarray:
    """Unwrapped heading atan2(dy, dx) of a velocity series [rad], shape (N,).

    Samples with speed below ``speed_eps`` [m/s] take the nearest defined heading; a series
    that never moves has heading 0.
    """
    dx = np.asarray(dx, dtype=float)
    dy = np.asarray(dy, dtype=float)
    moving = np.hypot(dx, dy) > speed_eps
    if not moving.any():
        return np.zeros_like(dx)
    idx = np.arange(dx.size)
    valid = idx[moving]
    nearest = valid[np.clip(np.searchsorted(valid, idx), 0, valid.size - 1)]
    prev = valid[np.clip(np.searchsorted(valid, idx) - 1, 0, valid.size - 1)]
    use = np.where(np.abs(prev - idx) < np.abs(nearest - idx), prev, nearest)
    return np.unwrap(np.arctan2(dy[use], dx[use]))


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"reference {name} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Lissajous:
    """X = cx + ax sin(wx t + px), Y = cy + ay sin(wy t + py).

    Covers the paper's circle (eq. 24: px = π/2, wx = wy) and eight (eq. 26: wy = 2 wx).

    Attributes:
        center_m: (cx, cy) [m]. amplitude_m: (ax, ay) [m].
        angular_rate_rad_s: (wx, wy) [rad/s]. phase_rad: (px, py) [rad].
    """

    center_m: tuple[float, float]
    amplitude_m: tuple[float, float]
    angular_rate_rad_s: tuple[float, float]
    phase_rad: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("center_m", "amplitude_m", "angular_rate_rad_s", "phase_rad"):
            value = getattr(self, name)
            if not isinstance(value, (tuple, list)) or len(value) != 2:
                raise ScenarioError(f"reference {name} must be a pair of numbers, got {value!r}")
            object.__setattr__(self, name, tuple(_finite(name, v) for v in value))
        (cx, cy), (ax, ay) = self.center_m, self.amplitude_m
        (wx, wy), (px, py) = self.angular_rate_rad_s, self.phase_rad
        # not a field: the products of constants in sample(), rounded as there (left to right)
        object.__setattr__(self, "_coef", (cx, cy, ax, ay, wx, wy, px, py, ax * wx, ay * wy,
                                           -ax * wx * wx, -ay * wy * wy))

    def sample(self, t: float) -> RefSample:
        cx, cy, ax, ay, wx, wy, px, py, vx, vy, acx, acy = self._coef
        arg_x, arg_y = wx * t + px, wy * t + py
        sx, sy = math.sin(arg_x), math.sin(arg_y)
        return _new_tuple(RefSample, (cx + ax * sx, cy + ay * sy, vx * math.cos(arg_x),
                                      vy * math.cos(arg_y), acx * sx, acy * sy))

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        t = np.asarray(t, dtype=float)
        (cx, cy), (ax, ay) = self.center_m, self.amplitude_m
        (wx, wy), (px, py) = self.angular_rate_rad_s, self.phase_rad
        sx, cxs = np.sin(wx * t + px), np.cos(wx * t + px)
        sy, cys = np.sin(wy * t + py), np.cos(wy * t + py)
        return (cx + ax * sx, cy + ay * sy, ax * wx * cxs, ay * wy * cys,
                -ax * wx * wx * sx, -ay * wy * wy * sy)


def circle(*, center_m: tuple[float, float] = (0.5, 0.3), radius_m: float = 0.7,
           period_s: float = 30.0, clockwise: bool = False) -> Lissajous:
    """The paper's circle, eq. (24): X = cx + r cos(2πt/T), Y = cy + r sin(2πt/T)."""
    r = _finite("radius_m", radius_m)
    period = _finite("period_s", period_s)
    if r <= 0 or period <= 0:
        raise ScenarioError(f"circle radius_m and period_s must be > 0, got {r}, {period}")
    w = 2.0 * math.pi / period * (-1.0 if clockwise else 1.0)
    return Lissajous(center_m=tuple(center_m), amplitude_m=(r, r), angular_rate_rad_s=(w, w),
                     phase_rad=(math.pi / 2.0, 0.0))


def eight(*, center_m: tuple[float, float] = (0.5, 0.3), amplitude_m: tuple[float, float] =
          (0.7, 0.7), period_s: float = 30.0) -> Lissajous:
    """The paper's eight, eq. (26): X = cx + ax sin(2πt/T), Y = cy + ay sin(4πt/T)."""
    period = _finite("period_s", period_s)
    if period <= 0:
        raise ScenarioError(f"eight period_s must be > 0, got {period}")
    w = 2.0 * math.pi / period
    return Lissajous(center_m=tuple(center_m), amplitude_m=tuple(amplitude_m),
                     angular_rate_rad_s=(w, 2.0 * w))


class WaypointSpline:
    """C² cubic spline through timed waypoints, at rest at both ends (clamped).

    Before the first time it holds the first waypoint, after the last time the last one.

    Args:
        times_s: strictly increasing waypoint times, shape (K,), K ≥ 2 [s].
        points_m: waypoints, shape (K, 2) [m].
    """

    def __init__(self, times_s: np.ndarray, points_m: np.ndarray) -> None:
        t = np.asarray(times_s, dtype=float)
        p = np.asarray(points_m, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ScenarioError(f"spline needs at least 2 waypoint times, got {t.size}")
        if p.shape != (t.size, 2):
            raise ScenarioError(
                f"spline waypoints must be {t.size} pairs [x, y] (one per time), got shape "
                f"{p.shape}")
        if not (np.isfinite(t).all() and np.isfinite(p).all()):
            raise ScenarioError("spline times and waypoints must be finite numbers")
        if np.any(np.diff(t) <= 0):
            raise ScenarioError("spline waypoint times must be strictly increasing")
        self.times_s = t
        self.points_m = p
        from scipy.interpolate import CubicSpline  # lazy: start-up (scipy.interpolate ≈ 0.5 s)

        self._spline = CubicSpline(t, p, bc_type="clamped", axis=0)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)

    def sample(self, t: float) -> RefSample:
        t0, t1 = self.times_s[0], self.times_s[-1]
        if t <= t0 or t >= t1:
            p = self.points_m[0] if t <= t0 else self.points_m[-1]
            return RefSample(float(p[0]), float(p[1]), 0.0, 0.0, 0.0, 0.0)
        p, v, a = self._spline(t), self._d1(t), self._d2(t)
        return RefSample(float(p[0]), float(p[1]), float(v[0]), float(v[1]), float(a[0]),
                         float(a[1]))

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        t = np.clip(np.asarray(t, dtype=float), self.times_s[0], self.times_s[-1])
        p, v, a = self._spline(t), self._d1(t), self._d2(t)
        inside = (t > self.times_s[0]) & (t < self.times_s[-1])
        v = v * inside[:, None]
        a = a * inside[:, None]
        return p[:, 0], p[:, 1], v[:, 0], v[:, 1], a[:, 0], a[:, 1]
