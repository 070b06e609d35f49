"""The robot on paper: parameters (Table 2), the linear motor + chassis model (eq. 1–4), the
reference trajectories, and the plain names of every choice a scenario makes.

May import: numpy, scipy, python-control, ``errors``, ``validation``. Nothing of the plants,
the simulation or the sinks.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "params": ("RobotParams", "DriveParams", "ContactParams", "PAPER_PARAMS"),
    "linear_model": ("state_matrices", "derived_constants", "motor_chassis_ss",
                     "DerivedConstants"),
    "references": ("Reference", "RefSample", "Lissajous", "WaypointSpline", "circle", "eight",
                   "heading_of"),
    "names": ("PLANT_NAMES", "ACTUATOR_NAMES", "INTEGRATOR_NAMES", "MODE_NAMES",
              "REFERENCE_TYPES", "SIDES"),
})
