"""One simulation loop for both plants: scenario → (controller → actuator → plant) → result.

The controller runs at ``scenario.controller.rate_hz``; between updates the plant integrates
under the held voltages (the MuJoCo plant at its physics timestep, with the DC-motor layer
updating the currents every step).

With a sensor chain (``[sensors]``, :mod:`ddwmr_twin.sim.sensors`) or faults (``[[faults]]``,
:mod:`ddwmr_twin.sim.faults`) each tick is::

    true reading → divergence check → faults start/end → sensor chain → dropouts
    → controller → latency → weakened drivers → plant voltages → advance one period

and the result keeps the *true* pose, speeds and currents (the metrics are on the truth); the
measured ones the controller saw are in ``result.info["measured"]``. Without either, the same
loop runs with the measured reading equal to the true one.

Divergence (a non-finite or runaway state) is caught at every control tick, so within one
control period; the MuJoCo plant adds its own instability and tip-over checks at the end of
every period. Samples are stored in NumPy blocks (120 bytes per control tick, 176 with a
sensor chain or faults: one hour at 500 Hz holds ≈ 220 MB, resp. 320 MB), not in a Python list
per tick.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ddwmr_twin.controllers import registry
from ddwmr_twin.errors import ControllerError, ScenarioError
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.model.references import heading_of
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.plants.base import Plant, Reading
from ddwmr_twin.sim.divergence import (
    RUNAWAY_SPEED_M_S,
    RUNAWAY_WHEEL_SPEED_RAD_S,
    RUNAWAY_YAW_RATE_RAD_S,
    body_ok,
    check_body,
    check_reading,
    reading_ok,
    voltages_ok,
)
from ddwmr_twin.sim.faults.schedule import FaultSchedule, faults_of
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import PLANTS, Scenario, physics_timestep_s
from ddwmr_twin.sim.sensors import SensorChain, config_of
from ddwmr_twin.sim.store import TickStore, TraceStore, check_capture_rate, make_tracer
from ddwmr_twin.sim.voltage import VoltageSeries

__all__ = ["make_plant", "run", "reference_series", "RUNAWAY_WHEEL_SPEED_RAD_S",
           "RUNAWAY_SPEED_M_S", "RUNAWAY_YAW_RATE_RAD_S"]

_BLOCK = 4096
"""Control ticks between two looks at the observer (its own period when there is one)."""


def make_plant(scenario: Scenario, *, plant: str | None = None,
               params: RobotParams | None = None, spec_edits: Sequence[Any] = ()) -> Plant:
    """The plant of ``scenario`` (or ``plant`` by name), built for ``params``.

    ``spec_edits`` are MjSpec edits for the MuJoCo plant (ignored by the analytic one).
    """
    kind = plant or scenario.plant.type
    if kind not in PLANTS:
        raise ScenarioError(f"plant {kind!r} is unknown; accepted: {', '.join(PLANTS)}")
    p = params if params is not None else scenario.params
    if kind == "analytic":
        return AnalyticPlant(p)
    from ddwmr_twin.plants.mujoco.plant import MujocoPlant  # lazy: mujoco loads on first use

    cfg = scenario.plant
    step = physics_timestep_s(scenario.controller.period_s, cfg.timestep_s)
    return MujocoPlant(p, timestep_s=step, integrator=cfg.integrator,
                       actuator=cfg.actuator, spec_edits=spec_edits, robot=scenario.robot)


def reference_series(scenario: Scenario, t: np.ndarray,
                     theta0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X_ref, Y_ref [m] and θ_ref [rad] at times ``t``; θ_ref is unwrapped and shifted by a
    whole number of turns to lie within π of the robot's initial heading ``theta0``."""
    if scenario.reference is None:
        nan = np.full(t.shape, np.nan)
        return nan, nan.copy(), nan.copy()
    x, y, dx, dy, _, _ = scenario.reference.evaluate(t)
    th = heading_of(dx, dy)
    th = th + 2.0 * math.pi * round((theta0 - th[0]) / (2.0 * math.pi))
    return np.asarray(x, float), np.asarray(y, float), th


def _profile_voltage(scenario: Scenario, t: float) -> tuple[float, float]:
    profile = scenario.voltage_profile
    if isinstance(profile, VoltageSeries):     # an excitation or a logged sequence (ZOH)
        return profile.at(t)
    for seg in profile:
        if t < seg.until_s - 1e-12:
            return seg.voltage_v
    return (0.0, 0.0)


def run(scenario: Scenario, *, plant: str | None = None, params: RobotParams | None = None,
        nominal: RobotParams | None = None, duration_s: float | None = None,
        observer: Callable[[SimulationResult], None] | None = None,
        observer_period_s: float = 0.2, capture_rate_hz: float | None = None,
        time_controller: bool = False) -> SimulationResult:
    """Simulate ``scenario`` and return its :class:`SimulationResult`.

    Args:
        scenario: what to simulate (with its sensor chain and faults, if any).
        plant: override the scenario's plant (``"mujoco"`` or ``"analytic"``).
        params: the plant's parameters (default: the scenario's); e.g. a Monte Carlo sample.
        nominal: the parameters the controller is designed on (default: the scenario's design
            model, ``scenario.controller_params``: a sample in ``params`` leaves it
            unchanged).
        duration_s: override the scenario's duration [s] (whole control periods).
        observer: called while the run goes on, every ``observer_period_s`` of simulated
            time, with the result so far (a growing prefix of the final result, arrays as
            views): the hook of live streaming. Not called when ``None`` (the hot loop then
            flushes in large blocks).
        observer_period_s: simulated time between observer calls [s].
        capture_rate_hz: also keep the MuJoCo plant's own state (every body's pose, the
            wheel angles, contact points and forces, wheel slip) at this rate [Hz], decimated
            from the control rate as the recordings are
            (:func:`~ddwmr_twin.sim.result.capture_indices`), in ``result.trace``; ``None``
            (default) keeps none. Ignored by the analytic plant, which has only its planar
            pose (``trace`` stays ``None``).
        time_controller: measure the wall-clock time of every controller update
            (``result.info["controller_update_s"]``, shape (n,) [s]).

    Raises:
        SimulationError: a non-finite or runaway state (or a MuJoCo instability, a robot
            tipped over), with its time and name.
        ScenarioError: a fault the chosen plant cannot represent.
        ParameterError: a ``capture_rate_hz`` that is not a positive number.
        ScenarioError: a controller type or options that do not resolve.
        ControllerError: the controller raised, or returned voltages that are not two finite
            numbers (named, with the time).
    """
    cfg = scenario.controller
    ts = cfg.period_s
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    n = round(duration / ts) if math.isfinite(duration) else 0
    if n < 1 or abs(n * ts - duration) > 1e-6 * ts * max(1, n):
        raise ScenarioError(f"duration_s = {duration:g} must be a positive whole number of "
                            f"control periods ({ts:g} s)")
    check_capture_rate(capture_rate_hz)
    kind = plant or scenario.plant.type
    p = params if params is not None else scenario.params
    ctrl_params = nominal if nominal is not None else registry.design_params(scenario)
    sensor_cfg = config_of(scenario)
    fault_list = faults_of(scenario)
    schedule = None
    if fault_list:
        schedule = FaultSchedule(fault_list, period_s=ts, plant_kind=kind, params=p)
    plant_obj = make_plant(scenario, plant=plant, params=params,
                           spec_edits=schedule.spec_edits() if schedule else ())
    if p.input_delay_s > 0.0:            # the drive's latency (sim/input_delay.py)
        from ddwmr_twin.sim.input_delay import DelayedInput

        plant_obj = DelayedInput(plant_obj, delay_s=p.input_delay_s, period_s=ts,
                                 supply_v=p.supply_voltage_v)
    controller = None
    info: dict[str, Any] = {}
    if scenario.mode == "tracking":
        controller, resolved = registry.build(scenario, nominal=ctrl_params,
                                              latency_periods=sensor_cfg.latency_periods)
        info["controller"] = {"type": resolved.type, "class": resolved.cls.__qualname__,
                              "source": resolved.source}
        reset = getattr(controller, "reset", None)
        if callable(reset):
            try:
                reset()
            except Exception as exc:
                raise _controller_failed(resolved.type, 0.0, exc) from exc
    plant_obj.reset(scenario.initial_pose)
    if scenario.initial_motion is not None:
        plant_obj.set_motion(scenario.initial_motion)
    chain = None
    if not sensor_cfg.is_ideal:
        chain = SensorChain(sensor_cfg, plant=plant_obj, params=p,
                                        nominal=ctrl_params, period_s=ts,
                                        theta0_rad=scenario.initial_pose.theta_rad)
    if schedule is not None:
        schedule.bind(plant_obj)
    general = chain is not None or schedule is not None
    store = TickStore(n + 1, measured=general)
    tracer = make_tracer(plant_obj, n, capture_rate_hz, cfg.rate_hz)  # rate checked above
    motor = getattr(plant_obj, "actuator", None)
    if motor is not None:                    # the MuJoCo plant: the motor layer that ran
        info["actuator"] = motor.name
    if not sensor_cfg.is_ideal:
        info["sensors"] = sensor_cfg
    if fault_list:
        info["faults"] = fault_list
    block = _BLOCK
    on_flush = None
    if observer is not None:
        block = max(1, round(float(observer_period_s) / ts))

        def on_flush(filled: int) -> None:
            events_so_far = tuple(schedule.events) if schedule is not None else ()
            observer(_result(scenario, plant_obj, store, filled - 1, ts, math.nan, ctrl_params,
                             params, dict(info), events_so_far, tracer))

    timings: list[float] | None = [] if time_controller and controller is not None else None
    t0 = time.perf_counter()
    _loop(scenario, plant_obj, controller, chain, schedule, n, ts, store, block, on_flush,
          tracer, timings)
    wall = time.perf_counter() - t0
    if motor is not None:       # periods the MuJoCo plant stepped finely (a wheel slid)
        info["fine_periods"] = plant_obj.fine_periods  # type: ignore[attr-defined]
    if timings is not None:
        info["controller_update_s"] = np.array(timings, dtype=float)
    events = tuple(schedule.events) if schedule is not None else ()
    return _result(scenario, plant_obj, store, n, ts, wall, ctrl_params, params, info, events,
                   tracer)


def _controller_failed(name: str, t: float, exc: BaseException | None = None,
                       returned: Any = None) -> ControllerError:
    if exc is not None:
        what = f"raised {type(exc).__name__}: {exc}"
    else:
        what = f"returned {returned!r}, expected two finite voltages (u_right_v, u_left_v)"
    return ControllerError(f"controller {name!r} failed at t = {t:.4f} s: {what}",
                           controller=name, time_s=t)


def _inner_refs(controller: Any, name: str, t: float) -> tuple[float, float]:
    """The controller's optional inner references (ν_ref [m/s], ω_ref [rad/s]) as floats."""
    try:
        return float(controller.nu_ref), float(controller.omega_ref)
    except (TypeError, ValueError) as exc:
        raise ControllerError(f"controller {name!r} at t = {t:.4f} s: nu_ref and omega_ref "
                              f"must be numbers [m/s, rad/s]: {exc}", controller=name,
                              time_s=t) from None


def _timed(update: Callable[[float, Reading], Any],
           timings: list[float]) -> Callable[[float, Reading], Any]:
    """``update`` that appends its own wall-clock time [s] to ``timings``."""
    clock, append = time.perf_counter, timings.append

    def timed(t: float, m: Reading) -> Any:
        c0 = clock()
        u = update(t, m)
        append(clock() - c0)
        return u

    return timed


def _loop(scenario: Scenario, plant: Plant, controller: Any | None,
          chain: SensorChain | None, schedule: FaultSchedule | None, n: int, ts: float,
          store: TickStore, block: int = _BLOCK,
          on_flush: Callable[[int], None] | None = None,
          tracer: TraceStore | None = None, timings: list[float] | None = None) -> None:
    """The control loop (see the module docstring for the order of a tick). Without a
    sensor chain and faults the measured reading is the true one; names are bound once and
    values are plain floats (the hot path). A controller's exception or a result that is not
    two finite numbers becomes a ControllerError naming it and the time."""
    read, set_voltage, advance = plant.read, plant.set_voltage, plant.advance
    body_velocity = plant.body_velocity
    nan_pair = (math.nan, math.nan)
    wheel_slip = getattr(plant, "wheel_slip", None) or (lambda: nan_pair)
    step = schedule.step if schedule is not None else None
    # one call for the reading, the body velocity and the slip where nothing can change the
    # plant's state in between (faults can: a payload recomputes MuJoCo's forward pass)
    observe = getattr(plant, "observe", None) if step is None else None
    nu_ref = om_ref = math.nan
    u = (0.0, 0.0)
    update = controller.update if controller is not None else None
    if update is not None and timings is not None:
        update = _timed(update, timings)
    name = scenario.controller.type
    refs = controller is not None and hasattr(controller, "nu_ref") \
        and hasattr(controller, "omega_ref")
    # the built-ins' references are floats; anyone else's are converted (and checked)
    trusted = type(controller).__module__.startswith("ddwmr_twin.controllers.")
    measure = chain.measure if chain is not None else None
    delay = chain.delay if chain is not None else None
    corrupt = schedule.corrupt if schedule is not None and schedule.has_dropout else None
    drive = schedule.voltage if schedule is not None else None
    write, row_bytes = store.write, store.row_bytes
    measured = store.measured
    take = tracer.take if tracer is not None else None
    next_capture = tracer.first if tracer is not None else -1   # −1: never (k ≥ 0)
    for k0 in range(0, n + 1, block):
        k1 = min(k0 + block, n + 1)
        for k in range(k0, k1):
            t = k * ts
            if observe is not None:
                r, v, w, slip_r, slip_l = observe()
            else:
                r = read()
            x, y, th, ws_r, ws_l, i_r, i_l = r
            if not reading_ok(x, y, th, ws_r, ws_l, i_r, i_l):
                check_reading(t, r)
            if k == next_capture:
                next_capture = take(k)  # type: ignore[misc]
            if step is not None:
                step(k, r)
            m = measure(k, r) if measure is not None else r
            if corrupt is not None:
                m = corrupt(m)
            if k < n:
                if update is not None:
                    try:
                        u_cmd = update(t, m)
                    except Exception as exc:
                        raise _controller_failed(name, t, exc) from exc
                    try:
                        ok = len(u_cmd) == 2 and voltages_ok(u_cmd[0], u_cmd[1])
                    except (TypeError, ValueError):
                        ok = False
                    if not ok:
                        raise _controller_failed(name, t, returned=u_cmd)
                    if refs:
                        if trusted:
                            nu_ref, om_ref = controller.nu_ref, controller.omega_ref  # type: ignore[union-attr]
                        else:
                            nu_ref, om_ref = _inner_refs(controller, name, t)
                else:
                    u_cmd = _profile_voltage(scenario, t)
                if delay is not None:
                    u_cmd = delay(u_cmd)
                if drive is not None:
                    u_cmd = drive(u_cmd)
                u = set_voltage(u_cmd[0], u_cmd[1])
            if observe is None:
                v, w = body_velocity()
                slip_r, slip_l = wheel_slip()
            if not body_ok(v, w):
                check_body(t, v, w)
            if measured:
                write(k * row_bytes, *r, v, w, nu_ref, om_ref, u[0], u[1], slip_r, slip_l, *m)
            else:
                write(k * row_bytes, x, y, th, ws_r, ws_l, i_r, i_l, v, w, nu_ref, om_ref,
                      u[0], u[1], slip_r, slip_l)
            if k < n:
                advance(ts)
        store.k = k1
        if on_flush is not None:
            on_flush(store.k)


def _result(scenario: Scenario, plant: Plant, store: TickStore, n: int, ts: float, wall: float,
            nominal: RobotParams, params: RobotParams | None, info: dict[str, Any],
            events: tuple[Any, ...], tracer: TraceStore | None = None) -> SimulationResult:
    m = n + 1                      # samples 0 … n (a prefix while the run goes on)
    t = np.arange(m, dtype=float) * ts
    p = params if params is not None else scenario.params
    x_ref, y_ref, th_ref = reference_series(scenario, t, scenario.initial_pose.theta_rad)
    c = store.columns(m)
    ws = c["ws"]
    ke = np.array([p.right.ke_vs * p.right.gear_ratio, p.left.ke_vs * p.left.gear_ratio])
    if store.measured:
        info["measured"] = {"x_m": c["mx"], "y_m": c["my"], "theta_rad": c["mth"],
                            "wheel_speed_rad_s": c["mws"], "current_a": c["mi"]}
    return SimulationResult(
        scenario=scenario.name, plant=plant.name, mode=scenario.mode, time_s=t,
        x_m=c["x"], y_m=c["y"], theta_rad=c["th"],
        x_ref_m=x_ref, y_ref_m=y_ref, theta_ref_rad=th_ref,
        nu_m_s=c["nu"], omega_rad_s=c["om"], nu_ref_m_s=c["nu_ref"], omega_ref_rad_s=c["om_ref"],
        voltage_v=c["u"], current_a=c["i"],
        wheel_speed_rad_s=ws, back_emf_v=ws * ke,
        wheel_slip_m_s=c["slip"],
        physics_timestep_s=float(getattr(plant, "timestep_s", math.nan)),
        control_rate_hz=scenario.controller.rate_hz, wall_time_s=wall, events=events,
        info={"params": p, "nominal": nominal, **info},
        trace=tracer.trace(ts) if tracer is not None else None)
