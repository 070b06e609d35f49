"""The input delay of a robot's drive: a terminal voltage commanded (and logged) at t acts on
the motors from t + ``input_delay_s`` (``RobotParams.input_delay_s``: a driver's or bus's
latency, not a whole number of control periods in general).

:class:`DelayedInput` wraps either plant. With the delay d = N·T + δ (T the control period, 0 ≤
δ < T), the period [t_k, t_k+1) runs under the command of tick k − N − 1 for its first δ and
under that of tick k − N for the rest (the MuJoCo plant steps each part at the largest step not
above its timestep that divides it). Before the first command acts the motors see the *pre-
history*: 0 V for a start at rest, and, for a start in motion (:meth:`set_motion`, e.g. the
replay of a log cut from a run), the first command (the log was running under it). The voltages
a run records are the commanded ones (supply-clipped), as a robot's log records them.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.plants.base import Motion, Plant, Pose, Reading

__all__ = ["DelayedInput"]


def _clip(u: float, limit: float) -> float:
    return -limit if u < -limit else (limit if u > limit else u)


class DelayedInput:
    """``plant`` with its voltages acting ``delay_s`` after they are set (module docstring).

    Args:
        plant: the plant (any attribute it has besides the Plant interface is passed through).
        delay_s: the input delay [s], > 0.
        period_s: the control period T [s]: every :meth:`advance` is one period.
        supply_v: the supply [V] (commands are clipped to ± it when set).
    """

    def __init__(self, plant: Plant, *, delay_s: float, period_s: float,
                 supply_v: float) -> None:
        if not (math.isfinite(delay_s) and delay_s > 0.0):
            raise ParameterError(f"input_delay_s must be > 0 to be delayed, got {delay_s!r}")
        self._plant = plant
        self._period = float(period_s)
        self._supply = float(supply_v)
        whole = math.floor(delay_s / period_s + 1e-9)
        frac = float(delay_s) - whole * period_s
        if frac >= period_s - 1e-12 * period_s:
            whole, frac = whole + 1, 0.0
        self._whole = int(whole)
        self._frac = max(0.0, frac) if frac > 1e-12 * period_s else 0.0
        self.delay_s = self._whole * period_s + self._frac
        self._commands: deque[tuple[float, float]] = deque(maxlen=self._whole + 2)
        self._pre = (0.0, 0.0)
        self._moving = False

    def __getattr__(self, name: str) -> Any:          # sensors, faults, recordings
        return getattr(self._plant, name)

    @property
    def time_s(self) -> float:
        return self._plant.time_s

    def reset(self, pose: Pose) -> None:
        self._plant.reset(pose)
        self._commands.clear()
        self._pre = (0.0, 0.0)
        self._moving = False

    def set_motion(self, motion: Motion) -> None:
        self._plant.set_motion(motion)
        self._moving = True

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        """Command voltages [V]; they act ``delay_s`` later. Returns them supply-clipped."""
        u = (_clip(float(u_right_v), self._supply), _clip(float(u_left_v), self._supply))
        if self._moving and not self._commands:
            self._pre = u                              # a moving start: running under it
        self._commands.append(u)
        return u

    def _acting(self, back: int) -> tuple[float, float]:
        """The command of ``back`` ticks before the latest (the pre-history before the
        first)."""
        return self._commands[-1 - back] if back < len(self._commands) else self._pre

    def advance(self, duration_s: float) -> None:
        """One control period under the commands acting in it (module docstring)."""
        if abs(duration_s - self._period) > 1e-9 * self._period:
            raise ParameterError(f"a delayed plant advances one control period "
                                 f"({self._period:g} s) at a time, got {duration_s!r} s")
        plant = self._plant
        if self._frac > 0.0:
            plant.set_voltage(*self._acting(self._whole + 1))
            plant.advance(self._frac)
            plant.set_voltage(*self._acting(self._whole))
            plant.advance(self._period - self._frac)
        else:
            plant.set_voltage(*self._acting(self._whole))
            plant.advance(self._period)

    def read(self) -> Reading:
        return self._plant.read()

    def body_velocity(self) -> tuple[float, float]:
        return self._plant.body_velocity()
