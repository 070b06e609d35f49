"""What a robot's sensors report at one instant (:class:`Reading`): the plants produce it, the
controllers and the sensor chain consume it. It lives below both ``plants`` and
``controllers`` so that neither reaches sideways into the other."""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Reading"]


class Reading(NamedTuple):
    """What the plant's sensors report at one instant.

    Attributes:
        x_m, y_m: position of the axle midpoint in the world frame [m].
        theta_rad: heading, unwrapped (continuous, starting at the initial heading) [rad].
        wheel_speed_right_rad_s, wheel_speed_left_rad_s: wheel (not motor) speeds [rad/s].
        current_right_a, current_left_a: armature currents [A].
    """

    x_m: float
    y_m: float
    theta_rad: float
    wheel_speed_right_rad_s: float
    wheel_speed_left_rad_s: float
    current_right_a: float
    current_left_a: float
