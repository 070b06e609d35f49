"""Dry (Coulomb) friction on the two motor shafts of a linear model, integrated exactly: the
stick-slip oracle of the analytic plant.

The model is ż = A z + B v + F e, linear in the state z and the held input v, with the
friction torques e = (e_R, e_L) on the motor shafts (the columns of F: the state's response to
1 N·m on each shaft). Per side, with ω_s the motor speed and τ_s ≥ 0 the friction level:

- **sliding** (ω_s ≠ 0): e_s = −τ_s · sgn ω_s;
- **stuck** (ω_s = 0 and staying there): e_s is whatever holds ω̇_s = 0, as long as
  |e_s| ≤ τ_s (stiction at the sliding level).

Within a *mode* (each side sliding forward, backward, or stuck) the dynamics are linear: the
stuck sides' torques are a linear function of the state and the input (ω̇_S = 0 solved for
e_S), the sliding ones constant, so the state over an interval is the matrix exponential of
the mode's augmented system — exact. A mode ends at an **event**: a sliding shaft's speed
reaches zero, or a stuck shaft's holding torque reaches τ_s (break-away). Events are located
to machine precision (Brent's method on the exact solution), and the mode that follows is the
unique solution of the instantaneous complementarity problem: for each shaft at rest, stuck if
the torque that holds it is within ±τ_s, otherwise sliding the way it accelerates (the
shafts' mutual response, the motor part of F, is a P-matrix, so the solution is unique).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import scipy.linalg
from scipy.optimize import brentq
from threadpoolctl import ThreadpoolController

__all__ = ["DryFriction", "MAX_EVENTS_PER_STEP", "one_blas_thread"]

MAX_EVENTS_PER_STEP = 64
"""Most mode changes within one integration step (a guard: a step of 2 ms sees one or two)."""

_Mode = tuple[int, int]           # per side: +1 / −1 sliding forward / backward, 0 stuck

_CONTROLLER: list[ThreadpoolController] = []


def one_blas_thread():
    """A context in which BLAS runs on one thread: the matrices here are about 12×12, and a
    multi-threaded BLAS makes their exponential ten times slower (measured: 0.9 ms against
    0.09 ms on this project's 2-core machine)."""
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")


class DryFriction:
    """Stick-slip integration of ż = A z + B v + F e (module docstring).

    Args:
        a: A, shape (n, n).
        b: B, shape (n, m) (v: the held input).
        f: F, shape (n, 2): the response to 1 N·m on the (right, left) motor shafts.
        omega_rows: the rows of z holding the (right, left) motor speeds.
        tau_nm: the friction levels (τ_R, τ_L) [N·m], each ≥ 0.
    """

    def __init__(self, a: np.ndarray, b: np.ndarray, f: np.ndarray,
                 omega_rows: tuple[int, int], tau_nm: tuple[float, float]) -> None:
        self.a, self.b, self.f = np.asarray(a, float), np.asarray(b, float), np.asarray(f, float)
        self.rows = tuple(int(r) for r in omega_rows)
        self.tau = np.array([float(t) for t in tau_nm])
        self.n, self.m = self.b.shape
        self._cache: dict[tuple[_Mode, float], tuple[np.ndarray, np.ndarray]] = {}
        self._laws: dict[_Mode, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    # ------------------------------------------------------------------ a mode's dynamics

    def _law(self, mode: _Mode) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A_m, B_m, g_m) of ``mode``: ż = A_m z + B_m v + g_m, and, per stuck side, the
        torque that holds it is K z + L v + c (rows of the stuck sides): returned via
        :meth:`holding`."""
        law = self._laws.get(mode)
        if law is not None:
            return law
        a, b, f = self.a, self.b, self.f
        slide = np.array([float(-self.tau[k] * mode[k]) if mode[k] else 0.0 for k in range(2)])
        g = f @ slide
        stuck = [k for k in range(2) if mode[k] == 0]
        if stuck:
            rows = [self.rows[k] for k in stuck]
            fss = f[np.ix_(rows, stuck)]
            proj = f[:, stuck] @ np.linalg.inv(fss)          # F_S F_SS⁻¹
            a_m = a - proj @ a[rows]
            b_m = b - proj @ b[rows]
            g_m = g - proj @ g[rows]
            a_m[rows] = 0.0                                   # ω̇_S = 0 exactly
            b_m[rows] = 0.0
            g_m[rows] = 0.0
        else:
            a_m, b_m, g_m = a.copy(), b.copy(), g
        law = (a_m, b_m, g_m)
        self._laws[mode] = law
        return law

    def holding(self, mode: _Mode, z: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The friction torques of ``mode`` at (z, v), shape (2,): the sliding sides' −τσ and
        the torque that holds each stuck side still."""
        e = np.array([float(-self.tau[k] * mode[k]) for k in range(2)])
        stuck = [k for k in range(2) if mode[k] == 0]
        if stuck:
            rows = [self.rows[k] for k in stuck]
            slide = [k for k in range(2) if mode[k] != 0]
            rhs = self.a[rows] @ z + self.b[rows] @ v
            if slide:
                rhs = rhs + self.f[np.ix_(rows, slide)] @ e[slide]
            e[stuck] = -np.linalg.solve(self.f[np.ix_(rows, stuck)], rhs)
        return e

    def _propagator(self, mode: _Mode, dt: float, *,
                    cache: bool) -> tuple[np.ndarray, np.ndarray]:
        """(Φ, Γ): z(dt) = Φ z(0) + Γ [v; 1] under ``mode``."""
        key = (mode, dt)
        hit = self._cache.get(key) if cache else None
        if hit is not None:
            return hit
        a_m, b_m, g_m = self._law(mode)
        n, m = self.n, self.m
        big = np.zeros((n + m + 1, n + m + 1))
        big[:n, :n] = a_m
        big[:n, n:n + m] = b_m
        big[:n, n + m] = g_m
        e = scipy.linalg.expm(big * dt)
        out = (e[:n, :n].copy(), e[:n, n:].copy())
        if cache:
            self._cache[key] = out
        return out

    def propagate(self, mode: _Mode, z: np.ndarray, v: np.ndarray, dt: float, *,
                  cache: bool = False) -> np.ndarray:
        """The state after ``dt`` [s] under ``mode`` (the stuck speeds kept at exactly 0)."""
        phi, gam = self._propagator(mode, dt, cache=cache)
        out = phi @ z + gam @ np.append(v, 1.0)
        for k in range(2):
            if mode[k] == 0:
                out[self.rows[k]] = 0.0
        return out

    # ------------------------------------------------------------------ modes and events

    def mode_at(self, z: np.ndarray, v: np.ndarray,
                forced: dict[int, int] | None = None) -> _Mode:
        """The mode at (z, v): a turning shaft slides its way, a ``forced`` side as given; a
        shaft at rest is stuck if the torque that holds it is within ±τ, else it slides the
        way it accelerates (the instantaneous complementarity problem, module docstring)."""
        forced = forced or {}
        fixed: list[int | None] = []
        for k, r in enumerate(self.rows):
            if k in forced:
                fixed.append(forced[k])
            else:
                fixed.append(int(math.copysign(1.0, z[r])) if z[r] != 0.0 else None)
        choices = [(s,) if s is not None else (0, 1, -1) for s in fixed]
        for cand in itertools.product(*choices):
            mode: _Mode = (cand[0], cand[1])
            if self._consistent(mode, fixed, z, v):
                return mode
        # numerically on the edge of two modes: hold what is at rest (the next step decides)
        return (fixed[0] or 0, fixed[1] or 0)

    def _consistent(self, mode: _Mode, fixed: list[int | None], z: np.ndarray,
                    v: np.ndarray) -> bool:
        e = self.holding(mode, z, v)
        acc = None
        for k in range(2):
            if fixed[k] is not None:
                continue
            if mode[k] == 0:
                if abs(e[k]) > self.tau[k] * (1.0 + 1e-12):
                    return False
            else:
                if acc is None:
                    acc = self.a @ z + self.b @ v + self.f @ e
                if not acc[self.rows[k]] * mode[k] > 0.0:
                    return False
        return True

    def _event_time(self, mode: _Mode, k: int, z: np.ndarray, v: np.ndarray,
                    dt: float) -> float:
        """When, within (0, dt], side k's event happens, knowing it does by dt: its speed
        through zero (sliding), or its holding torque through ±τ (stuck); 0: at once."""
        row, tau = self.rows[k], self.tau[k]
        if mode[k] != 0:
            sign = mode[k]

            def fn(t: float) -> float:
                return -sign * self.propagate(mode, z, v, t)[row]
        else:
            def fn(t: float) -> float:
                zt = self.propagate(mode, z, v, t)
                return abs(self.holding(mode, zt, v)[k]) - tau
        lo = 0.0
        if fn(0.0) >= 0.0:
            lo = dt * 1e-9                   # from rest: did it leave the way it should?
            if fn(lo) >= 0.0:
                return 0.0
        return brentq(fn, lo, dt, xtol=1e-15, rtol=1e-15)

    def _first_event(self, mode: _Mode, z: np.ndarray, v: np.ndarray, z_end: np.ndarray,
                     dt: float) -> tuple[float, int] | None:
        """The first event within [0, dt] of ``mode`` from z, (time, side), or ``None``."""
        first: tuple[float, int] | None = None
        for k in range(2):
            if mode[k] != 0:
                hit = z_end[self.rows[k]] * mode[k] < 0.0
            else:
                hit = abs(self.holding(mode, z_end, v)[k]) > self.tau[k] * (1.0 + 1e-12)
            if hit:
                t_ev = self._event_time(mode, k, z, v, dt)
                if first is None or t_ev < first[0]:
                    first = (t_ev, k)
        return first

    def valid(self, mode: _Mode | None, z: np.ndarray) -> bool:
        """Whether ``mode`` fits the state: a stuck shaft at rest, a sliding one turning its
        way (or just leaving rest)."""
        if mode is None:
            return False
        for k, r in enumerate(self.rows):
            if (mode[k] == 0 and z[r] != 0.0) or (mode[k] != 0 and z[r] * mode[k] < 0.0):
                return False
        return True

    def advance(self, z: np.ndarray, v: np.ndarray, dt: float, mode: _Mode | None
                ) -> tuple[np.ndarray, _Mode, list[tuple[np.ndarray, float, _Mode]]]:
        """Integrate ``dt`` [s] from z under the held input v, starting in ``mode`` (``None``
        or one that does not fit the state: found from the state).

        Returns:
            the final state, the final mode, and the pieces [(start state, duration, mode)]
            in which the dynamics were smooth (for quadratures over the step).
        """
        if not self.valid(mode, z):
            mode = self.mode_at(z, v)
        assert mode is not None
        pieces: list[tuple[np.ndarray, float, _Mode]] = []
        t = 0.0
        for _ in range(MAX_EVENTS_PER_STEP):
            rest = dt - t
            z_end = self.propagate(mode, z, v, rest, cache=t == 0.0)
            ev = self._first_event(mode, z, v, z_end, rest)
            if ev is None:
                pieces.append((z, rest, mode))
                return z_end, mode, pieces
            t_ev, k = ev
            if t_ev > 0.0:
                pieces.append((z, t_ev, mode))
                z = self.propagate(mode, z, v, t_ev)
            else:
                z = z.copy()
            t += t_ev
            # the other side keeps sliding if it slides (it may just have left rest)
            forced = {j: mode[j] for j in range(2) if j != k and mode[j] != 0}
            if mode[k] != 0:                  # came to rest: stuck, or on the other way
                z[self.rows[k]] = 0.0
            else:                             # broke away, against its holding torque
                e = self.holding(mode, z, v)[k]
                forced[k] = -int(math.copysign(1.0, e))
            mode = self.mode_at(z, v, forced=forced)
            if rest - t_ev <= 0.0:
                return z, mode, pieces
        raise RuntimeError(f"more than {MAX_EVENTS_PER_STEP} stick-slip events in one step of "
                           f"{dt:g} s")
