"""Result of one simulation run: time series (NumPy, SI units) and run facts.

Samples are taken at the control rate: sample k is the measurement at t_k = k·T_s and the
voltage applied over [t_k, t_k + T_s) (the last sample repeats the last command).
Arrays of two columns are (right, left).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["SimulationResult", "Event", "PlantTrace", "capture_indices"]


def capture_indices(n_samples: int, control_rate_hz: float, rate_hz: float) -> np.ndarray:
    """Indices of the samples kept at ``rate_hz``: every ``stride``-th sample plus the last.

    The one decimation of the package (the loop's capture and every recording use it), so a
    trace captured at the logging rate lands exactly on the logged samples.

    Args:
        n_samples: number of samples N of the run.
        control_rate_hz: sample rate of the run [Hz].
        rate_hz: wanted rate [Hz]; the stride is ``round(control/rate)`` (at least 1), so the
            effective rate is ``control_rate_hz / stride``.

    Returns:
        Increasing sample indices, starting at 0 and ending at N − 1.
    """
    if not (isinstance(rate_hz, (int, float)) and np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"the rate must be a finite number > 0 [Hz], got {rate_hz!r}")
    if n_samples < 1:
        raise ValueError("a result needs at least one sample")
    stride = max(1, round(control_rate_hz / rate_hz))
    idx = np.arange(0, n_samples, stride)
    if idx[-1] != n_samples - 1:
        idx = np.append(idx, n_samples - 1)
    return idx


@dataclass(frozen=True, eq=False)
class PlantTrace:
    """The MuJoCo plant's own state at a subset of the samples (``run(capture_rate_hz=…)``):
    what the recording draws in 3D, so the viewer shows the simulated robot, not a planar
    reconstruction.

    Every row is read from ``MjData`` at a control tick t_k, before the plant advances: the
    body poses, contacts and velocities of the state at t_k (the position and velocity stages
    every period ends with), which is also where the result's pose sensors are read (so
    ``body_pos_m`` of the chassis equals the result's x, y exactly), and the contact forces of
    MuJoCo's constraint solve at that state under the torques held until t_k. The wheel angles
    are the integration state ``qpos`` at t_k.

    Attributes:
        sample_index: indices of the captured samples in the result, shape (M,).
        time_s: their times, shape (M,) [s].
        body_names: the B bodies of the model except the world, in MuJoCo's order.
        body_pos_m: ``xpos`` of each body (frame origin, world frame), shape (M, B, 3) [m].
        body_quat_wxyz: ``xquat`` of each body (w, x, y, z), shape (M, B, 4).
        wheel_angle_rad: (right, left) wheel hinge angles from ``qpos`` (relative to the
            chassis, accumulating over turns, 0 at reset), shape (M, 2) [rad].
        contact_names: the C contact geoms watched (right wheel, left wheel, caster).
        contact_point_m: contact position of each (force-weighted if several), world frame,
            shape (M, C, 3) [m]; NaN while it does not touch anything.
        contact_force_n: total contact force on each from what it touches (normal and
            friction), world frame, shape (M, C, 3) [N]; zero while not touching.
        contact_normal_force_n: the normal part of that force (the load), shape (M, C) [N].
        wheel_slip_velocity_m_s: velocity of each wheel's material point at its contact
            relative to the floor, tangential part, world frame, shape (M, 2, 3) [m/s]; zero
            for rolling without slip; NaN while the wheel is off the floor.
        chassis_name: the chassis body among ``body_names`` (its frame is the robot frame:
            axle midpoint, x forward, z up).
    """

    sample_index: np.ndarray
    time_s: np.ndarray
    body_names: tuple[str, ...]
    body_pos_m: np.ndarray
    body_quat_wxyz: np.ndarray
    wheel_angle_rad: np.ndarray
    contact_names: tuple[str, ...]
    contact_point_m: np.ndarray
    contact_force_n: np.ndarray
    contact_normal_force_n: np.ndarray
    wheel_slip_velocity_m_s: np.ndarray
    chassis_name: str = "chassis"

    @property
    def n_samples(self) -> int:
        """Number of captured samples M."""
        return int(self.time_s.shape[0])

    def body(self, name: str) -> int:
        """Column of body ``name`` in the pose arrays; KeyError naming the bodies if absent."""
        try:
            return self.body_names.index(name)
        except ValueError:
            raise KeyError(f"no body {name!r} in the trace; bodies: "
                           f"{', '.join(self.body_names)}") from None

    @property
    def wheel_slip_m_s(self) -> np.ndarray:
        """Slip speed of each wheel's contact point (|tangential velocity|), shape (M, 2)
        [m/s]; NaN while the wheel is off the floor."""
        return np.linalg.norm(self.wheel_slip_velocity_m_s, axis=2)

    def chassis_tilt(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Roll and pitch of the chassis (Z-Y-X Euler angles of its ``xquat``: roll about its
        forward x axis, positive to the right side down; pitch about its left y axis,
        positive nose down) and its tilt (angle of its z axis from the vertical), each
        shape (M,) [rad]."""
        q = self.body_quat_wxyz[:, self.body(self.chassis_name)]
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
        tilt = np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))
        return roll, pitch, tilt

    def prefix(self, n: int) -> PlantTrace:
        """The first ``n`` captured rows (views), e.g. for a run still going on."""
        return PlantTrace(
            sample_index=self.sample_index[:n], time_s=self.time_s[:n],
            body_names=self.body_names, body_pos_m=self.body_pos_m[:n],
            body_quat_wxyz=self.body_quat_wxyz[:n], wheel_angle_rad=self.wheel_angle_rad[:n],
            contact_names=self.contact_names, contact_point_m=self.contact_point_m[:n],
            contact_force_n=self.contact_force_n[:n],
            contact_normal_force_n=self.contact_normal_force_n[:n],
            wheel_slip_velocity_m_s=self.wheel_slip_velocity_m_s[:n],
            chassis_name=self.chassis_name)


@dataclass(frozen=True)
class Event:
    """Something scheduled that happened during a run (a fault, a disturbance).

    Attributes:
        time_s: when it started [s].
        kind: short machine name (e.g. ``"payload"``).
        description: one line for people.
    """

    time_s: float
    kind: str
    description: str


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Everything a run produced.

    Attributes:
        scenario: scenario name.
        plant: plant name (``"mujoco"`` or ``"analytic"``).
        mode: ``"tracking"`` (closed loop) or ``"open_loop"``.
        time_s: sample times, shape (N,) [s].
        x_m, y_m: true position of the axle midpoint (the plant's state, not what the
            sensors reported: that is ``info["measured"]``), shape (N,) [m].
        theta_rad: true heading, unwrapped, shape (N,) [rad].
        x_ref_m, y_ref_m, theta_ref_rad: reference pose, shape (N,) (NaN in open loop).
        nu_m_s, omega_rad_s: true forward speed [m/s] and yaw rate [rad/s], shape (N,).
        nu_ref_m_s, omega_ref_rad_s: inner-loop references from the outer loop, shape (N,)
            (NaN in open loop).
        voltage_v: applied terminal voltages, shape (N, 2) [V].
        current_a: true armature currents, shape (N, 2) [A].
        wheel_speed_rad_s: true wheel speeds, shape (N, 2) [rad/s].
        back_emf_v: back-EMF K_e·ω_motor per side, shape (N, 2) [V].
        physics_timestep_s: plant integration step [s] (NaN for the analytic plant).
        control_rate_hz: controller rate [Hz].
        wall_time_s: wall-clock time of the simulation loop alone [s].
        events: scheduled events that took place.
        info: free-form facts of the run (parameters, scenario table) for sinks.
        wheel_slip_m_s: sliding speed of each drive wheel's contact point over the floor,
            shape (N, 2) [m/s] (MuJoCo's state,
            :meth:`~ddwmr_twin.plants.mujoco.plant.MujocoPlant.wheel_slip`); NaN for a
            plant without contacts (the analytic one), and when not given.
        trace: the MuJoCo plant's own state (every body's pose, contacts, wheel slip) at the
            capture rate, if ``run`` was asked for it; ``None`` otherwise and always for the
            analytic plant, which has only its planar pose.
    """

    scenario: str
    plant: str
    mode: str
    time_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    theta_rad: np.ndarray
    x_ref_m: np.ndarray
    y_ref_m: np.ndarray
    theta_ref_rad: np.ndarray
    nu_m_s: np.ndarray
    omega_rad_s: np.ndarray
    nu_ref_m_s: np.ndarray
    omega_ref_rad_s: np.ndarray
    voltage_v: np.ndarray
    current_a: np.ndarray
    wheel_speed_rad_s: np.ndarray
    back_emf_v: np.ndarray
    physics_timestep_s: float
    control_rate_hz: float
    wall_time_s: float
    events: tuple[Event, ...] = ()
    info: dict[str, Any] = field(default_factory=dict)
    wheel_slip_m_s: np.ndarray | None = None
    trace: PlantTrace | None = None

    def __post_init__(self) -> None:
        if self.wheel_slip_m_s is None:
            object.__setattr__(self, "wheel_slip_m_s",
                               np.full((self.time_s.shape[0], 2), np.nan))

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.time_s.shape[0])

    @property
    def electrical_power_w(self) -> np.ndarray:
        """Electrical input power u·i per side, shape (N, 2) [W]."""
        return self.voltage_v * self.current_a
