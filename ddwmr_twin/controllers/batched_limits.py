"""The drive limits of :mod:`ddwmr_twin.controllers.limits` for many robots at once (NumPy).

:class:`BatchedDriveLimits` evaluates :meth:`DriveLimits.bound` elementwise, operation for
operation as the scalar code (same constants, same order of the arithmetic, the same
comparisons, so NaN takes the same branch), so that each robot gets the scalar result bit for
bit. The quick feasibility test runs for all robots; the scaling only for those that fail it.
"""

from __future__ import annotations

import numpy as np

from ddwmr_twin.controllers.limits import DriveLimits

__all__ = ["BatchedDriveLimits"]


def _tighten(lam: np.ndarray, slope: np.ndarray, room: np.ndarray) -> np.ndarray:
    """:func:`ddwmr_twin.controllers.limits._tighten` elementwise (call under
    ``np.errstate(divide="ignore", invalid="ignore")``: room / slope is taken everywhere and
    kept only where slope > 0)."""
    q = room / slope
    return np.where(slope <= 0.0, lam, np.where(room <= 0.0, 0.0, np.where(q < lam, q, lam)))


class BatchedDriveLimits:
    """The bounds of one :class:`DriveLimits` (its constants), for arrays of requests."""

    def __init__(self, limits: DriveLimits) -> None:
        self._l = limits

    def bound(self, a: np.ndarray, alpha: np.ndarray, nu: np.ndarray, omega: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`DriveLimits.bound` for every robot: (a [m/s²], α [rad/s²]) within the
        bounds at commanded speeds ``nu`` [m/s] and yaw rates ``omega`` [rad/s]."""
        ok = self._feasible(a, alpha, nu, omega)
        if ok.all():
            return a, alpha
        idx = np.flatnonzero(~ok)
        ai, ali, nui, omi = a[idx], alpha[idx], nu[idx], omega[idx]
        zero = np.zeros(idx.size)
        with np.errstate(divide="ignore", invalid="ignore"):
            a_new = self.scale(ai, zero, nui, omi) * ai
            al_new = self.scale(zero, ali, nui, omi, a0=a_new) * ali
        a_out, al_out = a.copy(), alpha.copy()
        a_out[idx] = a_new
        al_out[idx] = al_new
        return a_out, al_out

    def _feasible(self, a: np.ndarray, alpha: np.ndarray, nu: np.ndarray,
                  omega: np.ndarray) -> np.ndarray:
        lim = self._l
        inside = ((lim._a_lo < a) & (a < lim._a_hi) & (-lim._al_max < alpha)
                  & (alpha < lim._al_max))
        hm, hj = 0.5 * lim._m, 0.5 * lim._j_w
        room = lim._n1 * a - 0.5 * np.abs(lim._m * nu * omega)
        wo = lim._w * omega
        umax = lim._u_max
        (_, ga, gal_r, gv_r), (_, ga_l, gal_l, gv_l) = lim._sides
        n0r, n0l = lim._n0
        fr = hm * a + hj * alpha
        fl = hm * a - hj * alpha
        ur = gv_r * (nu + wo) + ga * a + gal_r * alpha
        ul = gv_l * (nu - wo) + ga_l * a + gal_l * alpha
        return (inside & (np.abs(fr) < n0r + room) & (np.abs(fl) < n0l + room)
                & (-umax < ur) & (ur < umax) & (-umax < ul) & (ul < umax))

    def scale(self, a: np.ndarray, alpha: np.ndarray, nu: np.ndarray, omega: np.ndarray, *,
              a0: np.ndarray | float = 0.0, alpha0: np.ndarray | float = 0.0) -> np.ndarray:
        """:meth:`DriveLimits.scale` for every robot (under ``np.errstate`` as
        :meth:`bound` calls it)."""
        lim = self._l
        lam = np.ones(np.shape(a))
        lam = _tighten(lam, a, lim._a_hi - a0)
        lam = _tighten(lam, -a, a0 - lim._a_lo)
        lam = _tighten(lam, alpha, lim._al_max - alpha0)
        lam = _tighten(lam, -alpha, lim._al_max + alpha0)
        lat = 0.5 * np.abs(lim._m * nu * omega)
        hm, hj, n1 = 0.5 * lim._m, 0.5 * lim._j_w, lim._n1
        for k, (sigma, ga, gal, gv) in enumerate(lim._sides):
            f = hm * a + sigma * hj * alpha
            f0 = hm * a0 + sigma * hj * alpha0
            room = lim._n0[k] + n1 * a0 - lat
            lam = _tighten(lam, f - n1 * a, room - f0)
            lam = _tighten(lam, -f - n1 * a, room + f0)
            u0 = gv * (nu + sigma * lim._w * omega) + ga * a0 + gal * alpha0
            du = ga * a + gal * alpha
            lam = _tighten(lam, du, lim._u_max - u0)
            lam = _tighten(lam, -du, lim._u_max + u0)
        return np.where(lam > 0.0, lam, 0.0)
