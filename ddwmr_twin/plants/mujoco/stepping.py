"""How the MuJoCo plant steps a control period so that a tick reads the state *at* the tick.

``mj_step`` computes the forward pass (positions, velocities, sensors, forces) at the state
it starts from and then integrates, so after it MuJoCo's derived fields and sensors describe
the state one physics step *before* the new one. A reading taken there is late by one step
(first order in the step: at 2 ms the controller would see the robot 2 ms ago). Here a
control period of n steps is instead

    first step (the state's checks, then the forces of the stages the previous period left
    computed) · n − 1 × mj_step · mj_step1 (positions, velocities, sensors of the new state)

which is, bit for bit, ``mj_step(nstep=n)`` followed by ``mj_step1`` (the position and
velocity stages of the next step moved to the end of this period, so nothing is computed
twice), and what ``mujoco.batch``'s ``step(stage=mjSTAGE_VEL)`` does. The first step is
``mj_step2`` for the Euler and implicit integrators; MuJoCo's ``mj_step2`` falls back to
Euler under RK4, so there it is ``mj_forwardSkip`` from the velocity stage, ``mj_checkAcc``
and ``mj_RungeKutta`` (the rest of ``mj_step``). Whoever edits the state outside a period
(a reset, a moving start, a payload) ends with ``mj_forward``, which leaves the stages a
first step needs.

**Finer steps while a wheel slides.** Rolling, the twin is accurate at the default step
(RK4 at 2 ms: docs/model.md §2). A sliding wheel is another regime: the wheel's spin
inertia is small (J_W, no rotor inertia in Table 2), Coulomb friction is a stiff switch, and
the wheel chatters between sticking and sliding; no step resolves that to a converged
answer (two 0.025 ms runs of a full-scale voltage reversal end 18 mm apart), but at 2 ms
the error grows to 0.86 m and a controller that makes the wheels slip (Kanayama's law from
rest) may not recover. So a period that starts with a drive wheel sliding faster than
:data:`SLIDE_SPEED_M_S` is stepped at the largest step not above :data:`FINE_TIMESTEP_S`
that divides it (the same integrator), until the wheels roll again (:func:`fine_plan`,
:func:`sliding_now`; ``benchmarks/timestep.py`` measures it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import mujoco

from ddwmr_twin.errors import ParameterError

__all__ = ["first_step", "period_stepper", "VEL_STAGE", "SLIDE_SPEED_M_S", "FINE_TIMESTEP_S",
           "fine_plan", "whole_plan", "rolls", "sliding_now"]

VEL_STAGE = int(mujoco.mjtStage.mjSTAGE_VEL)
"""``mjSTAGE_VEL``: the stages ``mj_step1`` computes (``mujoco.batch``'s ``stage`` argument)."""

SLIDE_SPEED_M_S = 0.006
"""A drive wheel slides when the point below its centre moves over the floor faster than this
[m/s]: above the tyres' creep at full traction (rolling, the paper's robot creeps at up to
4.3 mm/s in the launches of the circle and the eight, 2 mm/s on the fast Lissajous)."""

FINE_TIMESTEP_S = 2.5e-4
"""The physics step while a wheel slides [s] (at most; the previous default, whose results in
slip events lie within the spread of the converged runs)."""


def fine_plan(period_s: float, timestep_s: float) -> tuple[int, float]:
    """(steps, step [s]) of a period of ``period_s`` stepped finely: the largest step not
    above :data:`FINE_TIMESTEP_S` (nor ``timestep_s``) that divides the period."""
    if timestep_s <= FINE_TIMESTEP_S:
        n = round(period_s / timestep_s)
        return n, timestep_s
    n = math.ceil(period_s / FINE_TIMESTEP_S - 1e-9)
    return n, period_s / n


def whole_plan(duration_s: float, timestep_s: float) -> tuple[int, float]:
    """(steps, step [s]) of ``duration_s`` rolling: whole timesteps where it is a whole number
    of them, else the largest step not above ``timestep_s`` that divides it (a part of a
    period, e.g. the fraction an input delay splits off, :mod:`ddwmr_twin.sim.input_delay`).

    Raises:
        ParameterError: ``duration_s`` is not a finite duration > 0.
    """
    n = round(duration_s / timestep_s)
    if n >= 1 and abs(n * timestep_s - duration_s) <= 1e-9 * max(1.0, duration_s):
        return n, timestep_s
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ParameterError(f"advance needs a duration > 0 s, got {duration_s!r}")
    n = math.ceil(duration_s / timestep_s)
    return n, duration_s / n


def rolls(vx: Any, vy: Any, wx: Any, wy: Any, radius_m: Any, limit2: float) -> Any:
    """Whether a drive wheel rolls (does not slide): with (wx, wy) its body's angular velocity
    [rad/s] and (vx, vy) its linear velocity [m/s] (x and y, world frame, at the wheel
    centre), the point one radius below its centre moves over the floor at
    (vx − r wy, vy + r wx), whose squared speed must not exceed ``limit2`` [m²/s²] (NaN
    fails). Floats give a bool, arrays (one entry per run) a bool array: the one test of the
    per-run plant (:func:`sliding_now`) and the batch of plants alike."""
    dx = vx - radius_m * wy
    dy = vy + radius_m * wx
    return dx * dx + dy * dy <= limit2


def sliding_now(sensordata, wheel_adr: tuple[int, int, int, int],
                radius_m: tuple[float, float], limit2: float) -> bool:
    """Whether a drive wheel slides now (``ddwmr_sliding`` of ``dcmotor.c``, operation for
    operation): per wheel k, not :func:`rolls` with its body's angular velocity (x, y) at
    ``sensordata[wheel_adr[2k]]`` and its linear velocity (x, y) at
    ``sensordata[wheel_adr[2k+1]]``."""
    for k in range(2):
        w, v = wheel_adr[2 * k], wheel_adr[2 * k + 1]
        if not rolls(sensordata[v], sensordata[v + 1], sensordata[w], sensordata[w + 1],
                     radius_m[k], limit2):
            return True
    return False


def _rk4_first(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    mujoco.mj_checkPos(model, data)
    mujoco.mj_checkVel(model, data)
    mujoco.mj_forwardSkip(model, data, VEL_STAGE, 0)
    mujoco.mj_checkAcc(model, data)
    mujoco.mj_RungeKutta(model, data, 4)


def _first(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    mujoco.mj_checkPos(model, data)
    mujoco.mj_checkVel(model, data)
    mujoco.mj_step2(model, data)


def first_step(model: mujoco.MjModel) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
    """The function that does the first physics step of a period from the stages the last
    ``mj_step1`` (or ``mj_forward``) computed: ``mj_checkPos`` and ``mj_checkVel`` as
    ``mj_step`` begins (the state may have been edited since), then the rest of ``mj_step``
    for ``model``'s integrator."""
    if int(model.opt.integrator) == int(mujoco.mjtIntegrator.mjINT_RK4):
        return _rk4_first
    return _first


def period_stepper(model: mujoco.MjModel, data: mujoco.MjData) -> Callable[[int], None]:
    """``advance(n)``: n physics steps under the held controls, ending with the position and
    velocity stages and the sensors of the new state (module docstring)."""
    first, step, step1 = first_step(model), mujoco.mj_step, mujoco.mj_step1

    def advance(nstep: int) -> None:
        first(model, data)
        if nstep > 1:
            step(model, data, nstep - 1)
        step1(model, data)

    return advance
