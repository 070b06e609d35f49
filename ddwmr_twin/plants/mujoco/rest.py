"""The robot at rest on its contacts: the chassis height, roll and pitch of static equilibrium.

Placed with the wheels and the caster just touching the floor (zero penetration), the robot
sinks into MuJoCo's soft contacts under its weight (≈ 0.03 mm) and pitches toward the caster
(≈ 1e-4 rad) within a few contact time constants: a start-up transient that is an artefact
of the placement, and one each timestep resolves differently (at 2 ms the wheels jerk in the
first control period: 27 % of the peak wheel speed of a 1 V step). :func:`rest_offsets`
solves the static equilibrium instead: the height, roll and pitch at which MuJoCo's inverse
dynamics at zero velocity and acceleration (``mj_inverse``: the soft contacts' forces
against gravity) leaves no force on the chassis, by Newton's method with a finite-difference
Jacobian (3 unknowns; 3–4 iterations, about 15 ``mj_inverse`` calls). Where it does not
converge to a small tilt (a robot that cannot stand on its contacts, e.g. one with the centre
of mass on the axle and a single caster), the touching placement is kept.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ddwmr_twin.plants.mujoco.model import RobotHandles

__all__ = ["rest_offsets", "level_quat", "heading_quat", "vertical_rate", "MAX_ITERATIONS"]

MAX_ITERATIONS = 12
"""Newton iterations before the equilibrium is given up (it converges in 3–4)."""
_STEP = 1e-7          # finite-difference step of the Jacobian [m, rad]
_MAX_TILT_RAD = 0.1   # an equilibrium tilted more than this is not a robot at rest
_TOL = 1e-9           # residual force / weight at convergence

level_quat = (1.0, 0.0, 0.0, 0.0)
"""No tilt (w, x, y, z)."""


def _tilt(roll: float, pitch: float) -> np.ndarray:
    """Roll about the chassis x axis, then pitch about its y axis, as a quaternion (w, x, y, z)."""
    qr, qp, out = np.empty(4), np.empty(4), np.empty(4)
    mujoco.mju_axisAngle2Quat(qr, np.array([1.0, 0.0, 0.0]), roll)
    mujoco.mju_axisAngle2Quat(qp, np.array([0.0, 1.0, 0.0]), pitch)
    mujoco.mju_mulQuat(out, qr, qp)
    return out


def rest_offsets(model: mujoco.MjModel, handles: RobotHandles,
                 z_touch_m: float) -> tuple[float, tuple[float, float, float, float]]:
    """(chassis height [m], tilt quaternion (w, x, y, z) at heading 0) of the robot at rest
    on the floor; ``(z_touch_m, level_quat)`` where no equilibrium is found (module
    docstring). The model is not changed; a scratch MjData is used."""
    data = mujoco.MjData(model)
    q, v = handles.free_qpos, handles.free_dof
    weight = float(np.sum(model.body_mass)) * float(np.linalg.norm(model.opt.gravity))
    if not weight > 0.0:
        return z_touch_m, level_quat

    def residual(x: np.ndarray) -> np.ndarray:
        mujoco.mj_resetData(model, data)
        data.qpos[q + 2] = x[0]
        data.qpos[q + 3:q + 7] = _tilt(x[1], x[2])
        mujoco.mj_inverse(model, data)
        return np.array(data.qfrc_inverse[v + 2:v + 5])   # force z, torques about x, y

    x = np.array([z_touch_m - 2e-5 * z_touch_m, 0.0, 0.0])   # all contacts pressed a little
    for _ in range(MAX_ITERATIONS):
        r = residual(x)
        if not np.all(np.isfinite(r)):
            break
        if np.max(np.abs(r)) <= _TOL * weight:
            if abs(x[1]) <= _MAX_TILT_RAD and abs(x[2]) <= _MAX_TILT_RAD:
                w, qx, qy, qz = (float(c) for c in _tilt(x[1], x[2]))
                return float(x[0]), (w, qx, qy, qz)
            break
        jac = np.empty((3, 3))
        for j in range(3):
            xj = x.copy()
            xj[j] += _STEP
            jac[:, j] = (residual(xj) - r) / _STEP
        try:
            x = x - np.linalg.solve(jac, r)
        except np.linalg.LinAlgError:
            break
        if not (np.all(np.isfinite(x)) and abs(x[1]) <= math.pi and abs(x[2]) <= math.pi):
            break
    return z_touch_m, level_quat


def heading_quat(theta_rad: float, tilt: tuple[float, float, float, float]) -> np.ndarray:
    """The chassis orientation (w, x, y, z) at heading ``theta_rad`` [rad] with the rest
    ``tilt`` of :func:`rest_offsets`: the yaw about the vertical, then the tilt."""
    half = 0.5 * theta_rad
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.array([math.cos(half), 0.0, 0.0, math.sin(half)]),
                       np.array(tilt))
    return out


def vertical_rate(quat, omega_rad_s: float) -> np.ndarray:
    """A yaw rate ``omega_rad_s`` [rad/s] about the world's vertical as the angular velocity
    in the chassis frame of orientation ``quat`` (w, x, y, z): the free joint's qvel[3:6]."""
    conj, local = np.empty(4), np.empty(3)
    mujoco.mju_negQuat(conj, np.asarray(quat, dtype=float))
    mujoco.mju_rotVecQuat(local, np.array([0.0, 0.0, float(omega_rad_s)]), conj)
    return local
