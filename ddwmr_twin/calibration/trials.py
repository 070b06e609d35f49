"""Robots for checking a calibration: a robot drawn off nominal, and what a fit of its log
should find (the tests and ``benchmarks/calibration_accuracy.py`` use them).

The drawn robot has each side's R_a, L_a, K_e, K_t, η_G, B_m and r_W, and the half-track and
chassis yaw inertia, uniform within ±``spread`` of the base (η_G at most 1), from a seeded
generator; the chassis mass, gear ratios, wheel masses and inertias stay: a fit holds them
(the mass because only torque-to-inertia ratios are identifiable, the others because they
are not in the fit).
"""

from __future__ import annotations

import numpy as np

from ddwmr_twin.calibration.parameters import value_of, with_values
from ddwmr_twin.model.names import SIDES
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams

__all__ = ["drawn_robot", "fit_target", "DRAWN_SIDE_KEYS", "DRAWN_CHASSIS_KEYS"]

DRAWN_SIDE_KEYS = ("resistance_ohm", "inductance_h", "back_emf_constant_vs",
                   "torque_constant_nm_per_a", "viscous_friction_nms", "wheel_radius_m",
                   "gear_efficiency")
DRAWN_CHASSIS_KEYS = ("half_track_m", "chassis_yaw_inertia_kgm2")


def drawn_robot(seed: int, *, spread: float = 0.2,
                base: RobotParams = PAPER_PARAMS) -> RobotParams:
    """``base`` with the drawn parameters (module docstring) off by up to ±``spread``."""
    rng = np.random.default_rng(seed)
    vals: dict[str, float] = {}
    for side in SIDES:
        for key in DRAWN_SIDE_KEYS:
            n = f"{side}.{key}"
            vals[n] = value_of(base, n) * (1.0 + rng.uniform(-spread, spread))
        vals[f"{side}.gear_efficiency"] = min(vals[f"{side}.gear_efficiency"], 1.0)
    for n in DRAWN_CHASSIS_KEYS:
        vals[n] = value_of(base, n) * (1.0 + rng.uniform(-spread, spread))
    return with_values(base, vals)


def fit_target(truth: RobotParams, name: str, *, start: RobotParams = PAPER_PARAMS) -> float:
    """The value a fit starting from ``start`` should find for ``name``: the true one, but
    K_t, B_m and τ_c stand for their products with η_G, which the fit holds at ``start``'s."""
    v = value_of(truth, name)
    if name.endswith(("torque_constant_nm_per_a", "viscous_friction_nms",
                      "coulomb_friction_nm")):
        side = name.split(".")[0]
        v *= truth.side(side).gear_efficiency / start.side(side).gear_efficiency
    return v
