"""The MuJoCo twin: ``models/ddwmr.xml`` read by name and rebuilt from the parameters
(``model``), our DC motor as the MuJoCo actuator plugin ``ddwmr.dcmotor`` (``plugin/``), the
actuator layers that turn voltage into wheel torque (``actuators``), the plant that steps
them (``plant``), and a user's own MJCF robot as that plant (``robot/``, docs/robots.md).

May import: mujoco, numpy, ctypes, ``model``, ``plants.base``, ``io.resources``, ``errors``.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "model": ("build_spec", "build_model", "compile_spec", "torque_motor_xml", "RobotHandles",
              "INTEGRATORS", "WHEEL_ACTUATORS"),
    "actuators": ("ACTUATORS", "PluginDCMotor", "PythonDCMotor", "NativeDCMotor",
                  "make_actuator"),
    "plant": ("MujocoPlant", "SpecEdit", "TIP_OVER_TILT_RAD"),
})
