"""Everything a designed controller computes with, as plain numbers: what ``tune --export``
writes for deployment (:mod:`ddwmr_twin.io.gains_json`, :mod:`ddwmr_twin.io.gains_header`).

:func:`deployment` reads a designed :class:`~ddwmr_twin.controllers.cascaded.
CascadedController` (the paper's) or :class:`~ddwmr_twin.controllers.kanayama.
KanayamaController`: the gains (K_FL, K1, K2, Kanayama's K_x, K_y, K_θ), the discrete
matrices they were designed on (the outer loop's Φ, Γ per axis, the inner loop's augmented
Φ, Γ, the ZOH-sampled A_d, B_d and C of the design model), the latency predictor's gains,
the settings of the outer loop's law, and the constants of its drive limits
(:class:`~ddwmr_twin.controllers.limits.DriveLimits`), exactly the floats the Python
controller uses (so a port computes what it computes). An unbounded limit is ``inf``
(``null`` in JSON).
"""

from __future__ import annotations

from typing import Any

import control
import numpy as np

from ddwmr_twin.controllers.cascaded import CascadedController, InnerLoop
from ddwmr_twin.controllers.design import discrete_double_integrator
from ddwmr_twin.controllers.kanayama import KanayamaController
from ddwmr_twin.controllers.limits import DriveLimits
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import RobotParams

__all__ = ["deployment", "SUPPORTED"]

SUPPORTED = ("paper", "kanayama")


def _list(a: Any) -> Any:
    return np.asarray(a, dtype=float).tolist()


def _inner(inner: InnerLoop, params: RobotParams) -> dict[str, Any]:
    d = inner.design
    ts = inner.config.period_s
    a, b, c = state_matrices(params)
    sysd = control.c2d(control.ss(a, b, c, np.zeros((2, 2))), ts, method="zoh")
    pred = inner.predictor
    return {
        "design": inner.config.inner_design,
        "poles_rad_s": list(inner.config.inner_poles),
        "k1": _list(inner.k1), "k2": _list(inner.k2), "k1_inv": _list(inner._k1inv),
        "phi": _list(d.phi), "gamma": _list(d.gamma),
        "a_d": _list(sysd.A), "b_d": _list(sysd.B), "c": _list(c),
        "a": _list(a), "b": _list(b),
        "closed_loop_poles_z": {"re": _list(d.poles_z.real), "im": _list(d.poles_z.imag)},
        "gear_ratio": list(inner._ratio), "supply_voltage_v": inner._umax,
        "latency_periods": inner.latency_periods,
        "predictor": None if pred is None else {
            "k2": _list(pred[0]), "g_sent": [_list(g) for g in pred[1]],
            "h_ref": _list(pred[2])},
    }


def _limits(lim: DriveLimits) -> dict[str, Any]:
    (a_lo, a_hi, al_max, hm, hj, n1, m, w, umax, *_, n0r, n0l) = lim._quick
    return {"accel_min_m_s2": a_lo, "accel_max_m_s2": a_hi, "yaw_accel_max_rad_s2": al_max,
            "half_mass_kg": hm, "half_inertia_per_track_kg_m": hj, "traction_per_accel": n1,
            "mass_kg": m, "half_track_m": w, "voltage_max_v": umax,
            "traction_n": [n0r, n0l],
            "sides": [list(s) for s in lim._sides],
            "inertia_per_track_kg_m": lim._j_w}


def deployment(controller: Any, params: RobotParams) -> dict[str, Any]:
    """The constants of ``controller`` (designed on ``params``), JSON-ready but for ``inf``.

    Raises:
        ParameterError: a controller other than the paper's or Kanayama's.
    """
    if type(controller) is CascadedController:
        o, cfg = controller.outer, controller.config
        phi, gam = discrete_double_integrator(cfg.period_s)
        outer = {
            "poles_rad_s": list(cfg.outer_poles), "k_fl": _list(o.k_fl),
            "phi": _list(phi), "gamma": _list(gam),
            "velocity_feedback": cfg.velocity_feedback, "model_speed_alpha": o._alpha,
            "nu_min_m_s": cfg.nu_min_m_s, "omega_max_rad_s": cfg.omega_max_rad_s,
            "speed_max_m_s": o._vmax, "speed_min_m_s": o._vmin,
            "allow_reverse": cfg.allow_reverse, "stop_radius_m": cfg.stop_radius_m,
            "stop_radius2_m2": o._stop2, "leave_radius2_m2": o._leave2,
            "rest_speed2_m2_s2": o._rest2, "align_gain_1_s": o._k_align}
        limits = controller.limits
        if type(limits) is not DriveLimits:   # pragma: no cover - always DriveLimits
            raise ParameterError("only a controller with its drive limits can be exported")
        return {"controller": "paper", "rate_hz": cfg.rate_hz, "period_s": cfg.period_s,
                "outer": outer, "limits": _limits(limits),
                "inner": _inner(controller.inner, params)}
    if type(controller) is KanayamaController:
        s = controller.settings
        return {"controller": "kanayama", "rate_hz": 1.0 / controller._ts,
                "period_s": controller._ts,
                "kanayama": {"k_x": s.k_x, "k_y": s.k_y, "k_theta": s.k_theta,
                             "speed_max_m_s": controller._vmax,
                             "speed_min_m_s": controller._vmin,
                             "accel_step_m_s": controller._dv,
                             "omega_max_rad_s": s.omega_max_rad_s,
                             "at_rest_speed_m_s": 1e-6},
                "inner": _inner(controller.inner, params)}
    raise ParameterError(f"--export writes the paper's or Kanayama's controller; "
                         f"{type(controller).__name__} has no export")
