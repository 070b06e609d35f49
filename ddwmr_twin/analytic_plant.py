"""The paper's analytic model as a :class:`~ddwmr_twin.plant.Plant` (the oracle of the twin).

The linear motor + chassis part, eq. (4), and the heading θ̇ = ω (also linear in the state)
are discretised exactly under the held voltage (matrix exponential of the augmented system);
X, Y follow Ẋ = ν cos θ, Ẏ = ν sin θ by Simpson's rule over each substep, using the exact
state at the substep's start, middle and end (error O(h⁵) per substep).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.linear_model import state_matrices
from ddwmr_twin.params import RobotParams
from ddwmr_twin.plant import Pose, Reading

__all__ = ["AnalyticPlant"]


class AnalyticPlant:
    """Rolling-without-slip robot of eq. (1)–(4), simulated accurately.

    Args:
        params: robot parameters (``current_limit_a`` must be unset: the model is linear).
        max_substep_s: longest substep of the kinematic quadrature [s].
    """

    name = "analytic"

    def __init__(self, params: RobotParams, *, max_substep_s: float = 2e-3) -> None:
        if params.current_limit_a is not None:
            raise ParameterError("the analytic plant is linear and has no current limit; "
                                 "unset current_limit_a or use plant 'mujoco'")
        self.params = params
        self.supply_v = float(params.supply_voltage_v)
        a, b, c = state_matrices(params)
        self._a = np.zeros((5, 5))
        self._a[:4, :4] = a
        self._a[4, :4] = c[1]           # θ̇ = ω
        self._b = np.zeros((5, 2))
        self._b[:4] = b
        self._c_nu = c[0].copy()
        self._c_omega = c[1].copy()
        self._ratio = (params.right.gear_ratio, params.left.gear_ratio)
        self.max_substep_s = float(max_substep_s)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        self.time_s = 0.0
        self.reset(Pose(0.0, 0.0, 0.0))

    def _discrete(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Φ, Γ) over h/2: z⁺ = Φ z + Γ u, and ν's output row; cached per substep."""
        key = round(h, 15)
        if key not in self._cache:
            m = np.zeros((7, 7))
            m[:5, :5] = self._a
            m[:5, 5:] = self._b
            e = scipy.linalg.expm(m * (0.5 * h))
            self._cache[key] = (e[:5, :5].copy(), e[:5, 5:].copy(), self._c_nu, self._c_omega)
        return self._cache[key]

    def reset(self, pose: Pose) -> None:
        self._z = np.zeros(5)
        self._z[4] = float(pose.theta_rad)
        self._x = float(pose.x_m)
        self._y = float(pose.y_m)
        self._u = np.zeros(2)
        self.time_s = 0.0

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        lim = self.supply_v
        self._u = np.clip(np.array([u_right_v, u_left_v], dtype=float), -lim, lim)
        return float(self._u[0]), float(self._u[1])

    def advance(self, duration_s: float) -> None:
        if not duration_s > 0.0:
            raise ParameterError(f"duration must be > 0 s, got {duration_s!r}")
        n = max(1, math.ceil(duration_s / self.max_substep_s - 1e-9))
        h = duration_s / n
        phi, gam, c_nu, _ = self._discrete(h)
        gu = gam @ self._u
        z = self._z
        x, y = self._x, self._y
        v0 = float(c_nu @ z[:4])
        th0 = z[4]
        for _ in range(n):
            zm = phi @ z + gu
            z1 = phi @ zm + gu
            vm = float(c_nu @ zm[:4])
            v1 = float(c_nu @ z1[:4])
            thm, th1 = zm[4], z1[4]
            x += h / 6.0 * (v0 * math.cos(th0) + 4.0 * vm * math.cos(thm) + v1 * math.cos(th1))
            y += h / 6.0 * (v0 * math.sin(th0) + 4.0 * vm * math.sin(thm) + v1 * math.sin(th1))
            z, v0, th0 = z1, v1, th1
        self._z, self._x, self._y = z, x, y
        self.time_s += duration_s

    def read(self) -> Reading:
        z = self._z
        return Reading(self._x, self._y, float(z[4]), float(z[1]) / self._ratio[0],
                       float(z[3]) / self._ratio[1], float(z[0]), float(z[2]))

    def body_velocity(self) -> tuple[float, float]:
        x = self._z[:4]
        return float(self._c_nu @ x), float(self._c_omega @ x)
