"""The cascaded controller evaluated for many robots at once (NumPy), for batched studies.

A Monte Carlo study runs one nominal controller design against N plant samples, so every
sample's controller has the same gains and only its states differ (ν and the model speed of
the outer loop, ∫e of the inner loop). :class:`BatchedController` takes the gains of one
:class:`~ddwmr_twin.controllers.cascaded.CascadedController` and evaluates its ``update`` for
arrays of readings, operation for operation in the same order, so that each sample gets the
very voltages (bit for bit) the scalar controller would give it: every branch of the scalar
law is a ``np.where`` over the same expressions, and the transcendental functions (cos, sin)
are Python's ``math`` ones applied per element (NumPy's SIMD versions may differ in the last
bit). ``tests/test_batched.py`` checks the equality against the scalar controller.
"""

from __future__ import annotations

import math

import numpy as np

from ddwmr_twin.controllers.cascaded import CascadedController

__all__ = ["BatchedController", "math_map"]


def math_map(func, x: np.ndarray) -> np.ndarray:
    """``func`` (a ``math`` function of one argument) applied to every element of ``x``."""
    return np.fromiter(map(func, x.tolist()), dtype=float, count=x.size).reshape(x.shape)


class BatchedController:
    """``n`` copies of ``controller`` (its gains and settings), each with its own state.

    Args:
        controller: the designed scalar controller (its state is not used or changed).
        n: number of robots.

    Attributes:
        nu_ref, omega_ref: inner-loop references of the last update, shape (n,) [m/s, rad/s].
    """

    def __init__(self, controller: CascadedController, n: int) -> None:
        o, i = controller.outer, controller.inner
        self._ref = o.reference
        self._kx1, self._kx2, self._ky1, self._ky2 = o._kx1, o._kx2, o._ky1, o._ky2
        self._ts = o._ts
        self._mode = o._mode
        self._alpha = o._alpha
        self._stop2 = o._stop2
        self._wmax, self._amax = o._wmax, o._amax
        self._nmin, self._reverse = o._nmin, o._reverse
        self._vmax, self._vmin = o._vmax, o._vmin
        self._ratio = i._ratio
        self._cm = i._cm
        self._k1, self._k2, self._k1i = i._k1, i._k2, i._k1i
        self._umax = i._umax
        self._its = i._ts
        self.n = int(n)
        self.reset()

    def reset(self) -> None:
        """All robots at rest: ν = 0, integrators zero."""
        n = self.n
        self._nu = np.zeros(n)
        self._nu_model = np.zeros(n)
        self._xi0 = np.zeros(n)
        self._xi1 = np.zeros(n)
        self.nu_ref = np.zeros(n)
        self.omega_ref = np.zeros(n)

    def select(self, keep: np.ndarray) -> None:
        """Keep only the robots ``keep`` (indices or a mask), in that order."""
        for name in ("_nu", "_nu_model", "_xi0", "_xi1", "nu_ref", "omega_ref"):
            setattr(self, name, getattr(self, name)[keep])
        self.n = int(self._nu.size)

    def _outer(self, t: float, x: np.ndarray, y: np.ndarray, cth: np.ndarray,
               sth: np.ndarray, nu_measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rx, ry, rdx, rdy, rddx, rddy = self._ref.sample(t)
        nu = self._nu
        if self._mode == "model":
            vfb = self._nu_model
            self._nu_model = self._nu_model + (nu - self._nu_model) * self._alpha
        elif self._mode == "measured":
            vfb = nu_measured
        else:
            vfb = nu
        c, s = cth, sth
        ux = self._kx1 * (rx - x) + self._kx2 * (rdx - vfb * c) + rddx
        uy = self._ky1 * (ry - y) + self._ky2 * (rdy - vfb * s) + rddy
        a_along = c * ux + s * uy
        a_normal = -s * ux + c * uy
        wmax, amax = self._wmax, self._amax
        # np.clip(x, lo, hi) is the scalar law's `hi if x > hi else (lo if x < lo else x)`,
        # NaN included
        nmin = self._nmin
        den = np.where(np.abs(nu) >= nmin, nu, np.where(nu >= 0.0, nmin, -nmin))
        omega = np.clip(a_normal / den, -wmax, wmax)
        if not self._reverse:      # acceleration behind a robot at rest: turn on the spot
            turn = (nu <= 0.0) & (a_along < 0.0)
            if turn.any():
                omega = np.where(turn, np.where(a_normal >= 0.0, wmax, -wmax), omega)
        nu_dot = np.clip(a_along, -amax, amax)
        nu_new = np.clip(nu + nu_dot * self._ts, self._vmin, self._vmax)
        # the robots whose reference is at rest and reached come to rest, without turning
        if rdx * rdx + rdy * rdy < 1e-6:
            stop = (rx - x) ** 2 + (ry - y) ** 2 < self._stop2
            if stop.any():
                step = amax * self._ts
                nu_stop = np.where(nu > step, nu - step, np.where(nu < -step, nu + step, 0.0))
                self._nu = np.where(stop, nu_stop, nu_new)
                return nu, np.where(stop, 0.0, omega)
        self._nu = nu_new
        return nu, omega

    def update(self, t: float, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
               wheel_speed_right: np.ndarray, wheel_speed_left: np.ndarray,
               current_right: np.ndarray, current_left: np.ndarray, *,
               cos_theta: np.ndarray | None = None,
               sin_theta: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One sample for every robot: voltages (u_R, u_L) [V], each shape (n,).

        The arguments are the fields of :class:`~ddwmr_twin.plants.base.Reading`, shape (n,)
        each (SI); ``cos_theta``/``sin_theta`` may pass cos θ, sin θ already computed.
        """
        cth = math_map(math.cos, theta) if cos_theta is None else cos_theta
        sth = math_map(math.sin, theta) if sin_theta is None else sin_theta
        c_nr, c_nl, c_wr, c_wl = self._cm
        r0, r1 = self._ratio
        nu_meas = c_nr * wheel_speed_right * r0 + c_nl * wheel_speed_left * r1
        nu_ref, omega_ref = self._outer(t, x, y, cth, sth, nu_meas)
        self.nu_ref, self.omega_ref = nu_ref, omega_ref
        ir, il = current_right, current_left
        wr = wheel_speed_right * r0
        wl = wheel_speed_left * r1
        e_nu = nu_ref - (c_nr * wr + c_nl * wl)
        e_om = omega_ref - (c_wr * wr + c_wl * wl)
        (a11, a12), (a21, a22) = self._k1
        k2a, k2b = self._k2
        xi0, xi1 = self._xi0, self._xi1
        ux2 = k2a[0] * ir + k2a[1] * wr + k2a[2] * il + k2a[3] * wl
        uy2 = k2b[0] * ir + k2b[1] * wr + k2b[2] * il + k2b[3] * wl
        u_r = -(a11 * xi0 + a12 * xi1) - ux2
        u_l = -(a21 * xi0 + a22 * xi1) - uy2
        lim = self._umax
        inside = (-lim <= u_r) & (u_r <= lim) & (-lim <= u_l) & (u_l <= lim)
        ts = self._its
        xi0_in, xi1_in = xi0 + ts * e_nu, xi1 + ts * e_om
        if inside.all():
            self._xi0, self._xi1 = xi0_in, xi1_in
            return u_r, u_l
        # anti-windup where saturated: hold the integrator where it gives the clipped voltage
        cr, cl = np.clip(u_r, -lim, lim), np.clip(u_l, -lim, lim)
        (b11, b12), (b21, b22) = self._k1i
        vr, vl = -(cr + ux2), -(cl + uy2)
        self._xi0 = np.where(inside, xi0_in, b11 * vr + b12 * vl)
        self._xi1 = np.where(inside, xi1_in, b21 * vr + b22 * vl)
        return np.where(inside, u_r, cr), np.where(inside, u_l, cl)
