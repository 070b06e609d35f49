"""Many runs of one scenario stepped together: physics in C, the control loop in NumPy.

The runs of a study share one scenario and one controller design; only the plant differs.
:func:`run_batch` steps them on one batch of MuJoCo plants
(:class:`~ddwmr_twin.plants.mujoco.batch.MujocoBatch`: one plant per run, the DC motors as
the ``ddwmr.dcmotor`` actuator plugin, all in one :class:`mujoco.batch.Batch`) a control
period at a time, with the controller evaluated for all runs at once
(:class:`~ddwmr_twin.controllers.batched.BatchedCascaded`). No Python runs per physics step
or per run within a tick.

Each run is :func:`ddwmr_twin.sim.loop.run` operation for operation: the batch of plants
gives each run its per-run plant's readings bit for bit, the batched controller its scalar
controller's voltages, and the loop's checks are the per-run loop's own predicates
(:mod:`ddwmr_twin.sim.divergence`) over every run at once, so every result equals the
per-run one bit for bit (wall time aside). A run that fails any check (a non-finite or
runaway state, a voltage that is not finite; in the plants, a MuJoCo warning or error, a
tilted chassis) or whose wheel slides (the per-run plant then steps finely,
:mod:`ddwmr_twin.plants.mujoco.stepping`) leaves the batch at once and is reported as
``None``: the caller reruns it alone through the per-run loop, which gives its exact outcome
and message (a check here that is stricter than the per-run loop's costs time, never a wrong
result).

:func:`unsupported_reason` says which scenarios this covers: the MuJoCo plant with the plugin
actuator, ideal sensors, no faults, and an open-loop profile or the paper's controller; the
others run one at a time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ddwmr_twin.controllers import registry
from ddwmr_twin.controllers.batched import BatchedCascaded, supports
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.mujoco.plugin.library import plugin_available
from ddwmr_twin.sim import loop
from ddwmr_twin.sim.divergence import body_ok, reading_ok, voltages_ok
from ddwmr_twin.sim.faults.schedule import faults_of
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario, physics_timestep_s
from ddwmr_twin.sim.sensors import config_of
from ddwmr_twin.sim.store import TickStore

if TYPE_CHECKING:  # pragma: no cover - for editors; imported where first needed (mujoco)
    from ddwmr_twin.plants.mujoco.batch import MujocoBatch

__all__ = ["unsupported_reason", "run_batch", "ROW_FLOATS"]

ROW_FLOATS = 15
"""Values stored per control tick and run (the per-run loop's 15: reading, ν, ω, ν_ref,
ω_ref, voltages, wheel slip)."""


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
    from ddwmr_twin.plants.mujoco.batch import MujocoBatch  # lazy: mujoco

    why = unsupported_reason(scenario)
    if why is not None:
        raise ValueError(f"these runs cannot be batched: {why}")
    t0 = time.perf_counter()
    cfg = scenario.plant
    plist = [scenario.params if p is None else p for p in params]
    step = physics_timestep_s(scenario.controller.period_s, cfg.timestep_s)
    plants = MujocoBatch(plist, timestep_s=step, integrator=cfg.integrator,
                         pose=scenario.initial_pose, robot=scenario.robot, threads=threads)
    ts = scenario.controller.period_s
    n = round(scenario.duration_s / ts)
    steps = plants.steps_for(ts)
    controller = None
    nominal = registry.design_params(scenario)
    info: dict[str, Any] = {}
    if scenario.mode == "tracking":
        scalar, resolved = registry.build(scenario, nominal=nominal, latency_periods=0)
        if not supports(scalar):     # pragma: no cover - the paper's controller always is
            raise ValueError("the controller cannot be batched")
        info["controller"] = {"type": resolved.type, "class": resolved.cls.__qualname__,
                              "source": resolved.source}
        controller = BatchedCascaded(scalar, len(plist))
    info["actuator"] = "plugin"
    info["fine_periods"] = 0            # a run whose wheel slides leaves the batch
    rows = _simulate(scenario, plants, controller, n, ts, steps, on_tick)
    wall = (time.perf_counter() - t0) / len(plist)
    timestep, failed = plants.timestep_s, plants.failed.copy()
    plants.close()
    del plants
    for i, p in enumerate(params):
        if failed[i]:
            yield None
            continue
        store = TickStore.filled(rows[:, :, i])
        yield loop._result(scenario, _Plant(timestep), store, n, ts, wall, nominal, p,
                           dict(info), ())


def _simulate(scenario: Scenario, plants: MujocoBatch, controller: BatchedCascaded | None, n: int,
              ts: float, steps: int, on_tick: Callable[[int, int], None] | None
              ) -> np.ndarray:
    """The control loop of :func:`ddwmr_twin.sim.loop.run` for every run at once, on the
    batch of plants ``plants`` (a :class:`~ddwmr_twin.plants.mujoco.batch.MujocoBatch`,
    whose ``failed`` says afterwards which runs left it).

    Returns the rows, shape (n+1, ROW_FLOATS, nsim) (those of a run that left: garbage).
    """
    nsim = plants.nsim
    rows = np.empty((n + 1, ROW_FLOATS, nsim))
    nan = np.full(nsim, math.nan)
    # the loop's own per-run state (the plants and the controller keep theirs)
    state = {"nu_ref": nan, "om_ref": nan, "u_r": np.zeros(nsim), "u_l": np.zeros(nsim)}
    report = max(1, n // 100)
    isfinite = np.isfinite

    def leave(keep: np.ndarray, obs: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
        """Keep only the runs ``keep`` (a mask over the runs that were in the batch) in the
        loop's and the controller's state; returns this tick's ``obs`` of those runs."""
        if controller is not None:
            controller.select(keep)
        for key, val in state.items():
            state[key] = val[keep]
        return tuple(a[keep] for a in obs)

    with np.errstate(all="ignore"):
        for k in range(n + 1):
            if plants.size == 0:
                break
            t = k * ts
            obs = plants.observe()
            ok = reading_ok(*obs[:7], isfinite=isfinite)
            if not ok.all():     # the per-run loop raises SimulationError: rerun alone
                plants.drop(~ok)
                obs = leave(ok, obs)
                if plants.size == 0:
                    break
            x, y, theta, ws_r, ws_l, i_r, i_l, v, w, slip_r, slip_l = obs
            if k < n:
                if controller is not None:
                    u_r, u_l = controller.update(t, x, y, theta, ws_r, ws_l, i_r, i_l)
                    state["nu_ref"], state["om_ref"] = controller.nu_ref, controller.omega_ref
                    ok = voltages_ok(u_r, u_l, isfinite=isfinite)
                    if not ok.all():    # the per-run loop raises ControllerError: rerun alone
                        plants.drop(~ok)
                        obs = leave(ok, obs)
                        u_r, u_l = u_r[ok], u_l[ok]
                        x, y, theta, ws_r, ws_l, i_r, i_l, v, w, slip_r, slip_l = obs
                        if plants.size == 0:
                            break
                else:
                    v0, v1 = loop._profile_voltage(scenario, t)
                    u_r = np.full(plants.size, float(v0))
                    u_l = np.full(plants.size, float(v1))
                state["u_r"], state["u_l"] = plants.set_voltage(u_r, u_l)
            cols_out = (x, y, theta, ws_r, ws_l, i_r, i_l, v, w, state["nu_ref"],
                        state["om_ref"], state["u_r"], state["u_l"], slip_r, slip_l)
            r, every = rows[k], plants.index
            if every is None:
                for j, col in enumerate(cols_out):
                    r[j] = col
            else:
                for j, col in enumerate(cols_out):
                    r[j, every] = col
            ok = body_ok(v, w)
            if not ok.all():
                plants.drop(~ok)
                leave(ok, ())
            if k < n and plants.size:
                ok = plants.advance(steps)
                if not ok.all():
                    leave(ok, ())
            if on_tick is not None and (k % report == 0 or k == n):
                on_tick(k, n)
    return rows
