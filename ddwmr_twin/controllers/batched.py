"""The paper's cascaded controller evaluated for many robots at once (NumPy), for studies.

A Monte Carlo study runs one controller design against N plant samples, so every sample's
controller has the same gains and only its state differs (ν, the model speed and the holding
flag of the outer loop, ξ of the inner loop). :class:`BatchedCascaded` takes the gains of one
designed :class:`~ddwmr_twin.controllers.cascaded.CascadedController` and evaluates its
``update`` for arrays of readings, operation for operation in the same order, so that each
robot gets the very voltages (bit for bit) the scalar controller would give it:

- every branch of the scalar law is a ``np.where`` over the same expressions (each branch is
  computed for all robots, the chosen one kept), comparisons written as in the scalar code so
  that NaN takes the same branch;
- the transcendental functions (cos, sin, remainder, ``**``) are Python's own applied per
  element (:func:`math_map`, :mod:`ddwmr_twin.model.elementwise`; NumPy's SIMD versions may differ
  in the last bit);
- what depends only on time (the reference, its heading) is evaluated once per tick.

The drive limits (:class:`~ddwmr_twin.controllers.limits.DriveLimits`) are vectorised in
:mod:`ddwmr_twin.controllers.batched_limits`. Only the latency-free controller is batched
(a sensor chain's latency runs sample by sample). ``tests/test_batched.py`` checks the
equality against the scalar controller.
"""

from __future__ import annotations

import math

import numpy as np

from ddwmr_twin.controllers.batched_limits import BatchedDriveLimits
from ddwmr_twin.controllers.cascaded import CascadedController
from ddwmr_twin.controllers.limits import DriveLimits
from ddwmr_twin.model.elementwise import math_map

__all__ = ["BatchedCascaded", "supports"]

_TWO_PI = 2.0 * math.pi


def _distance2(dx: float, dy: float) -> float:
    return dx ** 2 + dy ** 2


def supports(controller: object) -> bool:
    """Whether :class:`BatchedCascaded` reproduces ``controller`` exactly: the paper's
    controller (this very class, not a subclass) with drive limits and no latency."""
    return (type(controller) is CascadedController
            and type(controller.limits) is DriveLimits
            and controller.outer._limits is controller.limits
            and controller.inner.latency_periods == 0)


class BatchedCascaded:
    """``n`` copies of ``controller`` (its gains and settings), each with its own state.

    Args:
        controller: a designed scalar controller :func:`supports` accepts (its state is
            neither used nor changed).
        n: number of robots.

    Attributes:
        nu_ref, omega_ref: inner-loop references of the last update, shape (n,)
            [m/s, rad/s].
    """

    def __init__(self, controller: CascadedController, n: int) -> None:
        if not supports(controller):
            raise ValueError("BatchedCascaded reproduces only the paper's CascadedController "
                             "with drive limits and no latency")
        o, i = controller.outer, controller.inner
        self._ref = o.reference
        self._kx1, self._kx2, self._ky1, self._ky2 = o._kx1, o._kx2, o._ky1, o._ky2
        self._ts = o._ts
        self._mode = o._mode
        self._alpha = o._alpha
        self._stop2, self._leave2, self._rest2 = o._stop2, o._leave2, o._rest2
        self._goal2, self._goal_leave2 = o._goal2, o._goal_leave2
        self._align_period = o._align_period
        self._k_align = o._k_align
        self._wmax = o._wmax
        self._nmin, self._reverse = o._nmin, o._reverse
        self._vmax, self._vmin = o._vmax, o._vmin
        self._limits = BatchedDriveLimits(controller.limits)
        self._ratio = i._ratio
        self._cm = i._cm
        self._k1, self._k2, self._k1i = i._k1, i._k2, i._k1i
        self._umax = i._umax
        self._its = i._ts
        self.n = int(n)
        self.reset()

    def reset(self) -> None:
        """All robots at rest: ν = 0, ω = 0, nothing held, integrators zero."""
        n = self.n
        self._nu = np.zeros(n)
        self._nu_model = np.zeros(n)
        self._omega = np.zeros(n)
        self._holding = np.zeros(n, dtype=bool)
        self._approaching = np.zeros(n, dtype=bool)
        self._heading: float | None = None
        self._xi0 = np.zeros(n)
        self._xi1 = np.zeros(n)
        self.nu_ref = np.zeros(n)
        self.omega_ref = np.zeros(n)

    def select(self, keep: np.ndarray) -> None:
        """Keep only the robots ``keep`` (indices or a boolean mask), in that order."""
        for name in ("_nu", "_nu_model", "_omega", "_holding", "_approaching", "_xi0", "_xi1",
                     "nu_ref", "omega_ref"):
            setattr(self, name, getattr(self, name)[keep])
        self.n = int(self._nu.size)

    def _outer(self, t: float, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
               c: np.ndarray, s: np.ndarray, nu_measured: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`OuterLoop.update` for every robot."""
        rx, ry, rdx, rdy, rddx, rddy = self._ref.sample(t)
        nu = self._nu
        if self._mode == "model":
            vfb = self._nu_model
            self._nu_model = self._nu_model + (nu - self._nu_model) * self._alpha
        elif self._mode == "measured":
            vfb = nu_measured
        else:
            vfb = nu
        ux = self._kx1 * (rx - x) + self._kx2 * (rdx - vfb * c) + rddx
        uy = self._ky1 * (ry - y) + self._ky2 * (rdy - vfb * s) + rddy
        a_along = c * ux + s * uy
        a_normal = -s * ux + c * uy
        ts = self._ts
        moving = rdx * rdx + rdy * rdy >= self._rest2
        if moving:
            self._heading = math.atan2(rdy, rdx)
        d2 = math_map(_distance2, rx - x, ry - y)     # the scalar (rx - x) ** 2 + ...
        if moving:
            holding = np.zeros(nu.shape, dtype=bool)
            approaching = holding
        else:
            holding = d2 < np.where(self._holding, self._leave2, self._stop2)
            if self._heading is None:
                approaching = np.zeros(nu.shape, dtype=bool)
            else:
                approaching = ~holding & (d2 < np.where(self._approaching, self._goal_leave2,
                                                        self._goal2))
        self._holding = holding
        self._approaching = approaching
        wmax = self._wmax
        # the three branches of the scalar law, each for every robot
        nmin = self._nmin
        den = np.where(np.abs(nu) >= nmin, nu, np.where(nu >= 0.0, nmin, -nmin))
        w_des = a_normal / den
        a_des = a_along
        if not self._reverse:
            behind = (nu <= 0.0) & (a_along < 0.0)
            if behind.any():
                if moving:
                    wait = (c * rdx + s * rdy > 0.0) & ((x - rx) * rdx + (y - ry) * rdy > 0.0)
                else:
                    wait = np.zeros(nu.shape, dtype=bool)
                turn = np.where(wait, 0.0, np.where(a_normal >= 0.0, wmax, -wmax))
                w_des = np.where(behind, turn, w_des)
                a_des = np.where(behind, -nu / ts, a_des)
        if holding.any() or approaching.any():
            if self._heading is None:
                err = np.zeros(nu.shape)
            else:
                heading, period = self._heading, self._align_period
                err = math_map(lambda th: math.remainder(heading - th, period), theta)
            if approaching.any():
                # straight along the heading to the goal; past it without reversing: stop
                if self._reverse:
                    a_goal = a_along
                else:
                    a_goal = np.where(c * (rx - x) + s * (ry - y) > 0.0, a_along, -nu / ts)
                w_des = np.where(approaching, self._k_align * err, w_des)
                a_des = np.where(approaching, a_goal, a_des)
            w_des = np.where(holding, self._k_align * err, w_des)
            a_des = np.where(holding, -nu / ts, a_des)
        w_des = np.where(w_des > wmax, wmax, np.where(w_des < -wmax, -wmax, w_des))
        omega = self._omega
        al_des = (w_des - omega) / ts
        a, al = self._limits.bound(a_des, al_des, nu, omega)
        omega = omega + al * ts
        self._omega = omega
        nxt = nu + a * ts
        vmax, vmin = self._vmax, self._vmin
        self._nu = np.where(nxt > vmax, vmax, np.where(nxt < vmin, vmin, nxt))
        return nu, omega

    def update(self, t: float, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
               wheel_speed_right: np.ndarray, wheel_speed_left: np.ndarray,
               current_right: np.ndarray, current_left: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """One sample for every robot: voltages (u_R, u_L) [V], each shape (n,).

        The arguments are the fields of :class:`~ddwmr_twin.plants.base.Reading`, shape (n,)
        each (SI units), the time ``t`` [s] common to all.
        """
        c_nr, c_nl, c_wr, c_wl = self._cm
        r0, r1 = self._ratio
        nu_meas = c_nr * wheel_speed_right * r0 + c_nl * wheel_speed_left * r1
        c = math_map(math.cos, theta)
        s = math_map(math.sin, theta)
        nu_ref, omega_ref = self._outer(t, x, y, theta, c, s, nu_meas)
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
        cr = np.where(u_r < -lim, -lim, np.where(u_r > lim, lim, u_r))
        cl = np.where(u_l < -lim, -lim, np.where(u_l > lim, lim, u_l))
        (b11, b12), (b21, b22) = self._k1i
        vr, vl = -(cr + ux2), -(cl + uy2)
        self._xi0 = np.where(inside, xi0_in, b11 * vr + b12 * vl)
        self._xi1 = np.where(inside, xi1_in, b21 * vr + b22 * vl)
        return np.where(inside, u_r, cr), np.where(inside, u_l, cl)
