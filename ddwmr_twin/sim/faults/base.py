"""What every fault is: a frozen, validated dataclass with a start time, a one-line description
and hooks the schedule calls when it starts and ends.

A fault type is one subclass of :class:`Fault` in its own module. The schedule
(:mod:`ddwmr_twin.sim.faults.schedule`) knows no fault type: it calls the hooks and combines
what they declare (voltage factors, pushes, reading corruptions).
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.plants.base import Reading
from ddwmr_twin.sim.result import Event

__all__ = ["Fault", "ScheduleHooks", "MAX_TIME_S", "num", "vec", "choice", "optional_duration"]

MAX_TIME_S = 1e6
"""Largest accepted fault time or duration [s]."""


def num(where: str, value: Any, low: float, high: float, *, low_open: bool = False) -> float:
    """``value`` as a finite float in [low, high]; else ParameterError naming ``where``."""
    return validation.number(value, where, low=low, high=high, low_open=low_open,
                             error=ParameterError)


def vec(where: str, value: Any, n: int, low: float, high: float, *,
        low_open: bool = False) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats, each in [low, high]."""
    return validation.vector(value, where, n, low=low, high=high, low_open=low_open,
                             error=ParameterError)


def choice(where: str, value: Any, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``."""
    return validation.choice(value, where, choices, error=ParameterError)


def optional_duration(where: str, value: Any, high: float = MAX_TIME_S) -> float | None:
    """``None`` (to the end of the run) or a duration in (0, high] [s]."""
    return None if value is None else num(where, value, 0.0, high, low_open=True)


class ScheduleHooks(Protocol):
    """What a fault may ask of the schedule running it
    (:class:`~ddwmr_twin.sim.faults.schedule.FaultSchedule`)."""

    plant: Any
    """The plant of the run."""

    def update_voltage_factors(self) -> None:
        """Recombine the voltage factors of the active faults."""

    def update_wrench(self) -> None:
        """Recombine the pushes of the active faults and hold them on the plant."""


class Fault:
    """Base class of the fault types (each a frozen dataclass with ``time_s`` [s]).

    Class attributes:
        kind: the ``type`` name in a scenario file.
        keys: the keys a ``[[faults]]`` entry of this type accepts (``type`` included).
        required: the keys it must have.
        plant_method: a method the plant must offer for this fault (``None``: none).
        mujoco_only: the fault needs the MuJoCo plant.
    """

    kind: ClassVar[str]
    keys: ClassVar[tuple[str, ...]]
    required: ClassVar[tuple[str, ...]]
    plant_method: ClassVar[str | None] = None
    mujoco_only: ClassVar[bool] = False
    time_s: float

    @property
    def end_s(self) -> float | None:
        """When the fault ends [s]; ``None``: it lasts to the end of the run."""
        duration = getattr(self, "duration_s", None)
        return None if duration is None else self.time_s + duration

    def describe(self) -> str:
        """One line for people."""
        return f"{self.kind} at t = {self.time_s:g} s"   # every fault type says more

    def start(self, schedule: ScheduleHooks, t: float) -> Event:
        """Apply the fault at time ``t`` [s]; returns the event to log."""
        return Event(t, self.kind, self.describe())

    def stop(self, schedule: ScheduleHooks, t: float) -> Event:
        """Remove the fault at time ``t`` [s] (after it left the active set)."""
        return Event(t, f"{self.kind}_end", f"end of: {self.describe()}")

    # What an active fault contributes; the schedule combines the active ones.
    def voltage_factors(self) -> tuple[float, float]:
        """Applied / commanded voltage (right, left) while active [-]."""
        return (1.0, 1.0)

    def wrench(self) -> tuple[float, float, float] | None:
        """Force (F_X, F_Y) [N] and yaw torque [N·m] on the chassis while active."""
        return None

    def corrupt(self, reading: Reading, held: tuple[float, float]) -> Reading:
        """The measured ``reading`` while active (``held``: the last wheel speeds before any
        dropout began [rad/s])."""
        return reading

    @property
    def corrupts_readings(self) -> bool:
        """Whether :meth:`corrupt` changes readings (the loop skips the call otherwise)."""
        return type(self).corrupt is not Fault.corrupt
