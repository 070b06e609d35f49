"""Kanayama's kinematic tracking law (Kanayama, Kimura, Miyazaki, Noguchi, ICRA 1990) over
the paper's inner motor loop: the classic baseline of unicycle trajectory tracking.

The tracking error in the robot frame,

    e_x =  cos θ (x_r − x) + sin θ (y_r − y),   e_y = −sin θ (x_r − x) + cos θ (y_r − y),
    e_θ = θ_r − θ,

with the reference speed ν_r = |ṗ_r|, heading θ_r = atan2(ẏ_r, ẋ_r) and yaw rate
ω_r = (ẋ_r ÿ_r − ẏ_r ẍ_r)/ν_r², gives the commands

    ν = ν_r cos e_θ + K_x e_x,        ω = ω_r + ν_r (K_y e_y + K_θ sin e_θ),

which make the error asymptotically stable for ν_r > 0 (Lyapunov function
V = (e_x² + e_y²)/2 + (1 − cos e_θ)/K_y). Linearised about a straight reference, e_x decays
at −K_x and e_y obeys ë_y + ν_r K_θ ė_y + ν_r² K_y e_y = 0: K_θ = 2√K_y is critically
damped. Where the reference is at rest (ν_r = 0) the law only closes the along-track error
and holds the last reference heading.

ν and ω are bounded like the paper's outer loop (|ν̇| ≤ a_max, |ν| ≤ ν_max, |ω| ≤ ω_max)
and are the references of the same inner loop (:class:`~.cascaded.InnerLoop`: state feedback
with integral action on the nominal motor + chassis model, pole placement or LQR), which
turns them into terminal voltages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ddwmr_twin.controllers.cascaded import InnerLoop
from ddwmr_twin.controllers.config import ControllerConfig
from ddwmr_twin.controllers.options import OptionReader
from ddwmr_twin.controllers.tunables import Tunable, TuningSpace, pole_tunables
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.model.reading import Reading
from ddwmr_twin.model.references import Reference

__all__ = ["KanayamaSettings", "KanayamaController"]

_DEFAULT = ControllerConfig()
_AT_REST_M_S = 1e-6
"""Reference speed below which the reference is taken as at rest [m/s]."""


@dataclass(frozen=True, kw_only=True)
class KanayamaSettings:
    """Options of the Kanayama controller (``[controller.options]``).

    Attributes:
        k_x: along-track gain K_x [1/s].
        k_y: lateral gain K_y [1/m²].
        k_theta: heading gain K_θ [1/m] (2√K_y: critically damped lateral error).
        speed_max_m_s: bound on |ν| [m/s].
        omega_max_rad_s: bound on |ω| [rad/s].
        accel_max_m_s2: bound on |ν̇| of the command [m/s²].
        allow_reverse: let ν be negative (Kanayama's law reverses when the robot is ahead
            of the reference or faces away from it).
        inner_poles, inner_design, lqr_q, lqr_r: the inner loop, as in ``[controller]``.
    """

    k_x: float = 10.0
    k_y: float = 64.0
    k_theta: float = 16.0
    speed_max_m_s: float = _DEFAULT.speed_max_m_s
    omega_max_rad_s: float = _DEFAULT.omega_max_rad_s
    accel_max_m_s2: float = 5.0   # the paper controller's former fixed bound [m/s²]
    allow_reverse: bool = True
    inner_poles: tuple[float, ...] = _DEFAULT.inner_poles
    inner_design: str = _DEFAULT.inner_design
    lqr_q: tuple[float, ...] = _DEFAULT.lqr_q
    lqr_r: float = _DEFAULT.lqr_r

    @classmethod
    def from_options(cls, options: dict[str, Any] | None) -> KanayamaSettings:
        """Validated settings from ``[controller.options]`` (ParameterError on bad input)."""
        r = OptionReader(options, "kanayama")
        d = cls()
        s = cls(k_x=r.number("k_x", d.k_x, low=0.0, high=1e4, low_open=True),
                k_y=r.number("k_y", d.k_y, low=0.0, high=1e6, low_open=True),
                k_theta=r.number("k_theta", d.k_theta, low=0.0, high=1e4, low_open=True),
                speed_max_m_s=r.number("speed_max_m_s", d.speed_max_m_s, low=0.0, high=100.0,
                                       low_open=True),
                omega_max_rad_s=r.number("omega_max_rad_s", d.omega_max_rad_s, low=0.0,
                                         high=1e3, low_open=True),
                accel_max_m_s2=r.number("accel_max_m_s2", d.accel_max_m_s2, low=0.0,
                                        high=1e3, low_open=True),
                allow_reverse=r.boolean("allow_reverse", d.allow_reverse),
                inner_poles=r.vector("inner_poles", d.inner_poles, 6, high=0.0),
                inner_design=r.choice("inner_design", d.inner_design, ("place", "lqr")),
                lqr_q=r.vector("lqr_q", d.lqr_q, 6, low=0.0),
                lqr_r=r.number("lqr_r", d.lqr_r, low=0.0, high=1e12, low_open=True))
        r.finish()
        if any(p >= 0.0 for p in s.inner_poles):
            raise ParameterError("controller.options.inner_poles must be 6 negative (stable) "
                                 f"poles [rad/s], got {list(s.inner_poles)}")
        return s


class KanayamaController:
    """Kanayama's law → bounded (ν_ref, ω_ref) → the paper's inner loop → voltages.

    Args:
        params: the design model (the inner loop's gains are designed on it).
        reference: the X, Y reference.
        rate_hz: control rate [Hz].
        options: ``[controller.options]`` (:class:`KanayamaSettings`).
    """

    def __init__(self, *, params: RobotParams, reference: Reference, rate_hz: float,
                 options: dict[str, Any]) -> None:
        self.settings = s = KanayamaSettings.from_options(options)
        cfg = ControllerConfig(rate_hz=rate_hz, inner_poles=s.inner_poles,
                               inner_design=s.inner_design, lqr_q=s.lqr_q, lqr_r=s.lqr_r)
        self.inner = InnerLoop(cfg, params)
        self.reference = reference
        self._ts = cfg.period_s
        self._dv = s.accel_max_m_s2 * cfg.period_s
        self._vmax = s.speed_max_m_s
        self._vmin = -s.speed_max_m_s if s.allow_reverse else 0.0
        self.reset()

    @staticmethod
    def check_options(options: dict[str, Any]) -> None:
        """Raise ParameterError if ``options`` are not valid Kanayama options."""
        KanayamaSettings.from_options(options)

    @classmethod
    def tunables(cls, config: ControllerConfig) -> TuningSpace:
        """What a tuner may change: K_x, K_y, K_θ (each within a decade of its value, log
        scale) and the inner loop's poles (or non-zero LQR weights), as options."""
        s = KanayamaSettings.from_options(config.options)
        out = [Tunable(key=k, initial=v, low=v / 10.0, high=v * 10.0, unit=u, options=True)
               for k, v, u in (("k_x", s.k_x, "1/s"), ("k_y", s.k_y, "1/m^2"),
                               ("k_theta", s.k_theta, "1/m"))]
        if s.inner_design == "place":
            out += pole_tunables("inner_poles", s.inner_poles, rate_hz=config.rate_hz,
                                 inner=True, options=True)
        else:
            out += [Tunable(key="lqr_q", index=i, initial=q, low=q * 1e-3, high=q * 1e3,
                            options=True) for i, q in enumerate(s.lqr_q) if q > 0.0]
        return TuningSpace(tuple(out))

    def reset(self) -> None:
        """Robot at rest: ν command 0, inner integrators zero, no reference heading yet."""
        self.inner.reset()
        self._nu = 0.0
        self._theta_r: float | None = None
        self.nu_ref = 0.0
        self.omega_ref = 0.0

    def update(self, t_s: float, reading: Reading) -> tuple[float, float]:
        """Voltages (u_right_v, u_left_v) [V] for the period starting at ``t_s`` [s]."""
        s = self.settings
        rx, ry, rdx, rdy, rddx, rddy = self.reference.sample(t_s)
        th = reading.theta_rad
        v_r = math.hypot(rdx, rdy)
        if v_r > _AT_REST_M_S:
            th_r = math.atan2(rdy, rdx)
            w_r = (rdx * rddy - rdy * rddx) / (v_r * v_r)
            self._theta_r = th_r
        else:
            v_r, w_r = 0.0, 0.0
            th_r = th if self._theta_r is None else self._theta_r
        c, sn = math.cos(th), math.sin(th)
        dx, dy = rx - reading.x_m, ry - reading.y_m
        e_x = c * dx + sn * dy
        e_y = -sn * dx + c * dy
        e_th = th_r - th
        v = v_r * math.cos(e_th) + s.k_x * e_x
        w = w_r + v_r * (s.k_y * e_y + s.k_theta * math.sin(e_th))
        v = min(max(v, self._nu - self._dv, self._vmin), self._nu + self._dv, self._vmax)
        w = min(max(w, -s.omega_max_rad_s), s.omega_max_rad_s)
        self._nu = v
        self.nu_ref, self.omega_ref = v, w
        return self.inner.update(v, w, reading)
