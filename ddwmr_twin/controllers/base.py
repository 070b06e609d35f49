"""The controller interface: what the simulation loop gives a controller and what it expects.

A controller is a class constructed with keyword arguments only::

    Class(*, params, reference, rate_hz, options)

- ``params``: :class:`~ddwmr_twin.model.params.RobotParams`, the *design model* (the nominal
  robot the controller is designed on; a Monte Carlo sample changes the plant only).
- ``reference``: :class:`~ddwmr_twin.model.references.Reference`; ``reference.sample(t)``
  returns ``(x, y, dx, dy, ddx, ddy)`` [m, m/s, m/s²] at time ``t`` [s].
- ``rate_hz``: the control rate [Hz]; :meth:`Controller.update` is called every
  ``1 / rate_hz`` seconds and its voltages are held until the next call.
- ``options``: the scenario's ``[controller.options]`` table as a ``dict`` (empty if none).

Each period the loop calls ``update(t_s, reading)`` with the time [s] and a
:class:`~ddwmr_twin.model.reading.Reading` — what the sensor chain measured (with a
``realistic`` chain: quantised encoders, pose fixes, noisy currents; under faults: dropouts):
``x_m, y_m, theta_rad, wheel_speed_right_rad_s, wheel_speed_left_rad_s, current_right_a,
current_left_a`` (SI; wheel, not motor, speeds; the heading unwrapped). It returns the
terminal voltages ``(u_right_v, u_left_v)`` [V]; the drivers clip them to ± the supply.

Optional: ``reset()``, called once before the first update (the robot at rest); and
attributes ``nu_ref`` [m/s] and ``omega_ref`` [rad/s], the inner references the controller
used in its last update, read after each update for the plots and recordings (NaN when
absent).

A controller that raises, or returns anything but two finite numbers, ends the run with a
:class:`~ddwmr_twin.errors.ControllerError` naming it and the time (exit 1). Full guide and a
complete example: docs/controllers.md.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.model.reading import Reading
from ddwmr_twin.model.references import Reference

__all__ = ["Controller", "Reading", "Reference"]


@runtime_checkable
class Controller(Protocol):
    """What the loop needs of a controller (see the module docstring for the contract)."""

    def __init__(self, *, params: RobotParams, reference: Reference, rate_hz: float,
                 options: dict[str, Any]) -> None: ...

    def update(self, t_s: float, reading: Reading) -> tuple[float, float]:
        """Terminal voltages (u_right_v, u_left_v) [V] for the period starting at ``t_s``."""
        ...
