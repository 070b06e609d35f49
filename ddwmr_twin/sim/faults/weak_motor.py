"""One motor driver delivers only a fraction of the commanded voltage."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ddwmr_twin.model.names import SIDES
from ddwmr_twin.sim.faults.base import (
    MAX_TIME_S,
    Fault,
    ScheduleHooks,
    choice,
    num,
    optional_duration,
)
from ddwmr_twin.sim.result import Event

__all__ = ["WeakMotor"]


@dataclass(frozen=True, kw_only=True)
class WeakMotor(Fault):
    """From ``time_s``, one side's motor driver delivers only ``voltage_factor`` × the
    commanded terminal voltage (a failing H-bridge, a sagging supply rail on that side).

    Attributes:
        time_s: start [s].
        side: ``"right"`` or ``"left"``.
        voltage_factor: applied / commanded voltage, in [0, 1] (0: the motor gets 0 V).
        duration_s: how long [s]; ``None``: to the end of the run.
    """

    kind: ClassVar[str] = "weak_motor"
    keys: ClassVar[tuple[str, ...]] = ("type", "time_s", "side", "voltage_factor",
                                       "duration_s")
    required: ClassVar[tuple[str, ...]] = ("time_s", "side", "voltage_factor")
    time_s: float
    side: str
    voltage_factor: float
    duration_s: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", num("time_s", self.time_s, 0.0, MAX_TIME_S))
        choice("side", self.side, SIDES)
        object.__setattr__(self, "voltage_factor",
                           num("voltage_factor", self.voltage_factor, 0.0, 1.0))
        object.__setattr__(self, "duration_s", optional_duration("duration_s",
                                                                 self.duration_s))

    def describe(self) -> str:
        until = f" for {self.duration_s:g} s" if self.duration_s is not None else ""
        return (f"{self.side} motor driver weakened to {self.voltage_factor * 100:g} % of the "
                f"commanded voltage{until}")

    def voltage_factors(self) -> tuple[float, float]:
        f = self.voltage_factor
        return (f, 1.0) if self.side == "right" else (1.0, f)

    def start(self, schedule: ScheduleHooks, t: float) -> Event:
        schedule.update_voltage_factors()
        return super().start(schedule, t)

    def stop(self, schedule: ScheduleHooks, t: float) -> Event:
        schedule.update_voltage_factors()
        return super().stop(schedule, t)
