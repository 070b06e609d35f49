"""The robot on paper: parameters (Table 2), the linear motor + chassis model (eq. 1–4), the
reference trajectories, and the plain names of every choice a scenario makes.

May import: numpy, scipy, python-control, ``errors``, ``validation``. Nothing of the plants,
the simulation or the sinks.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.model.linear_model import DerivedConstants as DerivedConstants
    from ddwmr_twin.model.linear_model import derived_constants as derived_constants
    from ddwmr_twin.model.linear_model import motor_chassis_ss as motor_chassis_ss
    from ddwmr_twin.model.linear_model import state_matrices as state_matrices
    from ddwmr_twin.model.names import ACTUATOR_NAMES as ACTUATOR_NAMES
    from ddwmr_twin.model.names import INTEGRATOR_NAMES as INTEGRATOR_NAMES
    from ddwmr_twin.model.names import MODE_NAMES as MODE_NAMES
    from ddwmr_twin.model.names import PLANT_NAMES as PLANT_NAMES
    from ddwmr_twin.model.names import REFERENCE_TYPES as REFERENCE_TYPES
    from ddwmr_twin.model.names import SIDES as SIDES
    from ddwmr_twin.model.params import PAPER_PARAMS as PAPER_PARAMS
    from ddwmr_twin.model.params import ContactParams as ContactParams
    from ddwmr_twin.model.params import DriveParams as DriveParams
    from ddwmr_twin.model.params import RobotParams as RobotParams
    from ddwmr_twin.model.references import Lissajous as Lissajous
    from ddwmr_twin.model.references import Reference as Reference
    from ddwmr_twin.model.references import RefSample as RefSample
    from ddwmr_twin.model.references import WaypointSpline as WaypointSpline
    from ddwmr_twin.model.references import circle as circle
    from ddwmr_twin.model.references import eight as eight
    from ddwmr_twin.model.references import heading_of as heading_of

__all__, __getattr__, __dir__ = exports(__name__, {
    "params": ("RobotParams", "DriveParams", "ContactParams", "PAPER_PARAMS"),
    "linear_model": ("state_matrices", "derived_constants", "motor_chassis_ss",
                     "DerivedConstants"),
    "references": ("Reference", "RefSample", "Lissajous", "WaypointSpline", "circle", "eight",
                   "heading_of"),
    "names": ("PLANT_NAMES", "ACTUATOR_NAMES", "INTEGRATOR_NAMES", "MODE_NAMES",
              "REFERENCE_TYPES", "SIDES"),
})
