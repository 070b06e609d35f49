"""A horizontal force on the chassis and a yaw torque, held for a while."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from ddwmr_twin.sim.faults.base import MAX_TIME_S, Fault, ScheduleHooks, num, vec
from ddwmr_twin.sim.result import Event

__all__ = ["Push"]


@dataclass(frozen=True, kw_only=True)
class Push(Fault):
    """A horizontal force on the chassis (at its centre of mass) and a yaw torque, held for
    ``duration_s`` (an impulse of force × duration).

    Attributes:
        time_s: start [s].
        force_n: force (F_X, F_Y) in the world frame [N], each in [-10⁴, 10⁴].
        torque_nm: yaw torque [N·m], in [-10⁴, 10⁴].
        duration_s: how long [s], in (0, 100].
    """

    kind: ClassVar[str] = "push"
    keys: ClassVar[tuple[str, ...]] = ("type", "time_s", "force_n", "torque_nm", "duration_s")
    required: ClassVar[tuple[str, ...]] = ("time_s", "force_n")
    plant_method: ClassVar[str | None] = "set_external_wrench"
    time_s: float
    force_n: tuple[float, float]
    torque_nm: float = 0.0
    duration_s: float = 0.2

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", num("time_s", self.time_s, 0.0, MAX_TIME_S))
        object.__setattr__(self, "force_n", vec("force_n", self.force_n, 2, -1e4, 1e4))
        object.__setattr__(self, "torque_nm", num("torque_nm", self.torque_nm, -1e4, 1e4))
        object.__setattr__(self, "duration_s", num("duration_s", self.duration_s, 0.0,
                                                   100.0, low_open=True))

    def describe(self) -> str:
        fx, fy = self.force_n
        tq = f" and {self.torque_nm:g} N·m yaw torque" if self.torque_nm else ""
        return (f"push of ({fx:g}, {fy:g}) N{tq} for {self.duration_s:g} s (impulse "
                f"{math.hypot(fx, fy) * self.duration_s:g} N·s)")

    def wrench(self) -> tuple[float, float, float]:
        return (self.force_n[0], self.force_n[1], self.torque_nm)

    def start(self, schedule: ScheduleHooks, t: float) -> Event:
        schedule.update_wrench()
        return super().start(schedule, t)

    def stop(self, schedule: ScheduleHooks, t: float) -> Event:
        schedule.update_wrench()
        return super().stop(schedule, t)
