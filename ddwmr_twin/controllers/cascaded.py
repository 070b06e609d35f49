"""The paper's cascaded tracking controller (§3), sampled at a fixed rate.

- **Outer loop** (§3.1): feedback linearisation of the flat outputs X, Y with the dynamic
  extension ν (a controller state integrated from ν̇), reference feed-forward Ẍ_ref, Ÿ_ref
  and gains K_FL of eq. (15) by pole placement, per axis, on the double integrators of eq. (9).
- **Inner loop** (§3.2): state feedback with integral action on the augmented system of
  eq. (21), gains [K1 K2] by pole placement (or LQR) on the *nominal* linear model, tracking
  [ν_ref, ω_ref]; u = -K1 ∫e dt - K2 x (eq. 23), with voltage saturation and anti-windup.

**Start from rest (F singular at ν = 0).** F⁻¹ of eq. (8) divides the normal component of the
commanded acceleration by ν. The controller (i) divides by max(ν, ν_min) instead of ν,
(ii) bounds the commanded yaw rate to ±ω_max (a rate the motors can follow), (iii) keeps ν ≥ 0
unless reversing is allowed and, when the commanded acceleration points behind a robot at
rest, turns it on the spot toward it, and (iv) bounds ν̇ and ν to the robot's acceleration and
speed limits. Near rest this makes the robot turn toward the commanded acceleration while it
starts to roll, instead of the spin a bare clamp on ν gives; once |ν| ≥ ν_min and |ω| < ω_max
the law is exactly eq. (8) and (16). See docs/controller.md.

The controller never sees the plant: it reads a :class:`~ddwmr_twin.plants.base.Reading`.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np

from ddwmr_twin.controllers.config import ControllerConfig
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.model.references import Reference
from ddwmr_twin.plants.base import Reading

__all__ = ["ControllerConfig", "OuterLoop", "InnerLoop", "CascadedController"]

def _place(a: np.ndarray, b: np.ndarray, poles: tuple[float, ...]) -> np.ndarray:
    """Pole placement with python-control: ``acker`` for one input, else ``place`` (its
    occasional 'Convergence was not reached' warning is replaced by a check of the closed-loop
    eigenvalues: the poles are then placed exactly all the same)."""
    try:
        if b.shape[1] == 1:    # single input: Ackermann's formula also takes repeated poles
            k = np.asarray(control.acker(a, b, list(poles)), dtype=float).reshape(1, -1)
        else:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*Convergence was not reached.*")
                k = np.asarray(control.place(a, b, list(poles)), dtype=float)
    except ValueError as exc:   # e.g. a pole repeated more often than there are inputs
        raise ParameterError(f"pole placement failed for {list(poles)}: "
                             f"{' '.join(str(exc).split())}") from None
    got = np.sort_complex(np.linalg.eigvals(a - b @ k))
    want = np.sort_complex(np.asarray(poles, dtype=complex))
    if not np.allclose(got, want, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(want).max())):
        raise ParameterError(f"pole placement failed: asked {want.real.tolist()}, "
                             f"got {np.round(got, 6).tolist()}")
    return k


class OuterLoop:
    """Feedback linearisation on X, Y (eq. 8, 14–16) with the dynamic extension ν.

    Attributes:
        k_fl: gain matrix K_FL of eq. (15), shape (2, 4), on z = [X, Ẋ, Y, Ẏ].
    """

    A_FL = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
    B_FL = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])

    def __init__(self, config: ControllerConfig, reference: Reference, *,
                 inner_pole_rad_s: float | None = None) -> None:
        """``inner_pole_rad_s``: dominant (slowest) closed-loop pole of the inner loop, for
        ``velocity_feedback = "model"`` (default: the slowest of ``config.inner_poles``)."""
        self.config = config
        self.reference = reference
        poles = config.outer_poles
        px, py = (poles, poles) if len(poles) == 2 else (poles[:2], poles[2:])
        a2 = np.array([[0.0, 1.0], [0.0, 0.0]])
        b2 = np.array([[0.0], [1.0]])
        kx = _place(a2, b2, px).ravel()
        ky = _place(a2, b2, py).ravel()
        self.k_fl = np.array([[kx[0], kx[1], 0.0, 0.0], [0.0, 0.0, ky[0], ky[1]]])
        self._kx1, self._kx2, self._ky1, self._ky2 = (float(kx[0]), float(kx[1]),
                                                      float(ky[0]), float(ky[1]))
        self._ts = config.period_s
        self._mode = config.velocity_feedback
        self._nu_model = 0.0
        pole = max(config.inner_poles) if inner_pole_rad_s is None else inner_pole_rad_s
        self._alpha = 1.0 - math.exp(-abs(pole) * config.period_s)
        self._stop2 = config.stop_radius_m**2
        self._wmax, self._amax = config.omega_max_rad_s, config.accel_max_m_s2
        self._nmin, self._reverse = config.nu_min_m_s, config.allow_reverse
        self._vmax = config.speed_max_m_s
        self._vmin = -config.speed_max_m_s if config.allow_reverse else 0.0
        self.nu = 0.0

    def reset(self, nu_m_s: float = 0.0) -> None:
        """Set the dynamic-extension state ν [m/s]."""
        self.nu = float(nu_m_s)
        self._nu_model = float(nu_m_s)

    def update(self, t: float, x: float, y: float, theta: float,
               nu_measured: float) -> tuple[float, float]:
        """One sample: returns (ν_ref [m/s], ω_ref [rad/s]) and integrates ν.

        Args:
            t: time [s]. x, y: measured position [m]. theta: measured heading [rad].
            nu_measured: forward speed from the wheel speeds [m/s].
        """
        rx, ry, rdx, rdy, rddx, rddy = self.reference.sample(t)
        nu = self.nu
        if self._mode == "model":
            vfb = self._nu_model
            self._nu_model += (nu - self._nu_model) * self._alpha
        elif self._mode == "measured":
            vfb = nu_measured
        else:
            vfb = nu
        c, s = math.cos(theta), math.sin(theta)
        ux = self._kx1 * (rx - x) + self._kx2 * (rdx - vfb * c) + rddx
        uy = self._ky1 * (ry - y) + self._ky2 * (rdy - vfb * s) + rddy
        a_along = c * ux + s * uy              # ν̇ of eq. (8)
        a_normal = -s * ux + c * uy            # ν·ω of eq. (8)
        wmax, amax = self._wmax, self._amax
        if rdx * rdx + rdy * rdy < 1e-6 and (rx - x) ** 2 + (ry - y) ** 2 < self._stop2:
            # Reference at rest and reached: come to rest, do not turn.
            step = amax * self._ts
            self.nu = nu - step if nu > step else (nu + step if nu < -step else 0.0)
            return nu, 0.0
        if not self._reverse and nu <= 0.0 and a_along < 0.0:
            # Acceleration commanded behind a robot at rest: turn on the spot toward it.
            omega = wmax if a_normal >= 0.0 else -wmax
        else:
            nmin = self._nmin
            den = nu if abs(nu) >= nmin else (nmin if (nu >= 0.0) else -nmin)
            omega = a_normal / den
            omega = wmax if omega > wmax else (-wmax if omega < -wmax else omega)
        nu_dot = amax if a_along > amax else (-amax if a_along < -amax else a_along)
        vmax, vmin = self._vmax, self._vmin
        nxt = nu + nu_dot * self._ts
        self.nu = vmax if nxt > vmax else (vmin if nxt < vmin else nxt)
        return nu, omega


class InnerLoop:
    """State feedback with integral action (eq. 21–23) on the nominal linear model.

    Attributes:
        k1: gain on the integrated tracking error, shape (2, 2).
        k2: gain on the motor state x = [i_R, ω_R, i_L, ω_L], shape (2, 4).
        augmented: (A_a, B_a) of eq. (21).
        dominant_pole_rad_s: real part of the slowest closed-loop pole [rad/s].
    """

    def __init__(self, config: ControllerConfig, nominal: RobotParams) -> None:
        self.config = config
        a, b, c = state_matrices(nominal)
        aa = np.zeros((6, 6))
        aa[:2, 2:] = -c
        aa[2:, 2:] = a
        ba = np.zeros((6, 2))
        ba[2:] = b
        self.augmented = (aa, ba)
        if config.inner_design == "place":
            k = _place(aa, ba, config.inner_poles)
        else:
            k, _, _ = control.lqr(aa, ba, np.diag(config.lqr_q), config.lqr_r * np.eye(2))
            k = np.asarray(k, dtype=float)
        closed = np.linalg.eigvals(aa - ba @ k)
        self.dominant_pole_rad_s = float(closed.real.max())
        self.k1 = k[:, :2].copy()
        self.k2 = k[:, 2:].copy()
        self._k1inv = np.linalg.inv(self.k1)
        self._c = c
        self._ratio = (nominal.right.gear_ratio, nominal.left.gear_ratio)
        self._umax = float(nominal.supply_voltage_v)
        self._ts = config.period_s
        self._k1 = tuple(tuple(float(v) for v in row) for row in self.k1)
        self._k2 = tuple(tuple(float(v) for v in row) for row in self.k2)
        self._k1i = tuple(tuple(float(v) for v in row) for row in self._k1inv)
        self._cm = (float(c[0, 1]), float(c[0, 3]), float(c[1, 1]), float(c[1, 3]))
        self.xi = [0.0, 0.0]
        self.saturated = False

    def reset(self) -> None:
        """Zero the integrator state."""
        self.xi = [0.0, 0.0]
        self.saturated = False

    def measured_speed(self, reading: Reading) -> float:
        """Forward speed ν = C[0]·x from the measured wheel speeds [m/s]."""
        c_nr, c_nl, _, _ = self._cm
        return (c_nr * reading.wheel_speed_right_rad_s * self._ratio[0]
                + c_nl * reading.wheel_speed_left_rad_s * self._ratio[1])

    def update(self, nu_ref: float, omega_ref: float, reading: Reading) -> tuple[float, float]:
        """One sample: terminal voltages (u_R, u_L) [V], within ± the nominal supply."""
        ir, il = reading.current_right_a, reading.current_left_a
        wr = reading.wheel_speed_right_rad_s * self._ratio[0]
        wl = reading.wheel_speed_left_rad_s * self._ratio[1]
        c_nr, c_nl, c_wr, c_wl = self._cm
        e_nu = nu_ref - (c_nr * wr + c_nl * wl)
        e_om = omega_ref - (c_wr * wr + c_wl * wl)
        (a11, a12), (a21, a22) = self._k1
        k2a, k2b = self._k2
        xi0, xi1 = self.xi
        ux2 = k2a[0] * ir + k2a[1] * wr + k2a[2] * il + k2a[3] * wl
        uy2 = k2b[0] * ir + k2b[1] * wr + k2b[2] * il + k2b[3] * wl
        u_r = -(a11 * xi0 + a12 * xi1) - ux2
        u_l = -(a21 * xi0 + a22 * xi1) - uy2
        lim = self._umax
        if -lim <= u_r <= lim and -lim <= u_l <= lim:
            self.saturated = False
            ts = self._ts
            self.xi = [xi0 + ts * e_nu, xi1 + ts * e_om]
            return u_r, u_l
        # Anti-windup: hold the integrator where it reproduces the saturated voltage.
        self.saturated = True
        u_r = -lim if u_r < -lim else (lim if u_r > lim else u_r)
        u_l = -lim if u_l < -lim else (lim if u_l > lim else u_l)
        (b11, b12), (b21, b22) = self._k1i
        vr, vl = -(u_r + ux2), -(u_l + uy2)
        self.xi = [b11 * vr + b12 * vl, b21 * vr + b22 * vl]
        return u_r, u_l


class CascadedController:
    """Outer loop → inner loop, one update per control period.

    Args:
        nominal: the parameters the controller is designed for (never the plant's sample).
        reference: the X, Y reference.
        config: controller settings.
    """

    def __init__(self, nominal: RobotParams, reference: Reference,
                 config: ControllerConfig | None = None) -> None:
        self.config = config or ControllerConfig()
        self.inner = InnerLoop(self.config, nominal)
        self.outer = OuterLoop(self.config, reference,
                               inner_pole_rad_s=self.inner.dominant_pole_rad_s)
        self.nu_ref = 0.0
        self.omega_ref = 0.0

    def reset(self) -> None:
        """Robot at rest: ν = 0, integrators zero."""
        self.outer.reset(0.0)
        self.inner.reset()
        self.nu_ref = 0.0
        self.omega_ref = 0.0

    def update(self, t: float, reading: Reading) -> tuple[float, float]:
        """Voltages (u_R, u_L) [V] for the period starting at ``t`` [s]."""
        nu_ref, omega_ref = self.outer.update(t, reading.x_m, reading.y_m, reading.theta_rad,
                                              self.inner.measured_speed(reading))
        self.nu_ref, self.omega_ref = nu_ref, omega_ref
        return self.inner.update(nu_ref, omega_ref, reading)
