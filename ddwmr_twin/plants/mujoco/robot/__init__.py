"""A user's own MJCF robot as the twin (docs/robots.md): ``source`` reads the file, names what
the twin relies on and finds the chassis and the drive wheels (by name or by shape);
``derive`` (with ``figures`` and ``geometry``) derives the controller's design model from
MuJoCo's own figures (``mj_forward`` on the file); ``records`` holds the result
(:class:`~ddwmr_twin.plants.mujoco.robot.records.RobotModel`); ``build`` (with ``scaling``)
makes the plant's MjSpec from the file with the parameters written in, for
:class:`~ddwmr_twin.plants.mujoco.plant.MujocoPlant`.

May import: mujoco, numpy, ``plants.mujoco.model``, ``plants.mujoco.plugin``, ``model``,
``errors``.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.plants.mujoco.robot.build import build_robot_spec as build_robot_spec
    from ddwmr_twin.plants.mujoco.robot.build import names_of as names_of
    from ddwmr_twin.plants.mujoco.robot.records import BodyMass as BodyMass
    from ddwmr_twin.plants.mujoco.robot.records import Derived as Derived
    from ddwmr_twin.plants.mujoco.robot.records import RobotModel as RobotModel
    from ddwmr_twin.plants.mujoco.robot.records import WheelFrame as WheelFrame
    from ddwmr_twin.plants.mujoco.robot.source import RobotSource as RobotSource

__all__, __getattr__, __dir__ = exports(__name__, {
    "source": ("RobotSource",),
    "records": ("RobotModel", "Derived", "WheelFrame", "BodyMass"),
    "build": ("build_robot_spec", "names_of"),
})
