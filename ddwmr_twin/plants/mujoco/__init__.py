"""The MuJoCo twin: ``models/ddwmr.xml`` read by name and rebuilt from the parameters
(``model``), the actuator layers that turn voltage into wheel torque (``actuators``), and the
plant that steps them (``plant``).

May import: mujoco, numpy, ``model``, ``plants.base``, ``io.resources``, ``errors``.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "model": ("build_spec", "build_model", "compile_spec", "RobotHandles", "INTEGRATORS"),
    "actuators": ("ACTUATORS", "PythonDCMotor", "NativeDCMotor", "make_actuator"),
    "plant": ("MujocoPlant", "SpecEdit", "TIP_OVER_TILT_RAD"),
})
