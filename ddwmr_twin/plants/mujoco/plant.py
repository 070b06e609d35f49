"""The MuJoCo twin as a :class:`~ddwmr_twin.plants.base.Plant`.

Besides the :class:`~ddwmr_twin.plants.base.Plant` interface it offers what the sensor chain and
the fault layer need (:mod:`ddwmr_twin.sim.sensors`, :mod:`ddwmr_twin.sim.faults`): the wheel hinge
angles (for encoder counts), a payload added at run time, an external wrench on the chassis,
and hooks that edit the MjSpec before compilation (a low-friction floor patch).

Divergence is caught at the end of every :meth:`MujocoPlant.advance` (one control period):
MuJoCo's instability warnings and a chassis tipped over raise
:class:`~ddwmr_twin.errors.SimulationError` (:mod:`~ddwmr_twin.plants.mujoco.checks`). A period
that starts with a drive wheel sliding is stepped finely
(:mod:`~ddwmr_twin.plants.mujoco.stepping`).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable, Sequence
from functools import partial

import mujoco
import numpy as np

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.names import DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.base import Motion, Pose, Reading, start_velocity
from ddwmr_twin.plants.mujoco.actuators import make_actuator
from ddwmr_twin.plants.mujoco.checks import (
    COS_TIP,
    TIP_OVER_TILT_RAD,
    clear_last_warning,
    install_warning_handler,
    raise_if_failed,
    stage_timers_off,
    unstable,
)
from ddwmr_twin.plants.mujoco.model import PAPER_NAMES, RobotHandles, build_spec, compile_spec
from ddwmr_twin.plants.mujoco.readout import sensor_reader
from ddwmr_twin.plants.mujoco.rest import heading_quat, rest_offsets, vertical_rate
from ddwmr_twin.plants.mujoco.stepping import (
    SLIDE_SPEED_M_S,
    VEL_STAGE,
    fine_plan,
    sliding_now,
    whole_plan,
)

__all__ = ["MujocoPlant", "SpecEdit", "TIP_OVER_TILT_RAD", "CONTACT_GEOMS"]

_TWO_PI = 2.0 * math.pi

SpecEdit = Callable[[mujoco.MjSpec], None]
"""A function that edits the robot's MjSpec before compilation (e.g. adds a floor patch)."""

CONTACT_GEOMS: tuple[tuple[str, tuple[str, ...]], ...] = PAPER_NAMES.contacts
"""The paper robot's contact geoms watched by :meth:`MujocoPlant.capture`: (name in the
trace, MJCF geom names); the wheels first, in the order (right, left). A user's robot has its
own (``plant.names.contacts``)."""


_new_tuple = tuple.__new__
"""``_new_tuple(Reading, values)``: a Reading without the NamedTuple's Python-level __new__."""


class MujocoPlant:
    """The robot in MuJoCo, driven through an actuator backend by terminal voltage.

    Args:
        params: robot parameters (the model is rebuilt from them through MjSpec).
        timestep_s: physics timestep [s].
        integrator: MuJoCo integrator name (see :data:`ddwmr_twin.plants.mujoco.model.INTEGRATORS`).
        actuator: actuator backend name: ``"plugin"`` (ours, the MuJoCo actuator plugin; the
            Python layer where it cannot be built), ``"python"`` (ours, in Python) or
            ``"native"`` (MuJoCo's dcmotor). ``self.actuator.name`` is the one in use.
        spec_edits: functions applied to the MjSpec after the actuator layer configured it
            and before compilation (e.g. :mod:`ddwmr_twin.sim.faults` adds floor patches).
        robot: a user's robot (:class:`~ddwmr_twin.plants.mujoco.robot.records.RobotModel`):
            its own MJCF file with ``params`` written in; ``None``: ``models/ddwmr.xml``.
    """

    name = "mujoco"

    def __init__(self, params: RobotParams, *, timestep_s: float = DEFAULT_TIMESTEP_S,
                 integrator: str = DEFAULT_INTEGRATOR, actuator: str = "plugin",
                 spec_edits: Sequence[SpecEdit] = (), robot: object | None = None) -> None:
        install_warning_handler()
        stage_timers_off()
        self.params = params
        self.robot = robot
        self.names = PAPER_NAMES
        floor_z = 0.0
        if robot is not None:
            from ddwmr_twin.plants.mujoco.robot.build import build_robot_spec, names_of

            self.names, floor_z = names_of(robot), robot.floor_z_m  # type: ignore[arg-type]
        self.actuator = make_actuator(actuator, params, actuator_names=self.names.actuators)
        kinds = dict(timestep_s=timestep_s, integrator=integrator,
                     wheel_actuators=self.actuator.wheel_actuators)
        spec = build_spec(params, **kinds) if robot is None else \
            build_robot_spec(robot, params, **kinds)[0]  # type: ignore[arg-type]
        self.actuator.configure_spec(spec)
        for edit in spec_edits:
            edit(spec)
        self.spec = spec
        self.model = compile_spec(spec)
        self.data = mujoco.MjData(self.model)
        self.handles = RobotHandles.resolve(self.model, self.names)
        self.actuator.bind(self.model, self.data, self.handles)
        self._advance = self.actuator.advance
        self._tilt_adr = self.handles.free_qpos + 4      # x, y of the chassis quaternion
        checked = getattr(self.actuator, "checked_period", None)
        # the plugin steps a period and checks it in one C call; the others in Python
        self._period = checked() if checked is not None else None
        self.set_voltage = self.actuator.set_voltage      # the hot path: no extra frame
        # live views, looked up once; the memoryviews read as Python ints and floats
        self._qpos = memoryview(self.data.qpos)
        self._sensordata = self.data.sensordata
        self._sensors = sensor_reader(self.handles, self._sensordata)
        self.timestep_s = float(self.model.opt.timestep)
        self._plans: dict[tuple[float, bool], tuple[int, float]] = {}
        h = self.handles
        self._wheel_adr = (h.wheel_angvel_adr[0], h.wheel_linvel_adr[0], h.wheel_angvel_adr[1],
                           h.wheel_linvel_adr[1])
        radii = (params.right.wheel_radius_m, params.left.wheel_radius_m)
        self._slide = (radii[0], radii[1], SLIDE_SPEED_M_S ** 2)
        self._c_slide = ((ctypes.c_int * 4)(*self._wheel_adr), (ctypes.c_double * 3)(*self._slide))
        self._c_cos_tip = ctypes.c_double(COS_TIP)
        self._sliding = False
        self._dt_now = self.timestep_s
        self.fine_periods = 0
        """Control periods stepped finely because a wheel slid (since the last reset)."""
        self._z0 = floor_z + 0.5 * (params.right.wheel_radius_m + params.left.wheel_radius_m)
        # a reset places the robot at rest on its contacts (static equilibrium)
        self._rest_z, self._rest_tilt = rest_offsets(self.model, self.handles, self._z0)
        self._theta_prev = 0.0
        self._theta_unwrapped = 0.0
        self._mass0 = self._inertial()
        self._wheel_radii = (params.right.wheel_radius_m, params.left.wheel_radius_m)
        self.time_s = 0.0
        self.reset(Pose(0.0, 0.0, 0.0))

    def reset(self, pose: Pose) -> None:
        """Place the robot at ``pose`` at rest on its contacts (the chassis height and tilt of
        static equilibrium, :mod:`~ddwmr_twin.plants.mujoco.rest`), currents zero, time 0."""
        m, d, h = self.model, self.data, self.handles
        clear_last_warning()
        self._restore_inertial()
        mujoco.mj_resetData(m, d)
        q = h.free_qpos
        d.qpos[q:q + 3] = (pose.x_m, pose.y_m, self._rest_z)
        d.qpos[q + 3:q + 7] = heading_quat(pose.theta_rad, self._rest_tilt)
        self.actuator.reset()
        m.opt.timestep = self._dt_now = self.timestep_s
        mujoco.mj_forward(m, d)
        self._sliding = self._sliding_now()
        self.fine_periods = 0
        self._theta_prev = math.remainder(pose.theta_rad, _TWO_PI)
        self._theta_unwrapped = float(pose.theta_rad)
        self.time_s = 0.0

    def set_motion(self, motion: Motion) -> None:
        """After :meth:`reset`: the wheel hinges at ``motion``'s speeds, the chassis at its
        velocity (:func:`~ddwmr_twin.plants.base.start_velocity`: ``chassis_velocity`` or
        rolling without slip with this robot's radii and half-track; ``qvel`` of the free
        joint, linear in the world frame, angular in the chassis frame), the armature
        currents set in the motor layer; then ``mj_forward``. The contacts start at their
        rest penetration (the chassis height and tilt :meth:`reset` gave it)."""
        m, d, h = self.model, self.data, self.handles
        nu, lat, om = start_velocity(motion, radius_m=self._wheel_radii,
                                     half_track_m=self.params.half_track_m)
        q = h.free_qpos
        w, _, _, z = d.qpos[q + 3:q + 7]
        yaw = 2.0 * math.atan2(z, w)           # exact for yaw · (the rest tilt)
        v = h.free_dof
        c, s = math.cos(yaw), math.sin(yaw)
        d.qvel[v:v + 6] = (nu * c - lat * s, nu * s + lat * c, 0.0,
                           *vertical_rate(d.qpos[q + 3:q + 7], om))
        jr, jl = h.wheel_dof
        d.qvel[jr] = float(motion.wheel_speed_right_rad_s)
        d.qvel[jl] = float(motion.wheel_speed_left_rad_s)
        self.actuator.set_currents(float(motion.current_right_a), float(motion.current_left_a))
        mujoco.mj_forward(m, d)
        self._sliding = self._sliding_now()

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
        """Integrate ``duration_s`` [s]; SimulationError on MuJoCo instability or tip-over.
        A period that starts with a drive wheel sliding is stepped finely (:mod:`stepping`);
        a duration that is not a whole number of timesteps at the largest step not above the
        timestep that divides it."""
        sliding = self._sliding
        plan = self._plans.get((duration_s, sliding))
        if plan is None:
            plan = self._plans[(duration_s, sliding)] = self._plan(duration_s, sliding)
        n, dt, call = plan
        if dt != self._dt_now:
            self.model.opt.timestep = self._dt_now = dt
        if sliding:
            self.fine_periods += 1
        t_start = self.time_s
        if call is not None:
            rc = call()
            self.time_s = self.data.time
            self._sliding = rc == 4
            if rc & 3:
                self._failed(t_start, duration_s)
            return
        self._advance(n)
        self.time_s = self.data.time
        self._failed(t_start, duration_s)
        self._sliding = self._sliding_now()

    def _plan(self, duration_s: float, sliding: bool) -> tuple[int, float, Callable | None]:
        """(steps, step [s], the plugin's C call for the period with its arguments bound)."""
        n, dt = fine_plan(duration_s, self.timestep_s) if sliding else \
            whole_plan(duration_s, self.timestep_s)
        call = None if self._period is None else partial(
            self._period, n, self._tilt_adr, self._c_cos_tip, *self._c_slide)
        return n, dt, call

    def _sliding_now(self) -> bool:
        return sliding_now(self._sensordata, self._wheel_adr, self._slide[:2], self._slide[2])

    def _failed(self, t_start: float, duration_s: float) -> None:
        t_end = t_start + duration_s
        if unstable(self.data.warning.number):
            self.time_s = t_end    # MuJoCo reset the data: its time is 0
        raise_if_failed(self.model, self.data, t_start=t_start, t_end=t_end,
                        tilt_adr=self._tilt_adr)

    def read(self) -> Reading:
        return self.observe()[0]

    def observe(self) -> tuple[Reading, float, float, float, float]:
        """:meth:`read`, :meth:`body_velocity` and :meth:`wheel_slip` of this instant in one
        call, from one copy of the sensor data (the simulation loop's hot path, ~1 µs):
        (reading, ν [m/s], ω [rad/s], slip right, slip left [m/s])."""
        (px, py, qw, qx, qy, qz, vx, vy, wz, ws_r, ws_l,
         rwx, rwy, rvx, rvy, lwx, lwy, lvx, lvy) = self._sensors()
        # the heading of the chassis quaternion (model.yaw_of, inlined), unwrapped
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        theta = self._theta_unwrapped + math.remainder(yaw - self._theta_prev, _TWO_PI)
        self._theta_prev = yaw
        self._theta_unwrapped = theta
        i_r, i_l = self.actuator.currents()
        rr, rl = self._wheel_radii
        return (_new_tuple(Reading, (px, py, theta, ws_r, ws_l, i_r, i_l)),
                math.cos(yaw) * vx + math.sin(yaw) * vy, wz,
                math.hypot(rvx - rr * rwy, rvy + rr * rwx),
                math.hypot(lvx - rl * lwy, lvy + rl * lwx))

    def body_velocity(self) -> tuple[float, float]:
        _, v, w, _, _ = self._velocities()
        return v, w

    def wheel_slip(self) -> tuple[float, float]:
        """Sliding speed of each drive wheel's contact point, (right, left) [m/s].

        From MuJoCo's own state: the wheel body's velocity (its ``frameangvel`` and
        ``framelinvel`` sensors at the wheel centre, world frame, as ``mj_objectVelocity``)
        carried to its contact point, the point one wheel radius below the wheel centre
        on the flat floor: v + ω × (0, 0, −r). Its horizontal magnitude is the speed at which
        the tyre slides over the floor, longitudinal and lateral together: the body's speed at
        the contact point minus the wheel-implied r·φ̇ along the wheel, plus any sideways
        skid. 0 for rolling without slip (here ≈ 1–4 mm/s from the soft contact). Like
        :meth:`read` and :meth:`body_velocity`, it is the state at this instant (the backends
        end every period with the new state's sensors, :mod:`~ddwmr_twin.plants.mujoco.stepping`).
        """
        _, _, _, slip_r, slip_l = self._velocities()
        return slip_r, slip_l

    def _velocities(self) -> tuple[float, float, float, float, float]:
        """(yaw [rad], ν [m/s], ω [rad/s], slip right, slip left [m/s]) as in :meth:`observe`,
        without touching the heading's unwrapping."""
        (_, _, qw, qx, qy, qz, vx, vy, wz, _, _,
         rwx, rwy, rvx, rvy, lwx, lwy, lvx, lvy) = self._sensors()
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        rr, rl = self._wheel_radii
        return (yaw, math.cos(yaw) * vx + math.sin(yaw) * vy, wz,
                math.hypot(rvx - rr * rwy, rvy + rr * rwx),
                math.hypot(lvx - rl * lwy, lvy + rl * lwx))

    # ------------------------------------------------------------ MuJoCo's own state

    def trace_layout(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """Names of the rows :meth:`capture` returns: (bodies except the world, in MuJoCo's
        order; contacts, see :data:`CONTACT_GEOMS`)."""
        m = self.model
        bodies = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
                       for b in range(1, m.nbody))
        return bodies, tuple(name for name, _ in self.names.contacts)

    def _contact_handles(self) -> tuple[dict[int, int], tuple[int, int], list[bool]]:
        m = self.model
        slots = {}
        for k, (_, geoms) in enumerate(self.names.contacts):
            for geom in geoms:
                g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
                if g < 0:
                    raise ParameterError(f"the robot model has no contact geom named {geom!r}")
                slots[g] = k
        wheel_bodies = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b)
                             for b in self.names.wheel_bodies)
        robot = (np.asarray(m.geom_bodyid) != 0).tolist()   # geoms on the robot, not world
        return slots, wheel_bodies, robot  # type: ignore[return-value]

    def capture(self) -> tuple[np.ndarray, ...]:
        """MuJoCo's own state now, without changing it: the body poses, wheel angles and
        contacts of the state at this instant, where :meth:`read` takes the pose from too (the
        position stage the last period ended with), and the contact forces of MuJoCo's
        constraint solve at this state under the motor torques held until now (the force
        stages are run here, ``mj_forwardSkip`` from the velocity stage; the next step
        recomputes them under its own voltages, so the run is unchanged bit for bit).

        Returns:
            ``(xpos, xquat, wheel_angles, contact_point, contact_force, normal_force,
            slip_velocity)``: body frame origins (B, 3) [m] and orientations (B, 4) (w, x, y,
            z) of the bodies of :meth:`trace_layout`; the (right, left) hinge angles (2,)
            [rad] from ``qpos``; per contact geom of :data:`CONTACT_GEOMS` its contact point
            (C, 3) [m] (NaN if it touches nothing), the total force on it from what it
            touches (C, 3) [N] (``mj_contactForce``, rotated to the world frame) and the
            normal part (C,) [N]; per wheel the tangential velocity of its material point at
            the contact (2, 3) [m/s] (NaN if off the floor). New arrays.
        """
        bodies, contacts = self.trace_layout()
        b, c = len(bodies), len(contacts)
        out = (np.empty((1, b, 3)), np.empty((1, b, 4)), np.empty((1, 2)), np.empty((1, c, 3)),
               np.empty((1, c, 3)), np.empty((1, c)), np.empty((1, 2, 3)))
        self.capture_into(out, 0)
        return tuple(a[0] for a in out)

    def capture_into(self, out: Sequence[np.ndarray], row: int) -> None:
        """:meth:`capture` written into row ``row`` of the arrays ``out`` (the seven of
        :meth:`capture`, each with a leading row axis): the form the simulation loop uses,
        ~25 µs per call (plain floats: numpy costs ~1 µs per operation on 3-vectors)."""
        m, d = self.model, self.data
        if not hasattr(self, "_contacts"):
            self._contacts = self._contact_handles()
            self._f6 = np.zeros(6)
            self._v6 = np.zeros(6)
        slots, wheel_bodies, robot = self._contacts
        mujoco.mj_forwardSkip(m, d, VEL_STAGE, 1)      # the contact forces at this state
        n_c = len(self.names.contacts)
        # per contact geom: force x, y, z; normal force; Σ fn·point x, y, z; normal x, y, z
        acc = [[0.0] * 10 for _ in range(n_c)]
        f6 = self._f6
        ncon = int(d.ncon)
        if ncon:
            con = d.contact
            geoms = con.geom[:ncon].tolist()
            frames = con.frame[:ncon].tolist()
            where = con.pos[:ncon].tolist()
            for i in range(ncon):
                g1, g2 = geoms[i]
                if g2 in slots and not robot[g1]:
                    k, sign = slots[g2], 1.0      # the force acts on geom2 along the normal
                elif g1 in slots and not robot[g2]:
                    k, sign = slots[g1], -1.0
                else:
                    continue
                mujoco.mj_contactForce(m, d, i, f6)
                fn, f1, f2 = f6[:3].tolist()
                # rows of the frame: normal (geom1 → geom2), tangent 1, tangent 2
                n0, n1, n2, s0, s1, s2, t0, t1, t2 = frames[i]
                px, py, pz = where[i]
                a = acc[k]
                a[0] += sign * (fn * n0 + f1 * s0 + f2 * t0)
                a[1] += sign * (fn * n1 + f1 * s1 + f2 * t1)
                a[2] += sign * (fn * n2 + f1 * s2 + f2 * t2)
                a[3] += fn
                a[4] += fn * px
                a[5] += fn * py
                a[6] += fn * pz
                a[7], a[8], a[9] = sign * n0, sign * n1, sign * n2
        nan = math.nan
        points = []
        for a in acc:
            fn = a[3]
            points.append((a[4] / fn, a[5] / fn, a[6] / fn) if fn > 0.0 else (nan, nan, nan))
        slips = [(nan, nan, nan), (nan, nan, nan)]
        v6 = self._v6
        xpos = d.xpos
        for k, body in enumerate(wheel_bodies):
            if not acc[k][3] > 0.0:
                continue
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, v6, 0)
            wx, wy, wz, vx, vy, vz = v6.tolist()      # angular, linear (world frame)
            cx, cy, cz = xpos[body].tolist()
            px, py, pz = points[k]
            rx, ry, rz = px - cx, py - cy, pz - cz    # wheel centre → contact point
            vx += wy * rz - wz * ry
            vy += wz * rx - wx * rz
            vz += wx * ry - wy * rx
            nx, ny, nz = acc[k][7:10]
            vn = vx * nx + vy * ny + vz * nz
            slips[k] = (vx - vn * nx, vy - vn * ny, vz - vn * nz)
        o_pos, o_quat, o_wheel, o_point, o_force, o_normal, o_slip = out
        o_pos[row] = xpos[1:]
        o_quat[row] = d.xquat[1:]
        jr, jl = self.handles.wheel_qpos
        o_wheel[row] = (d.qpos[jr], d.qpos[jl])
        o_point[row] = points
        o_force[row] = [a[:3] for a in acc]
        o_normal[row] = [a[3] for a in acc]
        o_slip[row] = slips

    # ------------------------------------------------------ for the sensor and fault layers

    def wheel_angles(self) -> tuple[float, float]:
        """Angles of the (right, left) wheel hinges relative to the chassis [rad]
        (unbounded: they accumulate over turns; 0 at reset)."""
        q = self.data.qpos
        jr, jl = self.handles.wheel_qpos
        return float(q[jr]), float(q[jl])

    def set_external_wrench(self, force_x_n: float, force_y_n: float,
                            torque_z_nm: float = 0.0) -> None:
        """Hold a horizontal force [N] (world frame) at the chassis centre of mass and a yaw
        torque [N·m] on the chassis (``data.xfrc_applied``) until changed; zeros remove it."""
        self.data.xfrc_applied[self.handles.chassis_body] = (
            float(force_x_n), float(force_y_n), 0.0, 0.0, 0.0, float(torque_z_nm))

    def add_payload(self, mass_kg: float, offset_m: tuple[float, float, float]) -> None:
        """Rigidly add a point mass ``mass_kg`` [kg] to the chassis at ``offset_m`` [m] (chassis
        frame: x forward from the axle midpoint, y left, z up from the wheel-centre height).

        The chassis mass, centre of mass and inertia tensor (parallel-axis theorem, principal
        axes re-derived) are changed in the compiled model; the derived constants are
        recomputed with ``mj_setConst`` (which overwrites qpos, so the integration state is
        saved and restored around it). Velocities are kept (the payload moves with the robot).
        """
        m = self.model
        b = self.handles.chassis_body
        m0 = float(m.body_mass[b])
        c0 = np.array(m.body_ipos[b], dtype=float)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.array(m.body_iquat[b], dtype=float))
        r0 = rot.reshape(3, 3)
        i0 = r0 @ np.diag(np.array(m.body_inertia[b], dtype=float)) @ r0.T
        mp = float(mass_kg)
        p = np.array(offset_m, dtype=float)
        m1 = m0 + mp
        c1 = (m0 * c0 + mp * p) / m1

        def shift(mass: float, r: np.ndarray) -> np.ndarray:
            return mass * (float(r @ r) * np.eye(3) - np.outer(r, r))

        i1 = i0 + shift(m0, c0 - c1) + shift(mp, p - c1)
        vals, vecs = np.linalg.eigh(0.5 * (i1 + i1.T))
        if np.linalg.det(vecs) < 0.0:
            vecs[:, 2] = -vecs[:, 2]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, vecs.ravel())
        m.body_mass[b] = m1
        m.body_ipos[b] = c1
        m.body_iquat[b] = quat
        m.body_inertia[b] = vals
        self._set_const()

    def _inertial(self) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        m, b = self.model, self.handles.chassis_body
        return (float(m.body_mass[b]), m.body_ipos[b].copy(), m.body_iquat[b].copy(),
                m.body_inertia[b].copy())

    def _restore_inertial(self) -> None:
        """Undo payloads (reset puts the robot back to its parameters)."""
        m, b = self.model, self.handles.chassis_body
        mass, ipos, iquat, inertia = self._mass0
        if (m.body_mass[b] == mass and np.array_equal(m.body_ipos[b], ipos)
                and np.array_equal(m.body_iquat[b], iquat)
                and np.array_equal(m.body_inertia[b], inertia)):
            return
        m.body_mass[b], m.body_ipos[b], m.body_iquat[b], m.body_inertia[b] = \
            mass, ipos, iquat, inertia
        self._set_const()

    def _set_const(self) -> None:
        m, d = self.model, self.data
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        mujoco.mj_setConst(m, d)
        mujoco.mj_setState(m, d, state, spec)
        mujoco.mj_forward(m, d)
