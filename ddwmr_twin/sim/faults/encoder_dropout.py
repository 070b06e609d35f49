"""The wheel-speed reading of one or both sides freezes or reads zero."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ddwmr_twin.plants.base import Reading
from ddwmr_twin.sim.faults.base import MAX_TIME_S, Fault, choice, num

__all__ = ["EncoderDropout", "DROPOUT_SIDES", "DROPOUT_READINGS"]

DROPOUT_SIDES = ("right", "left", "both")
DROPOUT_READINGS = ("hold", "zero")


@dataclass(frozen=True, kw_only=True)
class EncoderDropout(Fault):
    """The wheel-speed reading of one or both sides drops out for ``duration_s``.

    Attributes:
        time_s: start [s].
        duration_s: how long [s], in (0, 10⁶].
        side: ``"right"``, ``"left"`` or ``"both"``.
        reading: ``"hold"`` (the last value before the dropout) or ``"zero"``.
    """

    kind: ClassVar[str] = "encoder_dropout"
    keys: ClassVar[tuple[str, ...]] = ("type", "time_s", "duration_s", "side", "reading")
    required: ClassVar[tuple[str, ...]] = ("time_s", "duration_s")
    time_s: float
    duration_s: float
    side: str = "both"
    reading: str = "hold"

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", num("time_s", self.time_s, 0.0, MAX_TIME_S))
        object.__setattr__(self, "duration_s", num("duration_s", self.duration_s, 0.0,
                                                   MAX_TIME_S, low_open=True))
        choice("side", self.side, DROPOUT_SIDES)
        choice("reading", self.reading, DROPOUT_READINGS)

    def describe(self) -> str:
        what = "holds its last value" if self.reading == "hold" else "reads 0"
        sides = "both wheel-speed readings" if self.side == "both" else \
            f"{self.side} wheel-speed reading"
        return f"{sides} drop out for {self.duration_s:g} s ({what})"

    def corrupt(self, reading: Reading, held: tuple[float, float]) -> Reading:
        hold = self.reading == "hold"
        wr, wl = reading.wheel_speed_right_rad_s, reading.wheel_speed_left_rad_s
        if self.side in ("right", "both"):
            wr = held[0] if hold else 0.0
        if self.side in ("left", "both"):
            wl = held[1] if hold else 0.0
        return reading._replace(wheel_speed_right_rad_s=wr, wheel_speed_left_rad_s=wl)
