"""The simulation loop's divergence checks, one implementation for both loops.

The per-run loop (:mod:`ddwmr_twin.sim.loop`) calls the predicates with Python floats and,
where one fails, :func:`check_reading` / :func:`check_body` raise the
:class:`~ddwmr_twin.errors.SimulationError` naming the culprit; the batched loop
(:mod:`ddwmr_twin.sim.batch_loop`) calls the same predicates with NumPy arrays over its runs
(``isfinite=np.isfinite``) and takes a run that fails out of the batch, to be rerun alone
through the per-run loop (which then raises its exact error). The predicates use only
operations that mean the same on a float and elementwise on an array (``abs``, ``<=``,
``&``), so the two loops decide alike, run for run. The MuJoCo plant's own checks (an
instability, a chassis tipped over, a wheel sliding) are in
:mod:`ddwmr_twin.plants.mujoco.checks` and :mod:`ddwmr_twin.plants.mujoco.stepping`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from ddwmr_twin.errors import SimulationError

__all__ = ["RUNAWAY_WHEEL_SPEED_RAD_S", "RUNAWAY_SPEED_M_S", "RUNAWAY_YAW_RATE_RAD_S",
           "reading_ok", "body_ok", "voltages_ok", "check_reading", "check_body"]

RUNAWAY_WHEEL_SPEED_RAD_S = 500.0
"""Wheel speed above which a run is declared diverged [rad/s] (≈ 34 m/s at r = 0.0675 m,
far beyond what the supply voltage can reach)."""
RUNAWAY_SPEED_M_S = 50.0
"""Forward speed of the chassis above which a run is declared diverged [m/s]."""
RUNAWAY_YAW_RATE_RAD_S = 200.0
"""Yaw rate of the chassis above which a run is declared diverged [rad/s]."""

READING_NAMES = ("x_m", "y_m", "theta_rad", "wheel_speed_right_rad_s",
                 "wheel_speed_left_rad_s", "current_right_a", "current_left_a")
"""The fields of a reading, in its order (the names in the error messages)."""


def reading_ok(x: Any, y: Any, theta: Any, ws_r: Any, ws_l: Any, i_r: Any, i_l: Any,
               isfinite: Callable[[Any], Any] = math.isfinite) -> Any:
    """Whether a reading (x, y [m], θ [rad], wheel speeds [rad/s], currents [A]) is sound:
    both wheel speeds within ±:data:`RUNAWAY_WHEEL_SPEED_RAD_S` (NaN fails) and the sum
    x + y + θ + i_r + i_l finite (one test for the five). Floats give a bool; arrays of the
    runs (with ``isfinite=np.isfinite``) a bool array."""
    lim = RUNAWAY_WHEEL_SPEED_RAD_S
    return (abs(ws_r) <= lim) & (abs(ws_l) <= lim) & isfinite(x + y + theta + i_r + i_l)


def body_ok(v: Any, w: Any) -> Any:
    """Whether the chassis' forward speed ``v`` [m/s] and yaw rate ``w`` [rad/s] are within
    the runaway bounds (NaN fails); floats or arrays, as :func:`reading_ok`."""
    return (abs(v) <= RUNAWAY_SPEED_M_S) & (abs(w) <= RUNAWAY_YAW_RATE_RAD_S)


def voltages_ok(u_r: Any, u_l: Any, isfinite: Callable[[Any], Any] = math.isfinite) -> Any:
    """Whether a controller's voltages [V] are both finite; floats or arrays."""
    return isfinite(u_r) & isfinite(u_l)


def _diverged(t: float, name: str, value: float) -> SimulationError:
    return SimulationError(f"simulation diverged at t = {t:.4f} s: {name} = {value!r}",
                           time_s=t, state=name)


def _runaway(t: float, name: str, value: float, limit: float) -> SimulationError:
    return SimulationError(
        f"simulation diverged at t = {t:.4f} s: {name} = {value!r} (runaway: |value| > "
        f"{limit:g})", time_s=t, state=name)


def check_reading(t: float, r: Sequence[float]) -> None:
    """After :func:`reading_ok` failed: raise SimulationError naming the first non-finite or
    runaway value of the reading ``r`` at time ``t`` [s]."""
    for name, value in zip(READING_NAMES, r, strict=True):
        if not math.isfinite(value):
            raise _diverged(t, name, value)
    lim = RUNAWAY_WHEEL_SPEED_RAD_S
    for name, value in ((READING_NAMES[3], r[3]), (READING_NAMES[4], r[4])):
        if abs(value) > lim:
            raise _runaway(t, name, value, lim)
    # all finite and within limits (only their sum overflowed): not a divergence


def check_body(t: float, v: float, w: float) -> None:
    """After :func:`body_ok` failed: raise SimulationError naming ν or ω at time ``t`` [s]."""
    for name, value, limit in (("nu_m_s", v, RUNAWAY_SPEED_M_S),
                               ("omega_rad_s", w, RUNAWAY_YAW_RATE_RAD_S)):
        if not math.isfinite(value):
            raise _diverged(t, name, value)
        if abs(value) > limit:
            raise _runaway(t, name, value, limit)
