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

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "source": ("RobotSource",),
    "records": ("RobotModel", "Derived", "WheelFrame", "BodyMass"),
    "derive": ("derive",),
    "build": ("build_robot_spec", "names_of"),
})
