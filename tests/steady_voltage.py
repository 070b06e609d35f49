"""The steady voltages of a commanded motion, from the linear model (an oracle for the drive
limits' supply bound, independent of :class:`~ddwmr_twin.controllers.limits.DriveLimits`)."""

from __future__ import annotations

import numpy as np

from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import RobotParams


def steady_voltage(p: RobotParams, a: float, alpha: float, nu: float,
                   omega: float) -> np.ndarray:
    """The voltages (u_R, u_L) [V] that hold forward and yaw accelerations (a [m/s²],
    α [rad/s²]) at (ν [m/s], ω [rad/s]) with steady currents: eq. (4)'s mechanical rows solved
    for the currents, the armature circuit without its inductance for the voltages (the
    linear model, independent of :class:`DriveLimits`' own constants)."""
    a4, _, _ = state_matrices(p)
    w = p.half_track_m
    sides = (p.right, p.left)
    wm = np.array([s.gear_ratio * (nu + g * w * omega) / s.wheel_radius_m
                   for s, g in zip(sides, (1.0, -1.0), strict=True)])
    dwm = np.array([s.gear_ratio * (a + g * w * alpha) / s.wheel_radius_m
                    for s, g in zip(sides, (1.0, -1.0), strict=True)])
    m = np.array([[a4[1, 0], a4[1, 2]], [a4[3, 0], a4[3, 2]]])
    rhs = dwm - np.array([a4[1, 1] * wm[0] + a4[1, 3] * wm[1],
                          a4[3, 1] * wm[0] + a4[3, 3] * wm[1]])
    i = np.linalg.solve(m, rhs)
    return np.array([s.resistance_ohm * i[k] + s.ke_vs * wm[k] for k, s in enumerate(sides)])
