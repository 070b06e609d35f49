"""Many MuJoCo plants stepped together: one :class:`mujoco.batch.Batch` over their models.

:class:`MujocoBatch` is the batched study's plant (:mod:`ddwmr_twin.sim.batch_loop` runs the
control loop on it): one :class:`~ddwmr_twin.plants.mujoco.plant.MujocoPlant` per run (its
model compiled from the run's parameters, the DC motors as the ``ddwmr.dcmotor`` actuator
plugin), all in one ``mujoco.batch.Batch`` over those per-run models, stepped a control
period at a time (``mj_step`` × nstep per run, in C, on ``threads`` threads, ending with the
sensors of the new state as the per-run plant does: ``stage=mjSTAGE_VEL``,
:mod:`ddwmr_twin.plants.mujoco.stepping`). No Python runs per physics step or per run within
a period.

Each run is its :class:`MujocoPlant` operation for operation: MuJoCo's batch is bit-identical
to one MjData per run (its state rows carry the warm start and the plugin's currents), and the
reading (heading unwrapped as :meth:`MujocoPlant.observe`), the body velocity, the wheel slip
and the supply clip repeat the plant's code elementwise (Python's own ``math`` per element,
:func:`~ddwmr_twin.model.elementwise.math_map`), so every value equals the per-run plant's
bit for bit. The checks are the per-run plant's own predicates
(:func:`~ddwmr_twin.plants.mujoco.checks.upright`,
:func:`~ddwmr_twin.plants.mujoco.checks.unstable`,
:func:`~ddwmr_twin.plants.mujoco.stepping.rolls`) over every run at once. A run that fails
one (a MuJoCo warning of instability or a MuJoCo error, a tilted chassis) or whose wheel
slides (the per-run plant then steps finely, which a batch cannot) *leaves the batch*: it is
marked in :attr:`MujocoBatch.failed` and is no longer stepped, so that the caller reruns it
alone on the per-run plant, which gives its exact outcome and message.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ddwmr_twin.model.elementwise import math_map
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.base import Pose
from ddwmr_twin.plants.mujoco.checks import unstable, upright
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.plants.mujoco.stepping import SLIDE_SPEED_M_S, VEL_STAGE, rolls

__all__ = ["MujocoBatch"]

_TWO_PI = 2.0 * math.pi


class MujocoBatch:
    """The MuJoCo plants of ``params`` (one run each), reset to ``pose``, stepped together.

    Args:
        params: each run's robot parameters.
        timestep_s: physics timestep [s] (all runs).
        integrator: MuJoCo integrator name.
        pose: the initial pose of every run.
        robot: a user's robot (as :class:`MujocoPlant`); ``None``: the paper's.
        threads: threads of the MuJoCo batch (1: this thread only).

    Raises:
        ValueError: the plugin actuator is not available (the batch steps only it).

    The methods act on the runs still in the batch (:attr:`index`), in run order; a mask
    ``keep`` (or ``bad``) is over those runs.
    """

    def __init__(self, params: Sequence[RobotParams], *, timestep_s: float, integrator: str,
                 pose: Pose, robot: object | None = None, threads: int = 1) -> None:
        plants = [MujocoPlant(p, timestep_s=timestep_s, integrator=integrator,
                              actuator="plugin", robot=robot) for p in params]
        for p in plants:
            p.reset(pose)
        if any(p.actuator.name != "plugin" for p in plants):
            raise ValueError("the plugin actuator is not available")
        first = plants[0]
        self.timestep_s = first.timestep_s
        # persistent: one MjData per run (no state copies, each plugin instance parses its
        # model's config once)
        batch = mjbatch.Batch(first.model, nsim=len(plants), nthread=max(1, int(threads)),
                              persistent=True)
        batch.set_models([p.model for p in plants])
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        for i, p in enumerate(plants):
            mujoco.mj_getState(p.model, p.data, batch.state[i], spec)
        self._plants, self._batch = plants, batch
        self.nsim = batch.nsim
        h = first.handles
        self._sd, self._ps = batch.bind("sensordata"), batch.bind("plugin_state")
        self._ctrl, self._qpos, self._warn = batch.bind("ctrl"), batch.bind("qpos"), batch.warning
        batch.forward()    # the derived fields at the initial state, as the plant's reset does
        self._st = [int(first.model.plugin_stateadr[first.model.actuator_plugin[a]])
                    for a in h.actuator]
        self._act = h.actuator
        pa, qa, la, aa = h.pos_adr, h.quat_adr, h.linvel_adr, h.angvel_adr
        # sensor columns: x, y, quaternion (4), wheel speeds (2), linear velocity x, y, yaw rate
        self._cols = np.array([pa, pa + 1, qa, qa + 1, qa + 2, qa + 3, *h.wheel_speed_adr,
                               la, la + 1, aa + 2])
        # per wheel (right, left): angular velocity x, y and linear velocity x, y of its body
        self._wcols = np.array([a + i for side in range(2)
                                for a in (h.wheel_angvel_adr[side], h.wheel_linvel_adr[side])
                                for i in (0, 1)])
        self._tilt = h.free_qpos + 4        # x, y of the chassis quaternion
        radii = np.array([[p.right.wheel_radius_m, p.left.wheel_radius_m] for p in params])
        self._state = {
            "radii": radii,
            "supply": np.array([float(p.supply_voltage_v) for p in params]),
            "theta_prev": np.full(self.nsim, math.remainder(pose.theta_rad, _TWO_PI)),
            "theta": np.full(self.nsim, float(pose.theta_rad)),
        }
        self.ids = np.arange(self.nsim, dtype=np.int32)
        """The runs still in the batch (indices into ``params``), in order."""
        self.index: np.ndarray | None = None
        """The runs still in the batch as an index for arrays over all runs; ``None``: all of
        them (slices, not copies)."""
        self.failed = np.zeros(self.nsim, dtype=bool)
        """Which runs left the batch (failed a check or slid; rerun them alone)."""

    @property
    def size(self) -> int:
        """Runs still in the batch."""
        return int(self.ids.size)

    def steps_for(self, duration_s: float) -> int:
        """:meth:`MujocoPlant.steps_for`: physics steps in ``duration_s`` [s]."""
        return self._plants[0].steps_for(duration_s)

    def close(self) -> None:
        """Free the MuJoCo models and data and the views into them (the batch cannot be
        observed or stepped after; :attr:`failed` stays)."""
        for name in ("_sd", "_ps", "_ctrl", "_qpos", "_warn", "_batch", "_plants"):
            self.__dict__.pop(name, None)

    def drop(self, bad: np.ndarray) -> None:
        """Take the runs ``bad`` (a mask over the runs in the batch) out of it."""
        keep = ~bad
        self.failed[self.ids[bad]] = True
        self.ids = self.ids[keep]
        self.index = None if self.ids.size == self.nsim else self.ids
        for key, val in self._state.items():
            self._state[key] = val[keep]

    def _rows(self, array: np.ndarray) -> np.ndarray:
        return array if self.index is None else array[self.index]

    def observe(self) -> tuple[np.ndarray, ...]:
        """:meth:`MujocoPlant.observe` of every run in the batch: (x, y [m], θ [rad] unwrapped,
        wheel speeds right, left [rad/s], currents right, left [A], ν [m/s], ω [rad/s], slip
        right, left [m/s]), each shape (runs,). Updates the heading's unwrapping, as the
        plant's call does."""
        x, y, qw, qx, qy, qz, ws_r, ws_l, vx, vy, w = self._rows(self._sd)[:, self._cols].T
        i_r, i_l = self._rows(self._ps)[:, self._st].T
        s = self._state
        # the heading of the chassis quaternion, unwrapped
        yaw = math_map(math.atan2, 2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        theta = s["theta"] + _remainder(yaw - s["theta_prev"])
        s["theta"], s["theta_prev"] = theta, yaw
        v = math_map(math.cos, yaw) * vx + math_map(math.sin, yaw) * vy
        rwx, rwy, rvx, rvy, lwx, lwy, lvx, lvy = self._rows(self._sd)[:, self._wcols].T
        rr, rl = s["radii"][:, 0], s["radii"][:, 1]
        slip_r = math_map(math.hypot, rvx - rr * rwy, rvy + rr * rwx)
        slip_l = math_map(math.hypot, lvx - rl * lwy, lvy + rl * lwx)
        return x, y, theta, ws_r, ws_l, i_r, i_l, v, w, slip_r, slip_l

    def set_voltage(self, u_r: np.ndarray, u_l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hold terminal voltages [V] (shape (runs,)), each clipped to its own plant's supply
        as :meth:`MujocoPlant.set_voltage` does; returns the applied voltages."""
        sup = self._state["supply"]
        u_r = np.where(u_r < -sup, -sup, np.where(u_r > sup, sup, u_r))
        u_l = np.where(u_l < -sup, -sup, np.where(u_l > sup, sup, u_l))
        act_r, act_l = self._act
        if self.index is None:
            self._ctrl[:, act_r] = u_r
            self._ctrl[:, act_l] = u_l
        else:
            self._ctrl[self.index, act_r] = u_r
            self._ctrl[self.index, act_l] = u_l
        return u_r, u_l

    def advance(self, nstep: int) -> np.ndarray:
        """Step every run ``nstep`` physics steps under its held voltages (one control period),
        then check it as :meth:`MujocoPlant.advance` does. A run whose drive wheel slides at
        the start leaves the batch unstepped; one that MuJoCo reports unstable or in error,
        or whose chassis tipped over, leaves it after. Returns the mask of the runs that stay,
        over the runs that were in the batch before the call."""
        before = self.ids
        sd, rad = self._rows(self._sd), self._state["radii"]
        rwx, rwy, rvx, rvy, lwx, lwy, lvx, lvy = sd[:, self._wcols].T
        limit2 = SLIDE_SPEED_M_S ** 2
        bad = ~(rolls(rvx, rvy, rwx, rwy, rad[:, 0], limit2)
                & rolls(lvx, lvy, lwx, lwy, rad[:, 1], limit2))
        if bad.any():
            self.drop(bad)
        if self.ids.size:
            try:
                self._batch.step(self.index, nstep=nstep, stage=VEL_STAGE)
            except mjbatch.SimulationError as exc:    # MuJoCo raised in some runs
                self.drop(np.isin(self.ids, np.asarray(exc.ids)))
            if self._warn[:, :, 1].any():      # any warning: look for the instabilities
                bad = unstable(self._rows(self._warn)[:, :, 1])
                if bad.any():
                    self.drop(bad)
            q = self._rows(self._qpos)
            bad = ~upright(q[:, self._tilt], q[:, self._tilt + 1])
            if bad.any():
                self.drop(bad)
        return np.isin(before, self.ids)


def _remainder(d: np.ndarray) -> np.ndarray:
    """``math.remainder(d, 2π)`` elementwise: ``d`` itself where |d| <= π (what the IEEE
    remainder gives there, exactly), ``math.remainder`` for the rest (a heading wrap, NaN)."""
    wide = ~(np.abs(d) <= math.pi)
    if wide.any():
        d = d.copy()
        idx = np.flatnonzero(wide)
        d[idx] = [math.remainder(v, _TWO_PI) if math.isfinite(v) else math.nan
                  for v in d[idx].tolist()]
    return d
