"""The MuJoCo twin as a :class:`~ddwmr_twin.plant.Plant`."""

from __future__ import annotations

import math

import mujoco

from ddwmr_twin.actuators import make_actuator
from ddwmr_twin.errors import ParameterError, SimulationError
from ddwmr_twin.mujoco_model import RobotHandles, build_spec, compile_spec
from ddwmr_twin.params import RobotParams
from ddwmr_twin.plant import Pose, Reading

__all__ = ["MujocoPlant"]

_TWO_PI = 2.0 * math.pi


class MujocoPlant:
    """The robot in MuJoCo, driven through an actuator backend by terminal voltage.

    Args:
        params: robot parameters (the model is rebuilt from them through MjSpec).
        timestep_s: physics timestep [s].
        integrator: MuJoCo integrator name (see :data:`ddwmr_twin.mujoco_model.INTEGRATORS`).
        actuator: actuator backend name (``"python"``, ours, or ``"native"``).
    """

    name = "mujoco"

    def __init__(self, params: RobotParams, *, timestep_s: float = 2.5e-4,
                 integrator: str = "implicitfast", actuator: str = "python") -> None:
        self.params = params
        self.actuator = make_actuator(actuator, params)
        spec = build_spec(params, timestep_s=timestep_s, integrator=integrator)
        self.actuator.configure_spec(spec)
        self.spec = spec
        self.model = compile_spec(spec)
        self.data = mujoco.MjData(self.model)
        self.handles = RobotHandles.resolve(self.model)
        self.actuator.bind(self.model, self.data, self.handles)
        self.timestep_s = float(self.model.opt.timestep)
        self._z0 = 0.5 * (params.right.wheel_radius_m + params.left.wheel_radius_m)
        self._theta_prev = 0.0
        self._theta_unwrapped = 0.0
        self.time_s = 0.0
        self.reset(Pose(0.0, 0.0, 0.0))

    def reset(self, pose: Pose) -> None:
        m, d, h = self.model, self.data, self.handles
        mujoco.mj_resetData(m, d)
        q = h.free_qpos
        d.qpos[q:q + 3] = (pose.x_m, pose.y_m, self._z0)
        half = 0.5 * pose.theta_rad
        d.qpos[q + 3:q + 7] = (math.cos(half), 0.0, 0.0, math.sin(half))
        self.actuator.reset()
        mujoco.mj_forward(m, d)
        self._theta_prev = math.remainder(pose.theta_rad, _TWO_PI)
        self._theta_unwrapped = float(pose.theta_rad)
        self.time_s = 0.0

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        return self.actuator.set_voltage(u_right_v, u_left_v)

    def steps_for(self, duration_s: float) -> int:
        """Number of physics steps in ``duration_s``; it must be a whole multiple of dt."""
        n = round(duration_s / self.timestep_s)
        if n < 1 or abs(n * self.timestep_s - duration_s) > 1e-9 * max(1.0, duration_s):
            raise ParameterError(
                f"duration {duration_s!r} s is not a whole number of physics timesteps "
                f"({self.timestep_s:g} s)")
        return n

    def advance(self, duration_s: float) -> None:
        n = self.steps_for(duration_s)
        self.actuator.advance(n)
        self.time_s = float(self.data.time)
        warn = self.data.warning
        for kind in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                     mujoco.mjtWarning.mjWARN_BADQPOS):
            if warn[kind].number:
                raise SimulationError(
                    f"MuJoCo reported {kind.name} (numerical instability) at t = "
                    f"{self.time_s:.4f} s", time_s=self.time_s, state=kind.name)

    def read(self) -> Reading:
        s = self.data.sensordata
        h = self.handles
        pa, qa = h.pos_adr, h.quat_adr
        w, x, y, z = s[qa], s[qa + 1], s[qa + 2], s[qa + 3]
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        step = math.remainder(yaw - self._theta_prev, _TWO_PI)
        self._theta_prev = yaw
        self._theta_unwrapped += step
        i_r, i_l = self.actuator.currents()
        return Reading(float(s[pa]), float(s[pa + 1]), self._theta_unwrapped,
                       float(s[h.wheel_speed_adr[0]]), float(s[h.wheel_speed_adr[1]]), i_r, i_l)

    def body_velocity(self) -> tuple[float, float]:
        s = self.data.sensordata
        h = self.handles
        qa = h.quat_adr
        w, x, y, z = s[qa], s[qa + 1], s[qa + 2], s[qa + 3]
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        c, sn = math.cos(yaw), math.sin(yaw)
        la = h.linvel_adr
        return (float(c * s[la] + sn * s[la + 1]), float(s[h.angvel_adr + 2]))
