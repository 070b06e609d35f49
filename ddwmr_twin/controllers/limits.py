"""What the drives and the contacts can deliver: the bounds on the commanded ν̇ and ω̇.

The outer loop commands a forward acceleration a = ν̇ [m/s²] and a yaw acceleration α = ω̇
[rad/s²] (the change of its yaw-rate reference per period). :class:`DriveLimits` scales a
requested (a, α) down, keeping its direction, to the largest fraction λ ∈ [0, 1] that the
design model's robot can follow at its present commanded (ν, ω). All of it is derived from
the parameters (:class:`~ddwmr_twin.model.params.RobotParams`) and the friction:

**Ground forces.** With m, J the robot's total mass and yaw inertia about the axle midpoint
and W the half track, m ν̇ = F_R + F_L and J ω̇ = W (F_R − F_L) give each drive wheel's
longitudinal ground force F_R,L = (m a ± J α / W) / 2 [N].

**Traction (friction).** The chassis' centre of mass sits d = ``com_offset_m`` ahead of the
axle at wheel-centre height h = r_W, the caster c = ``caster_distance_m`` ahead; at forward
acceleration a each drive wheel carries N(a) = m_B (g (c − d) + a h) / (2 c) + m_W g. The
frictionless caster carries no horizontal force, so the wheels also carry the centripetal
force m ν ω (half each). The friction circle √(F² + F_lat²) ≤ μ N with a margin becomes the
linear, conservative |F| ≤ f_t μ N(a) − |m ν ω| / 2 (√(A² − B²) ≥ A − B), with μ =
``contact.wheel_friction`` and f_t = ``traction_fraction``.

**Caster on the floor.** The caster's load m_B (g d − a h)/c stays positive for
a ≤ f_t g d / h (lifts above g d / h ≈ 7.3 m/s² on Table 2's robot); braking harder than
g (c − d)/h would lift the drive wheels. (With d = 0 the caster carries nothing and this bound
is not applied.)

**Motors (supply voltage).** The steady voltage side s needs for (a, α) at wheel speed
v_s = ν ± W ω follows from eq. (1)–(4) without the inductance:
K_t i = (r F + J_W (a ± W α)/r + b_W v/r) / (η i_G) + B_m i_G v / r and u = R i + K_e i_G v / r
(b_W the wheel's own viscous friction, ``wheel_damping_nms``);
|u| ≤ f_v U with U = ``supply_voltage_v`` and f_v = ``voltage_fraction`` (the rest is the
inner loop's headroom for the current transient and for disturbances). At zero acceleration
this bound is the top speed the supply allows.

A bound already violated at λ = 0 (e.g. above the top speed) only forbids making it worse.
"""

from __future__ import annotations

import math

from ddwmr_twin.model.params import RobotParams

__all__ = ["DriveLimits", "CapLimits", "GRAVITY_M_S2"]

GRAVITY_M_S2 = 9.81
"""Gravitational acceleration [m/s²] (MuJoCo's default, the twin's)."""


class DriveLimits:
    """Bounds on the commanded (ν̇, ω̇) of the robot ``params`` (see the module docstring).

    Args:
        params: the design model.
        traction_fraction: f_t, the share of the friction (and of the caster-lift
            acceleration) the commands may use, in (0, 1].
        voltage_fraction: f_v, the share of the supply the commands' steady voltage may use,
            in (0, 1].
        accel_max_m_s2: optional further bound on |ν̇| [m/s²] (``None``: none).
        yaw_accel_max_rad_s2: optional further bound on |ω̇| [rad/s²] (``None``: none).

    Attributes:
        traction_force_n: f_t μ N(0), each drive wheel's usable traction at rest [N].
        accel_forward_max_m_s2, accel_brake_max_m_s2: the bounds on a alone at rest
            (traction, caster, motors, caps) [m/s²].
        yaw_accel_max_rad_s2: the bound on |α| alone at rest [rad/s²].
        top_speed_m_s: the speed at which the supply bound leaves no acceleration [m/s].
    """

    def __init__(self, params: RobotParams, *, traction_fraction: float,
                 voltage_fraction: float, accel_max_m_s2: float | None = None,
                 yaw_accel_max_rad_s2: float | None = None) -> None:
        g = GRAVITY_M_S2
        p = params
        self._m = m = p.total_mass_kg
        self._j_w = p.total_yaw_inertia_kgm2 / p.half_track_m      # J / W [kg·m]
        w = p.half_track_m
        h = 0.5 * (p.right.wheel_radius_m + p.left.wheel_radius_m)
        c, d = p.caster_distance_m, p.com_offset_m
        mu = p.contact.wheel_friction * traction_fraction
        # per wheel: usable traction μ f_t N(a) = n0 + n1 a
        self._n0 = tuple(mu * (p.chassis_mass_kg * g * (c - d) / (2.0 * c) + s.wheel_mass_kg * g)
                         for s in (p.right, p.left))
        self._n1 = mu * p.chassis_mass_kg * h / (2.0 * c)
        self._a_hi = traction_fraction * g * d / h if d > 0.0 else math.inf
        self._a_lo = -traction_fraction * g * (c - d) / h
        if accel_max_m_s2 is not None:
            self._a_hi = min(self._a_hi, accel_max_m_s2)
            self._a_lo = max(self._a_lo, -accel_max_m_s2)
        self._al_max = math.inf if yaw_accel_max_rad_s2 is None else yaw_accel_max_rad_s2
        # per side s (sign σ = +1 right, −1 left): u = ga a + σ gα α + gv (ν + σ W ω)
        self._u_max = voltage_fraction * p.supply_voltage_v
        sides = []
        for s, sigma in ((p.right, 1.0), (p.left, -1.0)):
            r, ig, eta = s.wheel_radius_m, s.gear_ratio, s.gear_efficiency
            kr = s.resistance_ohm / s.torque_constant_nm_per_a       # R/K_t [Ω/(N·m/A)]
            # K_t i = (r F + J_W (a ± W α)/r)/(η i_G) + B_m i_G v / r,  F = (m a ± (J/W) α)/2
            ga = kr * (r * 0.5 * m + s.wheel_inertia_kgm2 / r) / (eta * ig)
            gal = sigma * kr * (r * 0.5 * self._j_w + s.wheel_inertia_kgm2 * w / r) / (eta * ig)
            gv = kr * s.viscous_friction_nms * ig / r + s.ke_vs * ig / r
            if s.wheel_damping_nms:        # the wheel's own viscous friction b_W v / r
                gv += kr * s.wheel_damping_nms / (r * eta * ig)
            sides.append((sigma, ga, gal, gv))
        self._sides = tuple(sides)
        self._w = w
        self.traction_force_n = min(self._n0)
        big = 1e9          # a request far beyond any bound: λ·big is the bound itself
        self.accel_forward_max_m_s2 = self.scale(big, 0.0, 0.0, 0.0) * big
        self.accel_brake_max_m_s2 = self.scale(-big, 0.0, 0.0, 0.0) * big
        self.yaw_accel_max_rad_s2 = self.scale(0.0, big, 0.0, 0.0) * big
        gv_max = max(gv for _, _, _, gv in self._sides)
        self.top_speed_m_s = self._u_max / gv_max
        (_, ga_r, gal_r, gv_r), (_, ga_l, gal_l, gv_l) = self._sides
        # bound()'s constants in one tuple (the hot path unpacks it once)
        self._quick = (self._a_lo, self._a_hi, self._al_max, 0.5 * self._m, 0.5 * self._j_w,
                       self._n1, self._m, w, self._u_max, ga_r, gal_r, gv_r, ga_l, gal_l, gv_l,
                       *self._n0)

    def bound(self, a: float, alpha: float, nu: float, omega: float) -> tuple[float, float]:
        """The commanded (a, α) brought within the bounds at commanded speed ``nu`` [m/s] and
        yaw rate ``omega`` [rad/s]: the forward acceleration first (λ_a a), then the yaw
        acceleration within what it leaves (λ_α α) [m/s², rad/s²].

        The quick test first (the hot path): (a, α) within every bound, each met with room,
        is returned as it is."""
        (a_lo, a_hi, al_max, hm, hj, n1, m, w, umax, ga, gal_r, gv_r, ga_l, gal_l, gv_l,
         n0r, n0l) = self._quick
        if a_lo < a < a_hi and -al_max < alpha < al_max:
            room = n1 * a - 0.5 * abs(m * nu * omega)
            wo = w * omega
            fr = hm * a + hj * alpha
            fl = hm * a - hj * alpha
            ur = gv_r * (nu + wo) + ga * a + gal_r * alpha
            ul = gv_l * (nu - wo) + ga_l * a + gal_l * alpha
            if (abs(fr) < n0r + room and abs(fl) < n0l + room
                    and -umax < ur < umax and -umax < ul < umax):
                return a, alpha
        a = self.scale(a, 0.0, nu, omega) * a
        return a, self.scale(0.0, alpha, nu, omega, a0=a) * alpha

    def scale(self, a: float, alpha: float, nu: float, omega: float, *, a0: float = 0.0,
              alpha0: float = 0.0) -> float:
        """The largest λ ∈ [0, 1] with (a0 + λ a, α0 + λ α) within every bound at commanded
        speed ``nu`` [m/s] and yaw rate ``omega`` [rad/s] (a [m/s²], α [rad/s²]); (a0, α0)
        is a part already granted (a bound it violates may only not get worse)."""
        lam = 1.0
        # caps and the caster: a_lo <= a0 + λ a <= a_hi, |α0 + λ α| <= α_max
        lam = _tighten(lam, a, self._a_hi - a0)
        lam = _tighten(lam, -a, a0 - self._a_lo)
        lam = _tighten(lam, alpha, self._al_max - alpha0)
        lam = _tighten(lam, -alpha, self._al_max + alpha0)
        # traction: ±F_s − (n0 + n1 a_tot) + |m ν ω|/2 ≤ 0
        lat = 0.5 * abs(self._m * nu * omega)
        hm, hj, n1 = 0.5 * self._m, 0.5 * self._j_w, self._n1
        for k, (sigma, ga, gal, gv) in enumerate(self._sides):
            f = hm * a + sigma * hj * alpha
            f0 = hm * a0 + sigma * hj * alpha0
            room = self._n0[k] + n1 * a0 - lat
            lam = _tighten(lam, f - n1 * a, room - f0)
            lam = _tighten(lam, -f - n1 * a, room + f0)
            u0 = gv * (nu + sigma * self._w * omega) + ga * a0 + gal * alpha0
            du = ga * a + gal * alpha
            lam = _tighten(lam, du, self._u_max - u0)
            lam = _tighten(lam, -du, self._u_max + u0)
        return lam if lam > 0.0 else 0.0


def _tighten(lam: float, slope: float, room: float) -> float:
    """λ bound of the one-sided constraint slope·λ ≤ room (room < 0: violated at λ = 0, may
    not get worse)."""
    if slope <= 0.0:
        return lam
    if room <= 0.0:
        return 0.0
    return min(lam, room / slope)


class CapLimits:
    """Only the optional caps on |ν̇| [m/s²] and |ω̇| [rad/s²] (``None``: none): the bounds of
    a robot with unlimited traction and supply (the outer loop alone, in tests)."""

    def __init__(self, *, accel_max_m_s2: float | None = None,
                 yaw_accel_max_rad_s2: float | None = None) -> None:
        self._a = math.inf if accel_max_m_s2 is None else accel_max_m_s2
        self._al = math.inf if yaw_accel_max_rad_s2 is None else yaw_accel_max_rad_s2

    def scale(self, a: float, alpha: float, nu: float, omega: float, *, a0: float = 0.0,
              alpha0: float = 0.0) -> float:
        """The largest λ ∈ [0, 1] with |a0 + λ a| and |α0 + λ α| within the caps (``nu``,
        ``omega`` unused: the signature of :meth:`DriveLimits.scale`)."""
        lam = _tighten(1.0, a, self._a - a0)
        lam = _tighten(lam, -a, self._a + a0)
        lam = _tighten(lam, alpha, self._al - alpha0)
        lam = _tighten(lam, -alpha, self._al + alpha0)
        return lam if lam > 0.0 else 0.0

    def bound(self, a: float, alpha: float, nu: float, omega: float) -> tuple[float, float]:
        """(a, α) within the caps: the forward acceleration first, as
        :meth:`DriveLimits.bound`."""
        a = self.scale(a, 0.0, nu, omega) * a
        return a, self.scale(0.0, alpha, nu, omega, a0=a) * alpha

