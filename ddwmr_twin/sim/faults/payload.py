"""A point mass rigidly added to the chassis."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ddwmr_twin.sim.faults.base import MAX_TIME_S, Fault, ScheduleHooks, num, vec
from ddwmr_twin.sim.result import Event

__all__ = ["Payload"]


@dataclass(frozen=True, kw_only=True)
class Payload(Fault):
    """A point mass rigidly added to the chassis at ``time_s`` (for the rest of the run).

    Attributes:
        time_s: when it is added [s].
        mass_kg: its mass [kg], in (0, 1000].
        offset_m: its position in the chassis frame [m]: x forward from the axle midpoint,
            y to the left, z up from the wheel-centre height; each in [-1, 1].
    """

    kind: ClassVar[str] = "payload"
    keys: ClassVar[tuple[str, ...]] = ("type", "time_s", "mass_kg", "offset_m")
    required: ClassVar[tuple[str, ...]] = ("time_s", "mass_kg")
    plant_method: ClassVar[str | None] = "add_payload"
    time_s: float
    mass_kg: float
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.05)

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", num("time_s", self.time_s, 0.0, MAX_TIME_S))
        object.__setattr__(self, "mass_kg", num("mass_kg", self.mass_kg, 0.0, 1000.0,
                                                low_open=True))
        object.__setattr__(self, "offset_m", vec("offset_m", self.offset_m, 3, -1.0, 1.0))

    def describe(self) -> str:
        x, y, z = self.offset_m
        return (f"payload of {self.mass_kg:g} kg added at ({x:g}, {y:g}, {z:g}) m on the "
                "chassis")

    def start(self, schedule: ScheduleHooks, t: float) -> Event:
        schedule.plant.add_payload(self.mass_kg, self.offset_m)  # type: ignore[attr-defined]
        return super().start(schedule, t)
