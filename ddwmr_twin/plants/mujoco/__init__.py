"""The MuJoCo twin: ``models/ddwmr.xml`` read by name and rebuilt from the parameters
(``model``), our DC motor as the MuJoCo actuator plugin ``ddwmr.dcmotor`` (``plugin/``), the
actuator layers that turn voltage into wheel torque (``actuators``), the plant that steps
them (``plant``, its checks in ``checks``), the batch of such plants a study steps together
(``batch``), and a user's own MJCF robot as that plant (``robot/``, docs/robots.md).

May import: mujoco, numpy, ctypes, ``model``, ``plants.base``, ``io.resources``, ``errors``.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.plants.mujoco.actuators import ACTUATORS as ACTUATORS
    from ddwmr_twin.plants.mujoco.actuators import NativeDCMotor as NativeDCMotor
    from ddwmr_twin.plants.mujoco.actuators import PluginDCMotor as PluginDCMotor
    from ddwmr_twin.plants.mujoco.actuators import PythonDCMotor as PythonDCMotor
    from ddwmr_twin.plants.mujoco.actuators import make_actuator as make_actuator
    from ddwmr_twin.plants.mujoco.model import INTEGRATORS as INTEGRATORS
    from ddwmr_twin.plants.mujoco.model import WHEEL_ACTUATORS as WHEEL_ACTUATORS
    from ddwmr_twin.plants.mujoco.model import RobotHandles as RobotHandles
    from ddwmr_twin.plants.mujoco.model import build_model as build_model
    from ddwmr_twin.plants.mujoco.model import build_spec as build_spec
    from ddwmr_twin.plants.mujoco.model import compile_spec as compile_spec
    from ddwmr_twin.plants.mujoco.model import torque_motor_xml as torque_motor_xml
    from ddwmr_twin.plants.mujoco.plant import TIP_OVER_TILT_RAD as TIP_OVER_TILT_RAD
    from ddwmr_twin.plants.mujoco.plant import MujocoPlant as MujocoPlant
    from ddwmr_twin.plants.mujoco.plant import SpecEdit as SpecEdit

__all__, __getattr__, __dir__ = exports(__name__, {
    "model": ("build_spec", "build_model", "compile_spec", "torque_motor_xml", "RobotHandles",
              "INTEGRATORS", "WHEEL_ACTUATORS"),
    "actuators": ("ACTUATORS", "PluginDCMotor", "PythonDCMotor", "NativeDCMotor",
                  "make_actuator"),
    "plant": ("MujocoPlant", "SpecEdit", "TIP_OVER_TILT_RAD"),
})
