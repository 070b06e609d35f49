"""How the MuJoCo plant steps a control period so that a tick reads the state *at* the tick.

``mj_step`` computes the forward pass (positions, velocities, sensors, forces) at the state
it starts from and then integrates, so after it MuJoCo's derived fields and sensors describe
the state one physics step *before* the new one. A reading taken there is late by one step
(first order in the step: at 2 ms the controller would see the robot 2 ms ago). Here a
control period of n steps is instead

    first step (the forces of the state the previous period left computed) · n − 1 × mj_step
    · mj_step1 (positions, velocities, sensors of the new state)

which is, bit for bit, ``mj_step(nstep=n)`` followed by ``mj_step1`` (the position and
velocity stages of the next step moved to the end of this period, so nothing is computed
twice), and what ``mujoco.batch``'s ``step(stage=mjSTAGE_VEL)`` does. The first step is
``mj_step2`` for the Euler and implicit integrators; MuJoCo's ``mj_step2`` falls back to
Euler under RK4, so there it is ``mj_forwardSkip`` from the velocity stage, ``mj_checkAcc``
and ``mj_RungeKutta`` (the rest of ``mj_step``). Whoever edits the state outside a period
(a reset, a moving start, a payload) ends with ``mj_forward``, which leaves the stages a
first step needs.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco

__all__ = ["first_step", "period_stepper", "VEL_STAGE"]

VEL_STAGE = int(mujoco.mjtStage.mjSTAGE_VEL)
"""``mjSTAGE_VEL``: the stages ``mj_step1`` computes (``mujoco.batch``'s ``stage`` argument)."""


def _rk4_first(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    mujoco.mj_forwardSkip(model, data, VEL_STAGE, 0)
    mujoco.mj_checkAcc(model, data)
    mujoco.mj_RungeKutta(model, data, 4)


def first_step(model: mujoco.MjModel) -> Callable[[mujoco.MjModel, mujoco.MjData], None]:
    """The function that does the first physics step of a period from the stages the last
    ``mj_step1`` (or ``mj_forward``) computed: the rest of ``mj_step`` for ``model``'s
    integrator."""
    if int(model.opt.integrator) == int(mujoco.mjtIntegrator.mjINT_RK4):
        return _rk4_first
    return mujoco.mj_step2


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
