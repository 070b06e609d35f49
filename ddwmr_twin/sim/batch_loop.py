"""Many runs of one scenario stepped together: physics in C, the control loop in NumPy.

The runs of a study share one scenario and one controller design; only the plant differs.
:func:`run_batch` builds one :class:`~ddwmr_twin.plants.mujoco.plant.MujocoPlant` per run
(its model compiled from the run's parameters, the DC motors as the ``ddwmr.dcmotor``
actuator plugin), puts them in one :class:`mujoco.batch.Batch` over those per-run models and
steps it a control period at a time (``mj_step`` × nstep per run, in C, on ``threads``
threads, ending with the sensors of the new state as the per-run plant does:
``stage=mjSTAGE_VEL``, :mod:`ddwmr_twin.plants.mujoco.stepping`), with the controller
evaluated for all runs at once (:class:`~ddwmr_twin.controllers.batched.BatchedCascaded`).
No Python runs per physics step or per run within a tick.

Each run is :func:`ddwmr_twin.sim.loop.run` operation for operation: MuJoCo's batch is bit-
identical to one MjData per run (its state rows carry the warm start and the plugin's
currents), and the reading (heading unwrapped as ``MujocoPlant.read``), the body velocity, the
wheel slip (from the wheels' velocity sensors), the supply clip, the controller and the
divergence checks repeat the per-run code elementwise, so every result equals the per-run one
bit for bit (wall time aside). A run that fails any check (a non-finite or runaway state, a
voltage that is not finite, a MuJoCo warning or error, a tilted chassis) or whose wheel
slides (the per-run plant then steps finely, :mod:`ddwmr_twin.plants.mujoco.stepping`)
leaves the batch at once and is reported as ``None``: the caller reruns it alone through the
per-run loop, which gives its exact outcome and message (a check here that is stricter than
the per-run loop's costs time, never a wrong result).

:func:`unsupported_reason` says which scenarios this covers: the MuJoCo plant with the plugin
actuator, ideal sensors, no faults, and an open-loop profile or the paper's controller; the
others run one at a time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ddwmr_twin.controllers import registry
from ddwmr_twin.controllers.batched import BatchedCascaded, math_map, supports
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.mujoco.plant import TIP_OVER_TILT_RAD, MujocoPlant
from ddwmr_twin.plants.mujoco.plugin.library import plugin_available
from ddwmr_twin.plants.mujoco.stepping import SLIDE_SPEED_M_S, VEL_STAGE
from ddwmr_twin.sim import loop
from ddwmr_twin.sim.faults.schedule import faults_of
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario, physics_timestep_s
from ddwmr_twin.sim.sensors import config_of
from ddwmr_twin.sim.store import TickStore

__all__ = ["unsupported_reason", "run_batch", "ROW_FLOATS"]

ROW_FLOATS = 15
"""Values stored per control tick and run (the per-run loop's 15: reading, ν, ω, ν_ref,
ω_ref, voltages, wheel slip)."""

_TWO_PI = 2.0 * math.pi
_COS_TIP = math.cos(TIP_OVER_TILT_RAD)
_INSTABILITY = [int(k) for k in (mujoco.mjtWarning.mjWARN_BADQACC,
                                 mujoco.mjtWarning.mjWARN_BADQVEL,
                                 mujoco.mjtWarning.mjWARN_BADQPOS,
                                 mujoco.mjtWarning.mjWARN_BADCTRL)]


def unsupported_reason(scenario: Scenario, *, plant: str | None = None) -> str | None:
    """Why the runs of ``scenario`` cannot be batched (``None``: they can)."""
    kind = plant or scenario.plant.type
    if kind != "mujoco":
        return f"the {kind} plant runs one run at a time"
    if scenario.plant.actuator != "plugin":
        return f"actuator {scenario.plant.actuator!r} runs one run at a time"
    if not config_of(scenario).is_ideal:
        return "a sensor chain runs one run at a time"
    if faults_of(scenario):
        return "faults run one run at a time"
    if scenario.params.input_delay_s > 0.0:
        return "an input delay runs one run at a time"
    if scenario.mode == "tracking":
        if scenario.controller.type != "paper":
            return f"controller {scenario.controller.type!r} runs one run at a time"
    elif scenario.mode != "open_loop":
        return f"mode {scenario.mode!r} runs one run at a time"
    ok, why = plugin_available()
    return None if ok else why


class _Plant:
    """What :func:`ddwmr_twin.sim.loop` reads of a plant to build a result."""

    name = "mujoco"

    def __init__(self, timestep_s: float) -> None:
        self.timestep_s = timestep_s


def run_batch(scenario: Scenario, params: Sequence[RobotParams | None], *, threads: int = 1,
              on_tick: Callable[[int, int], None] | None = None
              ) -> Iterator[SimulationResult | None]:
    """Simulate ``scenario`` once per entry of ``params`` (``None``: the scenario's own
    parameters), all together; yields each run's result in that order, ``None`` for a run
    that failed a check (rerun it alone with :func:`ddwmr_twin.sim.loop.run`).

    Args:
        scenario: a scenario :func:`unsupported_reason` accepts.
        params: the plants' parameters, one entry per run.
        threads: threads of the MuJoCo batch (1: this thread only).
        on_tick: called as ``on_tick(k, n)`` after control tick k of n, every ~1 % of the run.

    The results are yielded one by one (each is built when asked for), so the caller can
    keep its summary and drop the result.
    """
    why = unsupported_reason(scenario)
    if why is not None:
        raise ValueError(f"these runs cannot be batched: {why}")
    t0 = time.perf_counter()
    cfg = scenario.plant
    plist = [scenario.params if p is None else p for p in params]
    step = physics_timestep_s(scenario.controller.period_s, cfg.timestep_s)
    plants = [MujocoPlant(p, timestep_s=step, integrator=cfg.integrator,
                          actuator="plugin", robot=scenario.robot) for p in plist]
    for p in plants:
        p.reset(scenario.initial_pose)
    first = plants[0]
    if any(p.actuator.name != "plugin" for p in plants):   # pragma: no cover - checked above
        raise ValueError("the plugin actuator is not available")
    # persistent: one MjData per run (no state copies, each plugin instance parses its
    # model's config once)
    batch = mjbatch.Batch(first.model, nsim=len(plants), nthread=max(1, int(threads)),
                          persistent=True)
    batch.set_models([p.model for p in plants])
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    for i, p in enumerate(plants):
        mujoco.mj_getState(p.model, p.data, batch.state[i], spec)
    ts = scenario.controller.period_s
    n = round(scenario.duration_s / ts)
    steps = first.steps_for(ts)
    controller = None
    nominal = registry.design_params(scenario)
    info: dict[str, Any] = {}
    if scenario.mode == "tracking":
        scalar, resolved = registry.build(scenario, nominal=nominal, latency_periods=0)
        if not supports(scalar):     # pragma: no cover - the paper's controller always is
            raise ValueError("the controller cannot be batched")
        info["controller"] = {"type": resolved.type, "class": resolved.cls.__qualname__,
                              "source": resolved.source}
        controller = BatchedCascaded(scalar, len(plants))
    info["actuator"] = "plugin"
    info["fine_periods"] = 0            # a run whose wheel slides leaves the batch
    rows, failed = _simulate(scenario, batch, first, plist, controller, n, ts, steps, on_tick)
    wall = (time.perf_counter() - t0) / len(plants)
    timestep = first.timestep_s
    del plants, batch
    for i, p in enumerate(params):
        if failed[i]:
            yield None
            continue
        store = TickStore.filled(rows[:, :, i])
        yield loop._result(scenario, _Plant(timestep), store, n, ts, wall, nominal, p,
                           dict(info), ())


def _simulate(scenario: Scenario, batch: mjbatch.Batch, plant: MujocoPlant,
              params: Sequence[RobotParams], controller: BatchedCascaded | None, n: int,
              ts: float, steps: int, on_tick: Callable[[int, int], None] | None
              ) -> tuple[np.ndarray, np.ndarray]:
    """The control loop of :func:`ddwmr_twin.sim.loop.run` for every run at once.

    Returns the rows, shape (n+1, ROW_FLOATS, nsim), and which runs failed a check.
    """
    nsim = batch.nsim
    h = plant.handles
    sd, ps = batch.bind("sensordata"), batch.bind("plugin_state")
    ctrl, qpos, warn = batch.bind("ctrl"), batch.bind("qpos"), batch.warning
    batch.forward()      # the derived fields at the initial state, as the plant's reset does
    st = [int(plant.model.plugin_stateadr[plant.model.actuator_plugin[a]]) for a in h.actuator]
    act_r, act_l = h.actuator
    pa, qa, la, aa = h.pos_adr, h.quat_adr, h.linvel_adr, h.angvel_adr
    # sensor columns: x, y, quaternion (4), wheel speeds (2), linear velocity x, y, yaw rate
    cols = np.array([pa, pa + 1, qa, qa + 1, qa + 2, qa + 3, *h.wheel_speed_adr, la, la + 1,
                     aa + 2])
    # per wheel (right, left): angular velocity x, y and linear velocity x, y of its body
    wcols = np.array([a + i for side in range(2)
                      for a in (h.wheel_angvel_adr[side], h.wheel_linvel_adr[side])
                      for i in (0, 1)])
    radii = np.array([[p.right.wheel_radius_m, p.left.wheel_radius_m] for p in params])
    tilt = h.free_qpos + 3
    supply = np.array([float(p.supply_voltage_v) for p in params])
    pose = scenario.initial_pose
    theta_prev = np.full(nsim, math.remainder(pose.theta_rad, _TWO_PI))
    theta = np.full(nsim, float(pose.theta_rad))
    lim = loop.RUNAWAY_WHEEL_SPEED_RAD_S
    vlim, wlim = loop.RUNAWAY_SPEED_M_S, loop.RUNAWAY_YAW_RATE_RAD_S
    rows = np.empty((n + 1, ROW_FLOATS, nsim))
    failed = np.zeros(nsim, dtype=bool)
    ids = np.arange(nsim, dtype=np.int32)       # the runs still in the batch
    every = None                                # None: all of them (slices, not copies)
    nan = np.full(nsim, math.nan)
    nu_ref, om_ref = nan, nan
    u_r = u_l = np.zeros(nsim)
    report = max(1, n // 100)
    state = {"theta": theta, "theta_prev": theta_prev, "supply": supply, "radii": radii,
             "nu_ref": nu_ref, "om_ref": om_ref, "u_r": u_r, "u_l": u_l}

    def drop(bad: np.ndarray) -> None:
        """Take the runs ``bad`` (a mask over the runs in the batch) out of it."""
        nonlocal ids, every
        keep = ~bad
        failed[ids[bad]] = True
        ids = ids[keep]
        every = None if ids.size == nsim else ids
        if controller is not None:
            controller.select(keep)
        for key, val in state.items():
            state[key] = val[keep]

    with np.errstate(all="ignore"):
        for k in range(n + 1):
            if ids.size == 0:
                break
            t = k * ts
            sv = (sd[:, cols] if every is None else sd[every][:, cols]).T
            cur = (ps[:, st] if every is None else ps[every][:, st]).T
            x, y, qw, qx, qy, qz, ws_r, ws_l, vx, vy, w = sv
            # the reading (MujocoPlant.read): heading from the quaternion, unwrapped
            yaw = math_map(math.atan2, 2.0 * (qw * qz + qx * qy),
                           1.0 - 2.0 * (qy * qy + qz * qz))
            theta = state["theta"] + _remainder(yaw - state["theta_prev"])
            state["theta"], state["theta_prev"] = theta, yaw
            # |v| <= lim is the per-run loop's -lim <= v <= lim (NaN fails both)
            bad = ~((np.maximum(np.abs(ws_r), np.abs(ws_l)) <= lim)
                    & np.isfinite(x + y + theta + cur[0] + cur[1]))
            if bad.any():    # the per-run loop raises SimulationError: rerun alone
                drop(bad)
                sv, cur, yaw, theta = _rest(sv, cur, yaw, theta, ~bad)
                x, y, qw, qx, qy, qz, ws_r, ws_l, vx, vy, w = sv
                if ids.size == 0:
                    break
            if k < n:
                if controller is not None:
                    u_r, u_l = controller.update(t, x, y, theta, ws_r, ws_l, cur[0], cur[1])
                    state["nu_ref"], state["om_ref"] = controller.nu_ref, controller.omega_ref
                    bad = ~(np.isfinite(u_r) & np.isfinite(u_l))
                    if bad.any():    # the per-run loop raises ControllerError: rerun alone
                        keep = ~bad
                        drop(bad)
                        sv, cur, yaw, theta = _rest(sv, cur, yaw, theta, keep)
                        u_r, u_l = u_r[keep], u_l[keep]
                        x, y, qw, qx, qy, qz, ws_r, ws_l, vx, vy, w = sv
                        if ids.size == 0:
                            break
                else:
                    v0, v1 = loop._profile_voltage(scenario, t)
                    u_r = np.full(ids.size, float(v0))
                    u_l = np.full(ids.size, float(v1))
                sup = state["supply"]     # MujocoPlant.set_voltage: the supply clip
                u_r = np.where(u_r < -sup, -sup, np.where(u_r > sup, sup, u_r))
                u_l = np.where(u_l < -sup, -sup, np.where(u_l > sup, sup, u_l))
                state["u_r"], state["u_l"] = u_r, u_l
                if every is None:
                    ctrl[:, act_r] = u_r
                    ctrl[:, act_l] = u_l
                else:
                    ctrl[every, act_r] = u_r
                    ctrl[every, act_l] = u_l
            # MujocoPlant.body_velocity, from the same sensor data
            v = math_map(math.cos, yaw) * vx + math_map(math.sin, yaw) * vy
            bad = ~((np.abs(v) <= vlim) & (np.abs(w) <= wlim))
            slip_r, slip_l = _slip(sd, every, wcols, state["radii"])
            cols_out = (x, y, theta, ws_r, ws_l, cur[0], cur[1], v, w, state["nu_ref"],
                        state["om_ref"], state["u_r"], state["u_l"], slip_r, slip_l)
            r = rows[k]
            if every is None:
                for j, col in enumerate(cols_out):
                    r[j] = col
            else:
                for j, col in enumerate(cols_out):
                    r[j, every] = col
            if bad.any():
                drop(bad)
            if k < n and ids.size:
                # a wheel sliding: the per-run plant steps this period finely, a batch cannot
                bad = _sliding(sd, every, wcols, state["radii"])
                if bad.any():
                    drop(bad)
                    if ids.size == 0:
                        break
                try:
                    batch.step(every, nstep=steps, stage=VEL_STAGE)
                except mjbatch.SimulationError as exc:    # MuJoCo raised in some runs
                    drop(np.isin(ids, np.asarray(exc.ids)))
                sel = slice(None) if every is None else every
                if warn[:, :, 1].any():     # any warning: look for the instabilities
                    bad = warn[sel][:, _INSTABILITY, 1].any(axis=1)
                    if bad.any():
                        drop(bad)
                        sel = slice(None) if every is None else every
                qxx, qyy = qpos[sel, tilt + 1], qpos[sel, tilt + 2]
                bad = ~(1.0 - 2.0 * (qxx * qxx + qyy * qyy) >= _COS_TIP)
                if bad.any():
                    drop(bad)
            if on_tick is not None and (k % report == 0 or k == n):
                on_tick(k, n)
    return rows, failed


def _rest(sv: np.ndarray, cur: np.ndarray, yaw: np.ndarray, theta: np.ndarray,
          keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The tick's readings of the runs that stay in the batch."""
    return sv[:, keep], cur[:, keep], yaw[keep], theta[keep]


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


def _sliding(sd: np.ndarray, every: np.ndarray | None, wcols: np.ndarray,
             radii: np.ndarray) -> np.ndarray:
    """Which of the runs ``every`` (``None``: all) have a drive wheel sliding now
    (:func:`~ddwmr_twin.plants.mujoco.stepping.sliding_now`, operation for operation, so that
    the batch and the per-run plant decide alike), shape (runs,) bool."""
    rwx, rwy, rvx, rvy, lwx, lwy, lvx, lvy = (sd[:, wcols] if every is None
                                              else sd[every][:, wcols]).T
    rr, rl = radii[:, 0], radii[:, 1]
    limit2 = SLIDE_SPEED_M_S ** 2
    out = np.zeros(rr.shape, dtype=bool)
    for vx, vy, wx, wy, r in ((rvx, rvy, rwx, rwy, rr), (lvx, lvy, lwx, lwy, rl)):
        dx = vx - r * wy
        dy = vy + r * wx
        out |= ~(dx * dx + dy * dy <= limit2)
    return out


def _slip(sd: np.ndarray, every: np.ndarray | None, wcols: np.ndarray,
          radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`MujocoPlant.wheel_slip` of the runs ``every`` (``None``: all), (right, left),
    each shape (runs,) [m/s]: each wheel body's velocity (its ``frameangvel`` and
    ``framelinvel`` sensors, columns ``wcols`` of the sensor data) carried to its contact
    point, v + ω × (0, 0, −r), operation for operation as the plant does; ``radii`` (runs, 2)
    [m]."""
    rwx, rwy, rvx, rvy, lwx, lwy, lvx, lvy = (sd[:, wcols] if every is None
                                              else sd[every][:, wcols]).T
    rr, rl = radii[:, 0], radii[:, 1]
    return (math_map(math.hypot, rvx - rr * rwy, rvy + rr * rwx),
            math_map(math.hypot, lvx - rl * lwy, lvy + rl * lwx))
