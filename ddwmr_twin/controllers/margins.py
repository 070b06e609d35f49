"""Stability margins of the sampled inner loop (state feedback with integral action) on one
plant: the gains designed on the design model, the plant a sample of the uncertainty set.

The inner loop (:class:`~ddwmr_twin.controllers.cascaded.InnerLoop`) is linear, so on a plant
with parameters p it is the discrete closed loop of

    ξ[k+1] = ξ[k] − T C₀ M x[k]                       (the integrated error, r = 0)
    x[k+1] = A_d x[k] + B_late u[k−q] + B_early u[k−q−1]   (the plant's ZOH, its delay)
    u[k]   = −K1 ξ[k] − K2 M x[k]  (− Σ_j G_j u[k−d+j] with the latency predictor)

with A, B, C of eq. (4) for p, C₀ the design model's output matrix, M = diag(1, i_G,0/i_G,
1, i_G,0/i_G) what the controller makes of the wheel speeds with the design model's gear
ratios, d the latency the controller compensates and q = d + m the plant's whole-period
delay. A delay τ = (d + m + ε) T with 0 ≤ ε < 1 splits each held input over the period:
B_late = Γ((1 − ε) T), B_early = e^{A(1−ε)T} Γ(ε T), Γ(h) = ∫₀^h e^{As} ds B (exact for a
zero-order hold; ε = 0 gives B_late = B_d, B_early = 0). The state of the closed loop is
[ξ, x, u[k−1], …, u[k−D]].

Reported per plant (:func:`inner_loop_margins`):

- ``spectral_radius``: the largest |eigenvalue| of that closed loop (d and the plant's own
  latency only): below 1 is stable; 1 − ρ is the margin;
- ``gain_margin_up`` / ``gain_margin_down``: the range [g_down, g_up] of a common factor g on
  both voltages (an actuator gain error) within which the loop stays stable, found on a
  geometric grid from 1 and refined by bisection (``None`` up: stable to
  :data:`GAIN_LIMIT`; 0.0 down: stable to 1/:data:`GAIN_LIMIT`);
- ``delay_margin_s``: the least extra input delay τ [s] (any fraction of a period) that
  destabilises it, on a grid of T/8 and refined by bisection (``None``: stable up to
  :data:`DELAY_LIMIT_PERIODS` periods).

The outer loop (feedback linearisation, nonlinear, with bounds) is not part of this: its
stability on each sample is what the sampled runs show.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ddwmr_twin.controllers.cascaded import InnerLoop
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import RobotParams

__all__ = ["InnerLoopModel", "inner_loop_margins", "GAIN_LIMIT", "DELAY_LIMIT_PERIODS",
           "input_split"]

GAIN_LIMIT = 100.0
"""Largest gain factor searched (and 1/GAIN_LIMIT the smallest) [-]."""
DELAY_LIMIT_PERIODS = 20
"""Longest extra delay searched [control periods]."""
_GRID_GAIN = 1.05          # ratio of the gain grid
_GRID_DELAY = 8            # delay grid steps per period
_BISECT = 24               # bisection steps (6e-8 of the bracket)


def _gamma(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{Ah}, ∫₀^h e^{As} ds B) for a zero-order-held input over ``h`` [s] (Van Loan)."""
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a * h
    big[:n, n:] = b * h
    e = expm(big)
    return e[:n, :n], e[:n, n:]


def input_split(a: np.ndarray, b: np.ndarray, period_s: float, frac: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_d, B_late, B_early) of a ZOH plant ẋ = A x + B u whose held input is delayed by
    ``frac`` of a period (0 ≤ frac < 1): x[k+1] = A_d x[k] + B_late u_now + B_early u_before."""
    ad, _ = _gamma(a, b, period_s)
    if frac <= 0.0:
        return ad, _gamma(a, b, period_s)[1], np.zeros_like(b)
    e_late, g_late = _gamma(a, b, (1.0 - frac) * period_s)
    _, g_early = _gamma(a, b, frac * period_s)
    return ad, g_late, e_late @ g_early


@dataclass(frozen=True)
class InnerLoopModel:
    """The inner loop of a designed controller, as linear maps (see the module doc).

    Attributes:
        k1: gain on ξ, (2, 2). k2: gain on the measured motor state, (2, 4) (with latency:
            the predictor's K2').
        g_sent: the predictor's gains on the commands already sent, d × (2, 2).
        c0: the design model's output matrix C₀, (2, 4).
        ratio: the design model's gear ratios (right, left).
        period_s: control period T [s].
        latency_periods: the latency d the controller compensates.
    """

    k1: np.ndarray
    k2: np.ndarray
    g_sent: tuple[np.ndarray, ...]
    c0: np.ndarray
    ratio: tuple[float, float]
    period_s: float
    latency_periods: int

    @classmethod
    def of(cls, inner: InnerLoop, design_params: RobotParams) -> InnerLoopModel:
        """The model of ``inner``, designed on ``design_params``."""
        pred = inner.predictor
        k2 = inner.k2 if pred is None else pred[0]
        g_sent = () if pred is None else tuple(np.asarray(g, float) for g in pred[1])
        return cls(k1=np.asarray(inner.k1, float), k2=np.asarray(k2, float), g_sent=g_sent,
                   c0=state_matrices(design_params)[2],
                   ratio=(design_params.right.gear_ratio, design_params.left.gear_ratio),
                   period_s=inner.config.period_s, latency_periods=inner.latency_periods)

    def closed_loop(self, plant: RobotParams, *, gain: float = 1.0,
                    extra_delay_s: float = 0.0) -> np.ndarray:
        """The closed-loop matrix on ``plant``, the voltages scaled by ``gain`` and delayed
        by ``extra_delay_s`` [s] beyond the latency the controller compensates."""
        return self._closed(_PlantModel.of(plant), gain, extra_delay_s)

    def _closed(self, pm: _PlantModel, gain: float, extra_delay_s: float) -> np.ndarray:
        ts = self.period_s
        whole = math.floor(extra_delay_s / ts + 1e-12)
        frac = max(0.0, extra_delay_s / ts - whole)
        ad, b_late, b_early = pm.split(ts, frac)
        d = self.latency_periods
        q = d + whole
        depth = max(d, q + (1 if frac > 0.0 else 0))
        n = 6 + 2 * depth
        mm = np.diag([1.0, self.ratio[0] / pm.ratio[0], 1.0, self.ratio[1] / pm.ratio[1]])
        # u[k] = F s[k], s = [ξ, x, u[k-1], ..., u[k-depth]]
        f = np.zeros((2, n))
        f[:, :2] = -self.k1
        f[:, 2:6] = -self.k2 @ mm
        for j, g in enumerate(self.g_sent):        # the term of u[k-d+j]
            lag = d - j
            f[:, 6 + 2 * (lag - 1):6 + 2 * lag] -= g

        def command(lag: int) -> np.ndarray:
            """Row block giving u[k-lag] from s[k]."""
            if lag == 0:
                return f
            row = np.zeros((2, n))
            row[:, 6 + 2 * (lag - 1):6 + 2 * lag] = np.eye(2)
            return row

        out = np.zeros((n, n))
        out[:2, :2] = np.eye(2)
        out[:2, 2:6] = -ts * self.c0 @ mm
        out[2:6, 2:6] = ad
        out[2:6] += gain * b_late @ command(q)
        if frac > 0.0:
            out[2:6] += gain * b_early @ command(q + 1)
        if depth:
            out[6:8] = f                           # u[k] becomes u[(k+1)-1]
            for lag in range(2, depth + 1):
                out[6 + 2 * (lag - 1):6 + 2 * lag, 6 + 2 * (lag - 2):6 + 2 * (lag - 1)] = \
                    np.eye(2)
        return out

    def spectral_radius(self, plant: RobotParams, *, gain: float = 1.0,
                        extra_delay_s: float = 0.0) -> float:
        """Largest |eigenvalue| of :meth:`closed_loop` [-]."""
        return self._radius(_PlantModel.of(plant), gain, extra_delay_s)

    def _radius(self, pm: _PlantModel, gain: float, extra_delay_s: float) -> float:
        return float(np.abs(np.linalg.eigvals(self._closed(pm, gain, extra_delay_s))).max())


class _PlantModel:
    """A plant's A, B (eq. 4), gear ratios and its ZOH splits, cached per delay fraction."""

    def __init__(self, a: np.ndarray, b: np.ndarray, ratio: tuple[float, float]) -> None:
        self.a, self.b, self.ratio = a, b, ratio
        self._splits: dict[tuple[float, float], tuple[np.ndarray, ...]] = {}

    @classmethod
    def of(cls, plant: RobotParams) -> _PlantModel:
        a, b, _ = state_matrices(plant)
        return cls(a, b, (plant.right.gear_ratio, plant.left.gear_ratio))

    def split(self, period_s: float, frac: float) -> tuple[np.ndarray, ...]:
        key = (period_s, frac)
        if key not in self._splits:
            self._splits[key] = input_split(self.a, self.b, period_s, frac)
        return self._splits[key]


def _first_unstable(stable: Callable[[float], bool], grid: list[float]) -> float | None:
    """The boundary between the last stable and the first unstable point of ``grid`` (the
    first point is stable), refined by bisection; ``None`` if all are stable."""
    prev = grid[0]
    for v in grid[1:]:
        if not stable(v):
            lo, hi = prev, v
            for _ in range(_BISECT):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if stable(mid) else (lo, mid)
            return 0.5 * (lo + hi)
        prev = v
    return None


def inner_loop_margins(model: InnerLoopModel, plant: RobotParams) -> dict[str, float | None]:
    """Spectral radius, gain margins and delay margin of the inner loop on ``plant`` (module
    doc); the margins are ``None``/0.0 where the loop is unstable to begin with."""
    pm = _PlantModel.of(plant)
    rho = model._radius(pm, 1.0, 0.0)
    out: dict[str, float | None] = {"spectral_radius": rho, "gain_margin_up": None,
                                    "gain_margin_down": None, "delay_margin_s": None}
    if not rho < 1.0:
        out.update(gain_margin_up=1.0, gain_margin_down=1.0, delay_margin_s=0.0)
        return out

    def stable_gain(g: float) -> bool:
        return model._radius(pm, g, 0.0) < 1.0

    steps = math.ceil(math.log(GAIN_LIMIT) / math.log(_GRID_GAIN))
    up = [_GRID_GAIN ** i for i in range(steps + 1)]
    out["gain_margin_up"] = _first_unstable(stable_gain, up)
    down = _first_unstable(stable_gain, [1.0 / g for g in up])
    out["gain_margin_down"] = 0.0 if down is None else down
    ts = model.period_s
    grid = [i * ts / _GRID_DELAY for i in range(DELAY_LIMIT_PERIODS * _GRID_DELAY + 1)]
    out["delay_margin_s"] = _first_unstable(
        lambda tau: model._radius(pm, 1.0, tau) < 1.0, grid)
    return out
