"""The paper's analytic model as a :class:`~ddwmr_twin.plants.base.Plant` (the oracle of the twin).

The linear motor + chassis part, eq. (4), the heading θ̇ = ω and the wheel angles
φ̇ = ω_motor / i_G (all linear in the state) are discretised exactly under the held voltage
(matrix exponential of the augmented system); X, Y follow Ẋ = ν cos θ, Ẏ = ν sin θ by
Simpson's rule over each substep, using the exact state at the substep's start, middle and
end (error O(h⁵) per substep).

For the fault layer (:mod:`ddwmr_twin.sim.faults`) it also takes a payload (the matrices are
rebuilt for the new mass and yaw inertia) and an external push: a horizontal force at the
chassis centre of mass and a yaw torque. Under rolling without slip only the force component
along the heading and the yaw moment about the axle midpoint act; the lateral component is
carried by the wheels' no-slip constraint. The push is held over each half substep at the
heading of its start.

With dry friction on the motor shafts (``coulomb_friction_nm`` > 0 on a side) the model is
piecewise linear: each substep is integrated exactly through its stick-slip events by
:class:`~ddwmr_twin.plants.dry_friction.DryFriction` (a stuck wheel stays still until the
torque on it exceeds the friction level), and X, Y by Simpson's rule over each smooth piece
(the push, if any, held over the substep at the heading of its start). Without dry friction
the plant is the linear one above, operation for operation.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import shaft_torque_gain, state_matrices
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.base import Motion, Pose, Reading
from ddwmr_twin.plants.dry_friction import DryFriction, one_blas_thread

__all__ = ["AnalyticPlant"]

_NZ = 7   # [i_R, ω_R, i_L, ω_L, θ, φ_R, φ_L]
_NU = 4   # [u_R, u_L, F_along, T_z]


def _disturbance_gain(params: RobotParams) -> np.ndarray:
    """Motor accelerations [ω̇_R, ω̇_L] per [F_along [N], T_z [N·m]] on the chassis, (2, 2).

    With the external force F along the heading and torque T, m ν̇ = F_R + F_L + F and
    J ω̇ = W (F_R − F_L) + T; through the rolling constraint and the wheel dynamics of
    :mod:`ddwmr_twin.model.linear_model`, M ω̇_m = … + [F/m + W T/J, F/m − W T/J] with
    M = diag(r/i_G) + G diag(J_W/(i_G r)).
    """
    m = params.total_mass_kg
    j = params.total_yaw_inertia_kgm2
    w = params.half_track_m
    sides = (params.right, params.left)
    alpha, beta = 1.0 / m + w * w / j, 1.0 / m - w * w / j
    g = np.array([[alpha, beta], [beta, alpha]])
    a_kin = np.array([s.wheel_radius_m / s.gear_ratio for s in sides])
    d = np.array([s.wheel_inertia_kgm2 / (s.gear_ratio * s.wheel_radius_m) for s in sides])
    mass = np.diag(a_kin) + g @ np.diag(d)
    e = np.array([[1.0 / m, w / j], [1.0 / m, -w / j]])
    return np.linalg.solve(mass, e)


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
        self.max_substep_s = float(max_substep_s)
        self._params0 = params
        self._set_matrices(params)
        self.time_s = 0.0
        self.reset(Pose(0.0, 0.0, 0.0))

    def _set_matrices(self, params: RobotParams) -> None:
        self.params = params
        self.supply_v = float(params.supply_voltage_v)
        a, b, c = state_matrices(params)
        self._a = np.zeros((_NZ, _NZ))
        self._a[:4, :4] = a
        self._a[4, :4] = c[1]           # θ̇ = ω
        self._a[5, 1] = 1.0 / params.right.gear_ratio   # φ̇_R = ω_R / i_G
        self._a[6, 3] = 1.0 / params.left.gear_ratio
        self._b = np.zeros((_NZ, _NU))
        self._b[:4, :2] = b
        dist = _disturbance_gain(params)
        self._b[1, 2:] = dist[0]
        self._b[3, 2:] = dist[1]
        self._c_nu = c[0].copy()
        self._c_omega = c[1].copy()
        self._ratio = (params.right.gear_ratio, params.left.gear_ratio)
        self._com = float(params.com_offset_m)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        tau = (params.right.coulomb_friction_nm, params.left.coulomb_friction_nm)
        self._dry: DryFriction | None = None
        if tau[0] > 0.0 or tau[1] > 0.0:
            f = np.zeros((_NZ, 2))
            gain = shaft_torque_gain(params)
            f[1], f[3] = gain[0], gain[1]
            self._dry = DryFriction(self._a, self._b, f, (1, 3), (float(tau[0]), float(tau[1])))
        self._mode: tuple[int, int] | None = None

    def _discrete(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Φ, Γ_u, Γ_d) over h/2: z⁺ = Φ z + Γ_u u + Γ_d [F_along, T_z]; cached per h."""
        key = round(h, 15)
        if key not in self._cache:
            n = _NZ + _NU
            m = np.zeros((n, n))
            m[:_NZ, :_NZ] = self._a
            m[:_NZ, _NZ:] = self._b
            e = scipy.linalg.expm(m * (0.5 * h))
            self._cache[key] = (e[:_NZ, :_NZ].copy(), e[:_NZ, _NZ:_NZ + 2].copy(),
                                e[:_NZ, _NZ + 2:].copy())
        return self._cache[key]

    def reset(self, pose: Pose) -> None:
        if self.params is not self._params0:      # undo payloads
            self._set_matrices(self._params0)
        self._z = np.zeros(_NZ)
        self._z[4] = float(pose.theta_rad)
        self._x = float(pose.x_m)
        self._y = float(pose.y_m)
        self._u = np.zeros(2)
        self._wrench = (0.0, 0.0, 0.0)
        self._mode = None
        self.time_s = 0.0

    def set_motion(self, motion: Motion) -> None:
        """Currents and motor speeds (wheel speed × gear ratio) set; pose and wheel angles
        kept (the chassis velocity follows from the motor speeds: this plant rolls without
        slip, so a ``chassis_velocity`` of ``motion`` plays no part)."""
        z = self._z
        z[0] = float(motion.current_right_a)
        z[1] = float(motion.wheel_speed_right_rad_s) * self._ratio[0]
        z[2] = float(motion.current_left_a)
        z[3] = float(motion.wheel_speed_left_rad_s) * self._ratio[1]
        self._mode = None

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        lim = self.supply_v
        self._u = np.clip(np.array([u_right_v, u_left_v], dtype=float), -lim, lim)
        return float(self._u[0]), float(self._u[1])

    def advance(self, duration_s: float) -> None:
        if not duration_s > 0.0:
            raise ParameterError(f"duration must be > 0 s, got {duration_s!r}")
        n = max(1, math.ceil(duration_s / self.max_substep_s - 1e-9))
        h = duration_s / n
        if self._dry is not None:
            with one_blas_thread():
                self._advance_dry(n, h)
            self.time_s += duration_s
            return
        phi, gam, gam_d = self._discrete(h)
        gu = gam @ self._u
        pushed = self._wrench != (0.0, 0.0, 0.0)
        c_nu = self._c_nu
        z = self._z
        x, y = self._x, self._y
        v0 = float(c_nu @ z[:4])
        th0 = z[4]
        for _ in range(n):
            if pushed:
                zm = phi @ z + gu + gam_d @ self._generalised_force(th0)
                z1 = phi @ zm + gu + gam_d @ self._generalised_force(zm[4])
            else:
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

    def _advance_dry(self, n: int, h: float) -> None:
        """``n`` substeps of ``h`` [s] through their stick-slip events (module docstring)."""
        dry = self._dry
        assert dry is not None
        c_nu = self._c_nu
        z = self._z
        x, y = self._x, self._y
        pushed = self._wrench != (0.0, 0.0, 0.0)
        zero = np.zeros(2)
        for _ in range(n):
            v = np.concatenate([self._u, self._generalised_force(z[4]) if pushed else zero])
            z_next, self._mode, pieces = dry.advance(z, v, h, self._mode)
            for z0, dt, mode in pieces:
                whole = dt == h
                zm = dry.propagate(mode, z0, v, 0.5 * dt, cache=whole)
                z1 = dry.propagate(mode, z0, v, dt, cache=whole)
                v0, vm, v1 = float(c_nu @ z0[:4]), float(c_nu @ zm[:4]), float(c_nu @ z1[:4])
                th0, thm, th1 = z0[4], zm[4], z1[4]
                x += dt / 6.0 * (v0 * math.cos(th0) + 4.0 * vm * math.cos(thm)
                                 + v1 * math.cos(th1))
                y += dt / 6.0 * (v0 * math.sin(th0) + 4.0 * vm * math.sin(thm)
                                 + v1 * math.sin(th1))
            z = z_next
        self._z, self._x, self._y = z, x, y

    def _generalised_force(self, theta: float) -> np.ndarray:
        """[F_along [N], T_z about the axle midpoint [N·m]] of the held push at heading θ."""
        fx, fy, tz = self._wrench
        c, s = math.cos(theta), math.sin(theta)
        along = c * fx + s * fy
        lateral = -s * fx + c * fy
        return np.array([along, tz + self._com * lateral])

    def read(self) -> Reading:
        z = self._z
        return Reading(self._x, self._y, float(z[4]), float(z[1]) / self._ratio[0],
                       float(z[3]) / self._ratio[1], float(z[0]), float(z[2]))

    def body_velocity(self) -> tuple[float, float]:
        x = self._z[:4]
        return float(self._c_nu @ x), float(self._c_omega @ x)

    # ------------------------------------------------------ for the sensor and fault layers

    def wheel_angles(self) -> tuple[float, float]:
        """Angles of the (right, left) wheels [rad], the exact integral of the wheel speeds
        (0 at reset)."""
        return float(self._z[5]), float(self._z[6])

    def set_external_wrench(self, force_x_n: float, force_y_n: float,
                            torque_z_nm: float = 0.0) -> None:
        """Hold a horizontal force [N] (world frame) at the chassis centre of mass
        (``com_offset_m`` ahead of the axle) and a yaw torque [N·m] until changed."""
        self._wrench = (float(force_x_n), float(force_y_n), float(torque_z_nm))

    def add_payload(self, mass_kg: float, offset_m: tuple[float, float, float]) -> None:
        """Add a point mass ``mass_kg`` [kg] at ``offset_m`` [m] (chassis frame, from the axle
        midpoint): m_B += mass, J_Z += mass·(x² + y²); the centre-of-mass shift is outside
        the model (it assumes the centre of mass on the axle). State kept."""
        p = self.params
        ox, oy = float(offset_m[0]), float(offset_m[1])
        new = dataclasses.replace(
            p, chassis_mass_kg=p.chassis_mass_kg + float(mass_kg),
            chassis_yaw_inertia_kgm2=p.chassis_yaw_inertia_kgm2
            + float(mass_kg) * (ox * ox + oy * oy))
        self._set_matrices(new)
