"""The paper's cascaded tracking controller (§3), sampled at a fixed rate and designed for it.

- **Outer loop** (§3.1): feedback linearisation of the flat outputs X, Y with the dynamic
  extension ν (a controller state integrated from ν̇), reference feed-forward Ẍ_ref, Ÿ_ref
  and gains K_FL of eq. (15) placed, per axis, on the zero-order-hold sampled double
  integrator of eq. (9) (:mod:`ddwmr_twin.controllers.design`).
- **Inner loop** (§3.2): state feedback with integral action, eq. (21)–(23) sampled, gains
  [K1 K2] by pole placement (or discrete LQR) on the design model's ZOH discretisation,
  tracking [ν_ref, ω_ref]; u = −K1 ξ − K2 x with ξ the integrated tracking error, voltage
  saturation and anti-windup. With a known loop latency of d periods the state fed back is
  the model's prediction d periods ahead from the commands already sent, so the designed
  poles hold (:class:`InnerLoop`).

**Where eq. (8) is singular or asks too much.** F⁻¹ of eq. (8) divides the normal component
of the commanded acceleration by ν. The controller (i) divides by max(ν, ν_min) instead of ν;
(ii) bounds the commanded yaw rate to ±ω_max; (iii) bounds the commanded ν̇ and ω̇ together
by what the design model's motors and contacts can deliver at the commanded speed
(:class:`~ddwmr_twin.controllers.limits.DriveLimits`: the request is scaled down along its own
direction), and ν to the speed bound; (iv) keeps ν ≥ 0 unless reversing is allowed; when the
commanded acceleration then points behind a robot at rest, it turns on the spot toward it only
if the reference asks for it (the reference moves away behind the robot, or is at rest out of
reach), and otherwise waits for the reference, without turning; (v) approaches a reference
that has come to rest without turning on the spot: within ``goal_radius_m`` of it the robot
moves straight along its heading toward the goal (backwards only if reversing is allowed) and
turns only to the reference's last heading, and within ``stop_radius_m`` it comes to rest there.
Elsewhere the law is eq. (8) and (16), sampled; Ẋ, Ẏ in z use the speed chosen by
``velocity_feedback`` (the paper's ν itself only with ``"command"``; the default ``"model"``
uses the speed the robot is expected to have behind the inner loop's lag). See
docs/controller.md.

The controller never sees the plant: it reads a :class:`~ddwmr_twin.plants.base.Reading`.
"""

from __future__ import annotations

import math

import numpy as np

from ddwmr_twin.controllers.config import ControllerConfig
from ddwmr_twin.controllers.design import InnerDesign, inner_design, outer_gains
from ddwmr_twin.controllers.limits import CapLimits, DriveLimits
from ddwmr_twin.controllers.tunables import Tunable, TuningSpace, pole_tunables
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.model.reading import Reading
from ddwmr_twin.model.references import Reference

__all__ = ["ControllerConfig", "OuterLoop", "InnerLoop", "CascadedController",
           "REST_SPEED_M_S"]

REST_SPEED_M_S = 1e-3
"""A reference slower than this is at rest [m/s]."""

_TWO_PI = 2.0 * math.pi


class OuterLoop:
    """Feedback linearisation on X, Y (eq. 8, 14–16) with the dynamic extension ν.

    Args:
        config: controller settings.
        reference: the X, Y reference.
        limits: the bounds on the commanded ν̇, ω̇ (default: only ``config``'s caps, as for
            a robot with unlimited traction and supply).
        inner_pole_rad_s: dominant (slowest) closed-loop pole of the inner loop, for
            ``velocity_feedback = "model"`` (default: the slowest of ``config.inner_poles``).

    Attributes:
        k_fl: gain matrix K_FL of eq. (15), shape (2, 4), on z = [X, Ẋ, Y, Ẏ]
            [1/s², 1/s].
        nu: the dynamic-extension state ν, the next forward-speed reference [m/s].
        omega: the last yaw-rate reference [rad/s].
        holding: the robot is holding a resting reference.
        approaching: the robot is approaching a reference that came to rest, along its
            heading (within ``goal_radius_m``; ``holding`` takes over within
            ``stop_radius_m``).
    """

    A_FL = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
    B_FL = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])

    def __init__(self, config: ControllerConfig, reference: Reference, *,
                 limits: DriveLimits | CapLimits | None = None,
                 inner_pole_rad_s: float | None = None) -> None:
        self.config = config
        self.reference = reference
        self.k_fl = outer_gains(config)
        k = self.k_fl
        self._kx1, self._kx2, self._ky1, self._ky2 = (float(k[0, 0]), float(k[0, 1]),
                                                      float(k[1, 2]), float(k[1, 3]))
        self._ts = config.period_s
        self._mode = config.velocity_feedback
        pole = max(config.inner_poles) if inner_pole_rad_s is None else inner_pole_rad_s
        self._alpha = 1.0 - math.exp(-abs(pole) * config.period_s)
        self._stop2 = config.stop_radius_m**2
        self._leave2 = (2.0 * config.stop_radius_m) ** 2
        self._goal2 = config.goal_radius_m**2
        self._goal_leave2 = (2.0 * config.goal_radius_m) ** 2
        # with reversing allowed the robot's axis, not its nose, is aligned at a goal
        self._align_period = math.pi if config.allow_reverse else _TWO_PI
        self._rest2 = REST_SPEED_M_S**2
        # heading alignment at a resting reference: the outer loop's slower pole
        self._k_align = min(abs(p) for p in config.outer_poles)
        self._wmax = config.omega_max_rad_s
        self._nmin, self._reverse = config.nu_min_m_s, config.allow_reverse
        self._vmax = config.speed_max_m_s
        self._vmin = -config.speed_max_m_s if config.allow_reverse else 0.0
        self._limits = limits if limits is not None else CapLimits(
            accel_max_m_s2=config.accel_max_m_s2,
            yaw_accel_max_rad_s2=config.yaw_accel_max_rad_s2)
        self._bound = self._limits.bound          # bound methods, looked up once
        self._sample = reference.sample
        self.uses_measured_speed = self._mode == "measured"
        """Whether :meth:`update` reads its ``nu_measured`` argument."""
        self.reset()

    def reset(self, nu_m_s: float = 0.0) -> None:
        """Set the dynamic-extension state ν [m/s]; yaw rate 0, nothing held."""
        self.nu = float(nu_m_s)
        self._nu_model = float(nu_m_s)
        self.omega = 0.0
        self.holding = False
        self.approaching = False
        self._heading: float | None = None      # the reference's last heading [rad]

    def update(self, t: float, x: float, y: float, theta: float,
               nu_measured: float) -> tuple[float, float]:
        """One sample: returns (ν_ref [m/s], ω_ref [rad/s]) and integrates ν.

        Args:
            t: time [s]. x, y: measured position [m]. theta: measured heading [rad].
            nu_measured: forward speed from the wheel speeds [m/s] (read only with
                ``velocity_feedback = "measured"``, see :attr:`uses_measured_speed`).
        """
        rx, ry, rdx, rdy, rddx, rddy = self._sample(t)
        nu = self.nu
        mode = self._mode
        if mode == "model":
            vfb = self._nu_model
            self._nu_model = vfb + (nu - vfb) * self._alpha
        elif mode == "measured":
            vfb = nu_measured
        else:
            vfb = nu
        c, s = math.cos(theta), math.sin(theta)
        ex, ey = rx - x, ry - y
        ux = self._kx1 * ex + self._kx2 * (rdx - vfb * c) + rddx
        uy = self._ky1 * ey + self._ky2 * (rdy - vfb * s) + rddy
        a_along = c * ux + s * uy              # ν̇ of eq. (8)
        a_normal = -s * ux + c * uy            # ν·ω of eq. (8)
        ts = self._ts
        moving = rdx * rdx + rdy * rdy >= self._rest2
        if moving:
            self._heading = math.atan2(rdy, rdx)
        d2 = ex ** 2 + ey ** 2
        self.holding = not moving and d2 < (self._leave2 if self.holding else self._stop2)
        self.approaching = (not moving and not self.holding and self._heading is not None
                            and d2 < (self._goal_leave2 if self.approaching else self._goal2))
        if self.holding:
            # Reference at rest and reached: come to rest, turn to its last heading.
            a_des = -nu / ts
            err = 0.0 if self._heading is None else math.remainder(self._heading - theta,
                                                                   self._align_period)
            w_des = self._k_align * err
        elif self.approaching:
            # Reference come to rest, robot near it: straight along the heading to the
            # goal's foot on that line (the law's own forward acceleration), turn only to
            # the last heading; past the goal without reversing: stop.
            if self._reverse or c * ex + s * ey > 0.0:
                a_des = a_along
            else:
                a_des = -nu / ts
            w_des = self._k_align * math.remainder(self._heading - theta,  # type: ignore[operator]
                                                   self._align_period)
        elif not self._reverse and nu <= 0.0 and a_along < 0.0:
            # The commanded acceleration points behind a robot at rest.
            a_des = -nu / ts
            if moving and c * rdx + s * rdy > 0.0 and (x - rx) * rdx + (y - ry) * rdy > 0.0:
                w_des = 0.0
                # the reference comes toward the robot, along its heading: wait for it
            else:
                # the reference asks for a turn (at rest out of reach, moving away, or
                # against the robot's heading): turn on the spot toward the acceleration
                w_des = self._wmax if a_normal >= 0.0 else -self._wmax
        else:
            nmin = self._nmin
            den = nu if abs(nu) >= nmin else (nmin if (nu >= 0.0) else -nmin)
            w_des = a_normal / den
            a_des = a_along
        wmax = self._wmax
        w_des = wmax if w_des > wmax else (-wmax if w_des < -wmax else w_des)
        omega = self.omega
        al_des = (w_des - omega) / ts
        # the forward acceleration first, the yaw acceleration within what is left
        a, al = self._bound(a_des, al_des, nu, omega)
        omega += al * ts
        self.omega = omega
        nxt = nu + a * ts
        vmax, vmin = self._vmax, self._vmin
        self.nu = vmax if nxt > vmax else (vmin if nxt < vmin else nxt)
        return nu, omega


class InnerLoop:
    """State feedback with integral action (eq. 21–23), sampled, on the design model.

    Args:
        config: controller settings.
        nominal: the design model's parameters.
        latency_periods: control periods between a reading and the period its voltage is
            applied in beyond the zero-order hold (0: applied at once). With d > 0 the state
            fed back is predicted d periods ahead through the design model from the last d
            commands (a state predictor), so the closed loop keeps the designed poles.

    Attributes:
        k1: gain on the integrated tracking error ξ, shape (2, 2) [V/m, V/rad].
        k2: gain on the motor state x = [i_R, ω_R, i_L, ω_L] (motor speeds), shape (2, 4)
            [V/A, V·s/rad].
        augmented: (Φ, Γ), the discrete augmented system the gains are placed on.
        design: the full :class:`~ddwmr_twin.controllers.design.InnerDesign`.
        dominant_pole_rad_s: real part of the slowest closed-loop pole [rad/s].
        saturated: the last update clipped a voltage.
    """

    def __init__(self, config: ControllerConfig, nominal: RobotParams, *,
                 latency_periods: int = 0) -> None:
        if isinstance(latency_periods, bool) or not isinstance(latency_periods, int) \
                or latency_periods < 0:
            raise ParameterError(f"latency_periods must be a whole number >= 0, got "
                                 f"{latency_periods!r}")
        self.config = config
        _, _, c = state_matrices(nominal)
        self.design = d = inner_design(config, nominal)
        self.augmented = (d.phi, d.gamma)
        self.dominant_pole_rad_s = d.dominant_pole_rad_s
        self.k1 = d.k1
        self.k2 = d.k2
        self._k1inv = np.linalg.inv(self.k1)
        self._ratio = (nominal.right.gear_ratio, nominal.left.gear_ratio)
        self._umax = float(nominal.supply_voltage_v)
        self._ts = config.period_s
        self._k1 = _floats(self.k1)
        self._k1i = _floats(self._k1inv)
        self._cm = (float(c[0, 1]), float(c[0, 3]), float(c[1, 1]), float(c[1, 3]))
        self.latency_periods = latency_periods
        self._predict = _predictor(d, config.period_s, latency_periods)
        k2 = self.k2 if self._predict is None else self._predict[0]
        self._k2 = _floats(k2)
        if self._predict is not None:
            _, g_sent, h_ref = self._predict
            self._h_ref = _floats(h_ref)
            self._g_sent = tuple(_floats(g) for g in g_sent)
        self.reset()

    @property
    def predictor(self) -> tuple[np.ndarray, list[np.ndarray], np.ndarray] | None:
        """The latency predictor's gains (K2', [G_0 … G_{d−1}], H) of
        u = −K1 ξ − K2' x − Σ_j G_j u[k−d+j] − H r, or ``None`` without latency."""
        return self._predict

    def reset(self) -> None:
        """Zero the integrator state and the command history."""
        self.xi = [0.0, 0.0]
        self.saturated = False
        self._sent = [(0.0, 0.0)] * self.latency_periods

    def measured_speed(self, reading: Reading) -> float:
        """Forward speed ν = C[0]·x from the measured wheel speeds [m/s]."""
        c_nr, c_nl, _, _ = self._cm
        return (c_nr * reading.wheel_speed_right_rad_s * self._ratio[0]
                + c_nl * reading.wheel_speed_left_rad_s * self._ratio[1])

    def update(self, nu_ref: float, omega_ref: float, reading: Reading) -> tuple[float, float]:
        """One sample: terminal voltages (u_R, u_L) [V], within ± the nominal supply."""
        _, _, _, ws_r, ws_l, ir, il = reading
        gr, gl = self._ratio
        wr, wl = ws_r * gr, ws_l * gl
        c_nr, c_nl, c_wr, c_wl = self._cm
        e_nu = nu_ref - (c_nr * wr + c_nl * wl)
        e_om = omega_ref - (c_wr * wr + c_wl * wl)
        (a11, a12), (a21, a22) = self._k1
        (p0, p1, p2, p3), (q0, q1, q2, q3) = self._k2
        xi0, xi1 = self.xi
        # the voltage's part that does not depend on ξ (state, and with latency the
        # predictor's terms in the commands sent and the reference)
        ux2 = p0 * ir + p1 * wr + p2 * il + p3 * wl
        uy2 = q0 * ir + q1 * wr + q2 * il + q3 * wl
        if self._predict is not None:
            (h00, h01), (h10, h11) = self._h_ref
            ux2 += h00 * nu_ref + h01 * omega_ref
            uy2 += h10 * nu_ref + h11 * omega_ref
            for ((g00, g01), (g10, g11)), (s0, s1) in zip(self._g_sent, self._sent,
                                                          strict=True):
                ux2 += g00 * s0 + g01 * s1
                uy2 += g10 * s0 + g11 * s1
        u_r = -(a11 * xi0 + a12 * xi1) - ux2
        u_l = -(a21 * xi0 + a22 * xi1) - uy2
        lim = self._umax
        if -lim <= u_r <= lim and -lim <= u_l <= lim:
            self.saturated = False
            ts = self._ts
            self.xi = [xi0 + ts * e_nu, xi1 + ts * e_om]
        else:
            # Anti-windup: hold the integrator where it reproduces the saturated voltage.
            self.saturated = True
            u_r = -lim if u_r < -lim else (lim if u_r > lim else u_r)
            u_l = -lim if u_l < -lim else (lim if u_l > lim else u_l)
            (b11, b12), (b21, b22) = self._k1i
            vr, vl = -(u_r + ux2), -(u_l + uy2)
            self.xi = [b11 * vr + b12 * vl, b21 * vr + b22 * vl]
        if self._predict is not None:
            self._sent = [*self._sent[1:], (u_r, u_l)]
        return u_r, u_l


def _floats(m: np.ndarray) -> tuple[tuple[float, ...], ...]:
    """A small matrix as nested tuples of floats (the hot path's arithmetic)."""
    return tuple(tuple(float(v) for v in row) for row in m)


def _predictor(d: InnerDesign, ts: float, periods: int
               ) -> tuple[np.ndarray, list[np.ndarray], np.ndarray] | None:
    """Gains of u[k] = −K s[k+n] with s[k+n] predicted from s[k] = [ξ; x][k], the commands
    u[k−n] … u[k−1] already sent and the reference r[k] held: returns
    (K2', [G_0 … G_{n−1}], H) with u = −K1 ξ − K2' x − Σ G_j u[k−n+j] − H r, or ``None`` for
    n = 0. Φ's ξ block is the identity, so ξ keeps its gain K1 (the anti-windup stays)."""
    if periods == 0:
        return None
    phi, gam = d.phi, d.gamma
    k = np.hstack([d.k1, d.k2])
    e = np.zeros((6, 2))
    e[:2] = ts * np.eye(2)                     # the reference's entry: ξ += T r
    powers = [np.eye(6)]
    for _ in range(periods):
        powers.append(phi @ powers[-1])
    k2p = (k @ powers[periods])[:, 2:]
    g_sent = [k @ powers[periods - 1 - j] @ gam for j in range(periods)]
    h_ref = k @ sum(powers[j] for j in range(periods)) @ e
    return k2p, g_sent, h_ref


class CascadedController:
    """Outer loop → inner loop, one update per control period.

    Args:
        nominal: the parameters the controller is designed on (the design model: a
            scenario's ``controller_params``, never a Monte Carlo sample of the plant).
        reference: the X, Y reference.
        config: controller settings.
        latency_periods: the loop's latency in control periods (a sensor chain's
            ``latency_periods``), compensated by the inner loop's state predictor.
    """

    def __init__(self, nominal: RobotParams, reference: Reference,
                 config: ControllerConfig | None = None, *, latency_periods: int = 0) -> None:
        self.config = cfg = config or ControllerConfig()
        self.inner = InnerLoop(cfg, nominal, latency_periods=latency_periods)
        self.limits = DriveLimits(nominal, traction_fraction=cfg.traction_fraction,
                                  voltage_fraction=cfg.voltage_fraction,
                                  accel_max_m_s2=cfg.accel_max_m_s2,
                                  yaw_accel_max_rad_s2=cfg.yaw_accel_max_rad_s2)
        self.outer = OuterLoop(cfg, reference, limits=self.limits,
                               inner_pole_rad_s=self.inner.dominant_pole_rad_s)
        self.nu_ref = 0.0
        self.omega_ref = 0.0

    @classmethod
    def tunables(cls, config: ControllerConfig) -> TuningSpace:
        """What a tuner may change (:mod:`~ddwmr_twin.controllers.tunables`): the outer
        poles (2: one set for both axes; 4: the X pair and the Y pair), and the inner loop's
        6 poles (``place``) or its non-zero LQR state weights (``lqr``; zero weights stay
        zero, and ``lqr_r`` stays: a common scale of Q and R leaves the gain unchanged),
        each searched on a log scale."""
        outer = config.outer_poles
        groups = ["outer"] * 2 if len(outer) == 2 else ["outer_x"] * 2 + ["outer_y"] * 2
        out = list(pole_tunables("outer_poles", outer, rate_hz=config.rate_hz, inner=False,
                                 groups=groups))
        if config.inner_design == "place":
            out += pole_tunables("inner_poles", config.inner_poles, rate_hz=config.rate_hz,
                                 inner=True)
        else:
            out += [Tunable(key="lqr_q", index=i, initial=q, low=q * 1e-3, high=q * 1e3)
                    for i, q in enumerate(config.lqr_q) if q > 0.0]
        return TuningSpace(tuple(out))

    def reset(self) -> None:
        """Robot at rest: ν = 0, ω = 0, integrators and command history zero."""
        self.outer.reset(0.0)
        self.inner.reset()
        self.nu_ref = 0.0
        self.omega_ref = 0.0

    def update(self, t: float, reading: Reading) -> tuple[float, float]:
        """Voltages (u_R, u_L) [V] for the period starting at ``t`` [s]."""
        outer, inner = self.outer, self.inner
        x, y, theta = reading[0], reading[1], reading[2]
        nu_m = inner.measured_speed(reading) if outer.uses_measured_speed else math.nan
        nu_ref, omega_ref = outer.update(t, x, y, theta, nu_m)
        self.nu_ref, self.omega_ref = nu_ref, omega_ref
        return inner.update(nu_ref, omega_ref, reading)
