"""Actuator layers of the MuJoCo plant: terminal voltage in, wheel torque out.

Three backends sit behind one small interface (:class:`ActuatorBackend`) and are chosen by
name (:data:`ACTUATORS`). Our motor model, per wheel and physics step of length h: the motor
speed over the step is taken at its middle, w = ω_m + (ω_m − ω_prev)/2 (ω_m at the start of
the step, ω_prev at the start of the previous one; ω_m alone on the first step, after a reset,
a change of step or a time jump), the armature current is integrated exactly over the step
under w (L di/dt = u − R i − K_e w), held at the
optional current limit once it reaches it, and the wheel torque over the step is
τ = η i_G (K_t ī − B_m w) with ī the step's mean current: the exact torque impulse of the
step for w (second order in h; docs/model.md §3).

- ``"plugin"`` (default), :class:`PluginDCMotor`: that model as the MuJoCo actuator plugin
  ``ddwmr.dcmotor`` (C, :mod:`ddwmr_twin.plants.mujoco.plugin`): the voltage is the
  actuator's ``ctrl``, the current its plugin state, and MuJoCo steps the whole control period
  in C. Where the plugin cannot be had (no C compiler and no prebuilt library),
  :func:`make_actuator` says so in one line and returns the Python layer.
- ``"python"``, :class:`PythonDCMotor`: the same model in Python around MuJoCo's step, one
  Python iteration per physics step, driving a torque motor: the reference implementation and
  the fallback. Both give the same numbers, operation for operation.
- ``"native"``, :class:`NativeDCMotor`: MuJoCo's built-in ``<dcmotor>`` with inductance, as an
  independent cross-check of ours.

A backend owns the physics stepping (``advance``), so the Python layer can update the current
between MuJoCo steps and the others can hand MuJoCo all the steps at once; every backend ends
a period with the new state's positions, velocities and sensors computed
(:mod:`ddwmr_twin.plants.mujoco.stepping`). ``wheel_actuators`` says which actuators it needs
in the model (:data:`ddwmr_twin.plants.mujoco.model.WHEEL_ACTUATORS`).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from functools import partial
from operator import itemgetter
from typing import Protocol

import mujoco

from ddwmr_twin.errors import ModelError, ParameterError
from ddwmr_twin.model.names import ACTUATOR_NAMES, SIDES
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.mujoco.model import RobotHandles
from ddwmr_twin.plants.mujoco.plugin.build import PluginUnavailable
from ddwmr_twin.plants.mujoco.plugin.config import NSTATE
from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin, note_fallback, period_function
from ddwmr_twin.plants.mujoco.stepping import first_step, period_stepper

__all__ = ["ACTUATORS", "ActuatorBackend", "NativeDCMotor", "PluginDCMotor", "PythonDCMotor",
           "make_actuator"]


class ActuatorBackend(Protocol):
    """What the MuJoCo plant needs of an actuator layer."""

    name: str
    wheel_actuators: str

    def configure_spec(self, spec: mujoco.MjSpec) -> None:
        """Adapt the robot's MjSpec before compilation (e.g. swap the actuator type)."""

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData, handles: RobotHandles) -> None:
        """Attach to a compiled model and its data."""

    def reset(self) -> None:
        """Zero the electrical state (currents) and the command."""

    def set_currents(self, i_right_a: float, i_left_a: float) -> None:
        """Set the armature currents [A] (a start in motion; after :meth:`reset`)."""

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        """Command terminal voltages [V]; returns the applied (supply-clipped) voltages [V]."""

    def advance(self, nstep: int) -> None:
        """Advance the physics by ``nstep`` MuJoCo steps under the held voltages."""

    def currents(self) -> tuple[float, float]:
        """Armature currents (right, left) [A]."""


def _clip(u: float, limit: float) -> float:
    return -limit if u < -limit else (limit if u > limit else u)


class MotorStep:
    """One side's motor constants for one timestep and the step of :class:`PythonDCMotor`
    (``dcmotor.c``'s ``step_motor``, operation for operation).

    Args:
        params: the side's drive parameters.
        current_limit_a: the ideal driver's current limit [A] (``math.inf``: none).
        supply_voltage_v: the supply the terminal voltage is clipped to [V].
        timestep_s: the physics step h [s].
    """

    __slots__ = (
        "bm",
        "decay",
        "dt",
        "eta_ratio",
        "gain",
        "ginv",
        "ke",
        "kt",
        "lim",
        "ratio",
        "supply",
        "tau_e",
    )

    def __init__(self, params, *, current_limit_a: float, supply_voltage_v: float,
                 timestep_s: float) -> None:
        self.ratio = params.gear_ratio
        self.ke = params.ke_vs
        self.ginv = 1.0 / params.resistance_ohm
        self.eta_ratio = params.gear_efficiency * params.gear_ratio
        self.kt = params.torque_constant_nm_per_a
        self.bm = params.viscous_friction_nms
        self.lim = float(current_limit_a)
        self.supply = float(supply_voltage_v)
        self.tau_e = params.inductance_h / params.resistance_ohm
        x = timestep_s / self.tau_e
        self.dt = float(timestep_s)
        self.decay = math.exp(-x)
        self.gain = -math.expm1(-x) / x

    def step(self, i0: float, u: float, w: float) -> tuple[float, float]:
        """(current at the step's end [A], wheel torque over the step [N·m]) from current
        ``i0`` [A] under (clipped) voltage ``u`` [V] at mid-step motor speed ``w`` [rad/s]."""
        lim = self.lim
        ss = (u - self.ke * w) * self.ginv
        if i0 < -lim:
            i0 = -lim
        elif i0 > lim:
            i0 = lim
        end = ss + (i0 - ss) * self.decay
        if end > lim:             # reaches +lim within the step, held there
            t = self.tau_e * math.log((ss - i0) / (ss - lim))
            mean = lim + ((ss - lim) * t - self.tau_e * (lim - i0)) / self.dt
            end = lim
        elif end < -lim:
            t = self.tau_e * math.log((ss - i0) / (ss + lim))
            mean = -lim + ((ss + lim) * t + self.tau_e * (lim + i0)) / self.dt
            end = -lim
        else:
            mean = ss + (i0 - ss) * self.gain
        return end, self.eta_ratio * (self.kt * mean - self.bm * w)


class PythonDCMotor:
    """Our DC-motor layer (see the module docstring for the equations).

    Args:
        params: robot parameters (motor, gearbox, supply, optional current limit per side).

    The current limit, when set, models an ideal current-limiting driver: the armature current
    follows its exponential until it reaches ± ``current_limit_a`` and is held there.
    """

    name = "python"
    wheel_actuators = "torque"

    def __init__(self, params: RobotParams) -> None:
        self._params = params
        self._supply = float(params.supply_voltage_v)
        self._ilim = math.inf if params.current_limit_a is None else float(params.current_limit_a)
        self._u = [0.0, 0.0]
        self._i = [0.0, 0.0]
        # motor speeds at the last step's start and that step's timestep (dcmotor.c's [4], [6])
        self._w_prev: tuple[float, float, float] | None = None
        self._t_end = 0.0      # data.time the last advance ended at (dcmotor.c's [3])
        self._bound = False

    def configure_spec(self, spec: mujoco.MjSpec) -> None:  # torque motors as in the XML
        return None

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData, handles: RobotHandles) -> None:
        self._model, self._data = model, data
        self._dof = handles.wheel_dof
        self._act = handles.actuator
        self._by_dt: dict[float, tuple[MotorStep, MotorStep]] = {}
        self._steps = self._steps_for(float(model.opt.timestep))
        self._first = first_step(model)
        self._bound = True

    def _steps_for(self, dt: float) -> tuple[MotorStep, MotorStep]:
        """The (right, left) step constants for timestep ``dt`` [s] (the plant steps finely
        while a wheel slides: two timesteps in one run)."""
        steps = self._by_dt.get(dt)
        if steps is None:
            steps = self._by_dt[dt] = tuple(
                MotorStep(self._params.side(side), current_limit_a=self._ilim,
                          supply_voltage_v=self._supply, timestep_s=dt)
                for side in SIDES)  # type: ignore[assignment]
        return steps

    def reset(self) -> None:
        self._u = [0.0, 0.0]
        self._i = [0.0, 0.0]
        self._w_prev = None
        if self._bound:
            self._t_end = float(self._data.time)
            self._data.ctrl[self._act[0]] = 0.0
            self._data.ctrl[self._act[1]] = 0.0

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        self._u = [_clip(float(u_right_v), self._supply), _clip(float(u_left_v), self._supply)]
        return self._u[0], self._u[1]

    def currents(self) -> tuple[float, float]:
        return self._i[0], self._i[1]

    def set_currents(self, i_right_a: float, i_left_a: float) -> None:
        self._i = [float(i_right_a), float(i_left_a)]

    def advance(self, nstep: int) -> None:
        # Hot loop: plain floats, everything looked up once.
        model, data = self._model, self._data
        qvel, ctrl = data.qvel, data.ctrl
        first, step = self._first, mujoco.mj_step
        jr, jl = self._dof
        ar, al = self._act
        dt = model.opt.timestep
        mr, ml = self._steps if self._steps[0].dt == dt else self._steps_for(dt)
        step_r, step_l = mr.step, ml.step
        gr, gl = mr.ratio, ml.ratio
        ur, ul = self._u
        ir, il = self._i
        # a time jump since the last advance (d.time set, a state of another time) starts a
        # new trajectory from the present currents, as in dcmotor.c
        prev = self._w_prev if data.time == self._t_end else None
        for k in range(nstep):
            wr = gr * qvel[jr]
            wl = gl * qvel[jl]
            if prev is None or prev[2] != dt:        # none, or taken over another step
                mid_r, mid_l = wr, wl
            else:
                mid_r = wr + 0.5 * (wr - prev[0])
                mid_l = wl + 0.5 * (wl - prev[1])
            ir, ctrl[ar] = step_r(ir, ur, mid_r)
            il, ctrl[al] = step_l(il, ul, mid_l)
            prev = (wr, wl, dt)
            (first if k == 0 else step)(model, data)
        mujoco.mj_step1(model, data)
        self._t_end = data.time
        self._i = [float(ir), float(il)]
        self._w_prev = None if prev is None else (float(prev[0]), float(prev[1]), dt)


class NativeDCMotor:
    """MuJoCo's native ``<dcmotor>`` with inductance, mapped exactly onto our motor model.

    MuJoCo's dcmotor (one constant K = √(K_t' K_e'), resistance R, inductance L, gear g,
    actuator damping b applied at the joint as g²·b) integrates, per wheel,

        L di'/dt = v' - R i' - K ω_m,   τ_wheel = g (K i' - b ω_m),   ω_m = g ω_wheel,

    with ``data.act`` = i' [A] and ``actearly`` (the force uses the updated current). It has
    no gearbox-efficiency term. Our model (:class:`PythonDCMotor`, docs/model.md) is

        L di/dt = u - R i - K_e ω_m,   τ_wheel = η i_G (K_t i - B_m ω_m).

    Scaling the current, i' = c i, maps one onto the other exactly when

        K = √(η K_t K_e)  (``motorconst = "η·K_t  K_e"``),   c = K / K_e,
        v' = c u  (command),   i = i' / c  (read back),   b = η B_m,   g = i_G,

    since then L di/dt = v'/c - R i - (K/c) ω_m = u - R i - K_e ω_m and
    g K i' = i_G (K c) i = η i_G K_t i. With K_e = K_t this is c = √η. The terminal voltage
    is clipped to ± ``supply_voltage_v`` before scaling (and ``ctrlrange`` = ± c·supply
    repeats the clip inside MuJoCo).

    MuJoCo's current limit (``saturation``) clamps the output torque, not the current state,
    and ``actlimited``/``actrange`` compile but do not clamp the dcmotor current (measured,
    mujoco 4.0.1), so neither represents our ideal current-limiting driver: a set
    ``current_limit_a`` is refused with ParameterError.

    Args:
        params: robot parameters.
        actuator_names: the model's (right, left) wheel torque motors it turns into dcmotors.
    """

    name = "native"
    wheel_actuators = "torque"

    def __init__(self, params: RobotParams, *,
                 actuator_names: tuple[str, str] = ("right_wheel_torque", "left_wheel_torque")
                 ) -> None:
        self._names = actuator_names
        if params.current_limit_a is not None:
            raise ParameterError(
                "current_limit_a is set, but the native dcmotor backend cannot represent an "
                "ideal current-limited driver exactly (its saturation clamps torque, not the "
                "armature current); unset current_limit_a or use actuator 'python'")
        self._params = params
        self._supply = float(params.supply_voltage_v)
        scale = []
        for side in SIDES:
            d = params.side(side)
            k = math.sqrt(d.gear_efficiency * d.torque_constant_nm_per_a * d.ke_vs)
            scale.append(k / d.ke_vs)
        self._scale = (scale[0], scale[1])
        self._u = [0.0, 0.0]
        self._bound = False

    def configure_spec(self, spec: mujoco.MjSpec) -> None:
        """Turn the two wheel torque motors of ``spec`` into native dcmotors (same names)."""
        for side, c, name in zip(SIDES, self._scale, self._names, strict=True):
            d = self._params.side(side)
            act = spec.actuator(name)
            if act is None:
                raise ModelError(f"MJCF model has no actuator named {name!r}")
            act.set_to_dcmotor(
                motorconst=[d.gear_efficiency * d.torque_constant_nm_per_a, d.ke_vs],
                resistance=d.resistance_ohm,
                inductance=[d.inductance_h, 0.0])
            act.gear = [d.gear_ratio, 0.0, 0.0, 0.0, 0.0, 0.0]
            act.damping = [d.gear_efficiency * d.viscous_friction_nms, 0.0, 0.0]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-c * self._supply, c * self._supply]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
            act.actearly = True

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData, handles: RobotHandles) -> None:
        """Attach to the compiled model; checks that the wheel actuators are dcmotors."""
        self._model, self._data = model, data
        self._act = handles.actuator
        adr = []
        for side, a in zip(SIDES, self._act, strict=True):
            if (model.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_DCMOTOR
                    or model.actuator_actnum[a] != 1):
                raise ModelError(
                    f"the {side} wheel's actuator is not a dcmotor with one current state; "
                    "configure_spec must run before compilation")
            adr.append(int(model.actuator_actadr[a]))
        self._act_adr = (adr[0], adr[1])
        self._advance = period_stepper(model, data)
        self._bound = True

    def reset(self) -> None:
        """Zero the command; the currents (``data.act``) are zeroed by ``mj_resetData``."""
        self._u = [0.0, 0.0]
        if self._bound:
            for a, adr in zip(self._act, self._act_adr, strict=True):
                self._data.ctrl[a] = 0.0
                self._data.act[adr] = 0.0

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        """Hold terminal voltages [V] (supply-clipped); MuJoCo gets them scaled by c."""
        self._u = [_clip(float(u_right_v), self._supply), _clip(float(u_left_v), self._supply)]
        if self._bound:
            self._data.ctrl[self._act[0]] = self._scale[0] * self._u[0]
            self._data.ctrl[self._act[1]] = self._scale[1] * self._u[1]
        return self._u[0], self._u[1]

    def set_currents(self, i_right_a: float, i_left_a: float) -> None:
        """MuJoCo's current state set to c·i."""
        act = self._data.act
        act[self._act_adr[0]] = self._scale[0] * float(i_right_a)
        act[self._act_adr[1]] = self._scale[1] * float(i_left_a)

    def currents(self) -> tuple[float, float]:
        """Armature currents (right, left) [A]: MuJoCo's current state divided by c."""
        act = self._data.act
        return (float(act[self._act_adr[0]]) / self._scale[0],
                float(act[self._act_adr[1]]) / self._scale[1])

    def advance(self, nstep: int) -> None:
        """``nstep`` MuJoCo steps (MuJoCo integrates the currents itself)."""
        self._advance(nstep)


class PluginDCMotor:
    """Our motor model as the MuJoCo actuator plugin ``ddwmr.dcmotor`` (module docstring).

    The plugin reads the voltage from the actuator's ``ctrl`` and keeps the current in its
    plugin state, so :meth:`advance` is one ``mj_step(nstep=…)`` in C. The constants come
    from the model (written from ``params`` by
    :func:`~ddwmr_twin.plants.mujoco.model.build_spec`).

    Args:
        params: robot parameters (the supply clip of :meth:`set_voltage`).

    Raises:
        PluginUnavailable: the plugin cannot be built or loaded here.
    """

    name = "plugin"
    wheel_actuators = "plugin"

    def __init__(self, params: RobotParams) -> None:
        ensure_plugin()
        self._supply = float(params.supply_voltage_v)
        self._bound = False

    def configure_spec(self, spec: mujoco.MjSpec) -> None:  # build_spec wrote the config
        return None

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData, handles: RobotHandles) -> None:
        """Attach to the compiled model; checks that the wheel actuators are plugin instances."""
        self._model, self._data = model, data
        self._act = handles.actuator
        adr = []
        for side, a in zip(SIDES, self._act, strict=True):
            inst = int(model.actuator_plugin[a])
            if inst < 0 or int(model.plugin_statenum[inst]) != NSTATE:
                raise ModelError(f"actuator {side}_wheel_torque is not a ddwmr.dcmotor plugin "
                                 "instance; build the model with wheel_actuators='plugin'")
            adr.append(int(model.plugin_stateadr[inst]))
        self._state_adr = (adr[0], adr[1])
        # live views, read and written as Python floats
        self._state, self._ctrl = memoryview(data.plugin_state), memoryview(data.ctrl)
        self._advance = period_stepper(model, data)
        # currents() as one C call (no Python frame): the hot path reads it every tick
        self.currents = partial(itemgetter(*self._state_adr), self._state)
        self._bound = True

    def reset(self) -> None:
        """Zero the command; the currents (plugin state) are zeroed by ``mj_resetData``."""
        if self._bound:
            self._data.ctrl[self._act[0]] = 0.0
            self._data.ctrl[self._act[1]] = 0.0

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        """Hold terminal voltages [V], supply-clipped (the plugin clips the same way)."""
        lim = self._supply
        ur, ul = float(u_right_v), float(u_left_v)
        ur = -lim if ur < -lim else (lim if ur > lim else ur)
        ul = -lim if ul < -lim else (lim if ul > lim else ul)
        if self._bound:
            ctrl, (a, b) = self._ctrl, self._act
            ctrl[a] = ur
            ctrl[b] = ul
        return ur, ul

    def set_currents(self, i_right_a: float, i_left_a: float) -> None:
        """The plugin's current after the last completed step (state [0]; the caller's
        ``mj_forward`` recomputes the step under way from it)."""
        s = self._state
        s[self._state_adr[0]] = float(i_right_a)
        s[self._state_adr[1]] = float(i_left_a)

    def currents(self) -> tuple[float, float]:
        """Armature currents (right, left) [A]: the plugin's state."""
        s, (a, b) = self._state, self._state_adr
        return s[a], s[b]

    def advance(self, nstep: int) -> None:
        """``nstep`` MuJoCo steps in C (the plugin integrates the currents)."""
        self._advance(nstep)

    def checked_period(self) -> Callable[..., int]:
        """``period(nstep, tilt_adr, cos_tip, wheel_adr, slide) -> int``: :meth:`advance` and
        the plant's checks after it in one C call (``ddwmr_period`` of the plugin library, the
        same steps as :func:`~ddwmr_twin.plants.mujoco.stepping.period_stepper`): 0, or 1 for
        an instability warning since the reset, 2 for a chassis tilted past ``cos_tip`` (the
        free joint's quaternion x, y at ``qpos[tilt_adr]``, ``qpos[tilt_adr + 1]``), else 4
        when a drive wheel slides at the new state (``MujocoPlant._sliding_now``; the wheel
        sensors' addresses and the radii and squared speed limit as ctypes arrays). The
        arguments as :func:`~ddwmr_twin.plants.mujoco.plugin.library.period_function` takes
        them: ``nstep`` and ``tilt_adr`` ints, ``cos_tip`` a ``ctypes.c_double``."""
        return partial(period_function(), ctypes.c_void_p(self._model._address),
                       ctypes.c_void_p(self._data._address))


ACTUATORS: dict[str, type] = {"plugin": PluginDCMotor, "python": PythonDCMotor,
                              "native": NativeDCMotor}
"""Actuator backends by name (the names of :data:`ddwmr_twin.model.names.ACTUATOR_NAMES`)."""
assert tuple(sorted(ACTUATORS)) == ACTUATOR_NAMES


def make_actuator(name: str, params: RobotParams, *,
                  actuator_names: tuple[str, str] = ("right_wheel_torque", "left_wheel_torque")
                  ) -> ActuatorBackend:
    """The actuator backend called ``name`` for ``params`` (``actuator_names``: the model's
    wheel actuators, for the native layer that rewrites them).

    ``"plugin"`` where the plugin cannot be built or loaded gives the Python layer (the same
    model), after a one-line :class:`~ddwmr_twin.errors.PluginWarning` saying why (once per
    process tree).
    """
    try:
        cls = ACTUATORS[name]
    except KeyError:
        raise ParameterError(
            f"actuator {name!r} is unknown; accepted: {', '.join(sorted(ACTUATORS))}") from None
    if cls is PluginDCMotor:
        try:
            return PluginDCMotor(params)
        except PluginUnavailable as exc:
            note_fallback(str(exc))
            return PythonDCMotor(params)
    if cls is NativeDCMotor:
        return NativeDCMotor(params, actuator_names=actuator_names)
    return cls(params)
