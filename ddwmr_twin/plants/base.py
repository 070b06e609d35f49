"""The interface shared by the MuJoCo twin and the analytic model: voltages in, measurements out.

One simulation loop (:mod:`ddwmr_twin.sim.loop`) drives either plant through
:class:`Plant`. The :class:`~ddwmr_twin.model.reading.Reading` a plant reports lives in
``model`` (below the plants and the controllers); it is re-exported here.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

from ddwmr_twin.model.reading import Reading

__all__ = ["Pose", "Motion", "Reading", "Plant", "rolling_velocity", "start_velocity"]


class Pose(NamedTuple):
    """Planar pose: position of the axle midpoint [m] and heading [rad] (x axis = 0, CCW)."""

    x_m: float
    y_m: float
    theta_rad: float


class Motion(NamedTuple):
    """A moving start: wheel (not motor) speeds [rad/s] and armature currents [A]. The
    chassis moves as the wheels roll without slip (:func:`rolling_velocity`), or, given
    ``chassis_velocity``, at that velocity of the axle midpoint in the chassis frame
    (forward [m/s], leftward [m/s], yaw rate [rad/s]): the wheels then start slipping by the
    difference (a plant that rolls without slip, the analytic one, ignores it)."""

    wheel_speed_right_rad_s: float
    wheel_speed_left_rad_s: float
    current_right_a: float
    current_left_a: float
    chassis_velocity: tuple[float, float, float] | None = None


def rolling_velocity(motion: Motion, *, radius_m: tuple[float, float],
                     half_track_m: float) -> tuple[float, float]:
    """Forward speed ν [m/s] and yaw rate ω [rad/s] of the axle midpoint when the wheels roll
    without slip: ν = (r_R ω_R + r_L ω_L)/2, ω = (r_R ω_R − r_L ω_L)/(2W) (the right wheel
    at y = −W, ω counter-clockwise)."""
    vr = radius_m[0] * motion.wheel_speed_right_rad_s
    vl = radius_m[1] * motion.wheel_speed_left_rad_s
    return 0.5 * (vr + vl), (vr - vl) / (2.0 * half_track_m)


def start_velocity(motion: Motion, *, radius_m: tuple[float, float],
                   half_track_m: float) -> tuple[float, float, float]:
    """The chassis velocity a moving start gives the axle midpoint in the chassis frame:
    (forward [m/s], leftward [m/s], yaw rate [rad/s]), ``motion.chassis_velocity`` or, without
    one, rolling without slip (:func:`rolling_velocity`, no sideways speed)."""
    if motion.chassis_velocity is not None:
        nu, lat, om = motion.chassis_velocity
        return float(nu), float(lat), float(om)
    nu, om = rolling_velocity(motion, radius_m=radius_m, half_track_m=half_track_m)
    return nu, 0.0, om


class Plant(Protocol):
    """A simulated robot: terminal voltages in; pose, wheel speeds and currents out."""

    name: str
    time_s: float

    def reset(self, pose: Pose) -> None:
        """Place the robot at ``pose``, at rest, with zero currents; time 0."""

    def set_motion(self, motion: Motion) -> None:
        """After :meth:`reset`: start moving, the wheels at ``motion``'s speeds (rolling
        without slip) and the armature currents at its currents."""

    def set_voltage(self, u_right_v: float, u_left_v: float) -> tuple[float, float]:
        """Hold these terminal voltages [V]; returns the applied (supply-clipped) ones [V]."""

    def advance(self, duration_s: float) -> None:
        """Integrate for ``duration_s`` [s] under the held voltages."""

    def read(self) -> Reading:
        """The current measurement."""

    def body_velocity(self) -> tuple[float, float]:
        """True forward speed ν [m/s] and yaw rate ω [rad/s] of the chassis (for logging)."""
