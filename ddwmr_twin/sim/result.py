"""Result of one simulation run: time series (NumPy, SI units) and run facts.

Samples are taken at the control rate: sample k is the measurement at t_k = k·T_s and the
voltage applied over [t_k, t_k + T_s) (the last sample repeats the last command).
Arrays of two columns are (right, left).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["SimulationResult", "Event"]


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
