"""The ``[robot]`` table of a scenario: a user's MJCF robot as the twin's plant.

.. code-block:: toml

    [robot]
    model = "my_robot.xml"            # relative to the scenario file
    chassis = "base_link"             # the body that carries the robot (free joint or none)
    wheels = ["right_wheel_joint", "left_wheel_joint"]   # the (right, left) hinge joints

``chassis`` and ``wheels`` may be left out: the twin then finds them by shape (the one free
body; the two horizontal, parallel hinges on it) and refuses an ambiguous file, naming the
candidates. The design model is derived from the file
(:mod:`ddwmr_twin.plants.mujoco.robot.derive`); a scenario's ``[parameters]`` then override
it (the motors, gearbox and supply, which no MJCF file holds, are Table 2's until given).
A wheel joint's ``frictionloss`` is the motor's dry friction through the gearbox
(``coulomb_friction_nm`` = frictionloss / (η_G·i_G)): a ``[parameters]`` table that changes
``gear_ratio`` or ``gear_efficiency`` but not ``coulomb_friction_nm`` keeps the file's
frictionloss at the wheel (:func:`robot_overrides`).
mujoco is imported only for a scenario that has this table.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError, ScenarioError

__all__ = ["ROBOT_KEYS", "parse_robot", "robot_from_path", "check_robot_params",
           "robot_overrides"]

ROBOT_KEYS = ("model", "chassis", "wheels")
"""Keys of ``[robot]``."""


def robot_from_path(path: str | Path, *, chassis: str | None = None,
                    wheels: tuple[str, str] | None = None) -> Any:
    """The :class:`~ddwmr_twin.plants.mujoco.robot.records.RobotModel` of the MJCF file
    ``path`` (chassis and wheels by name, or found by shape when ``None``)."""
    from ddwmr_twin.plants.mujoco.robot.derive import derive  # mujoco only for a robot
    from ddwmr_twin.plants.mujoco.robot.source import RobotSource

    return derive(RobotSource(Path(path).expanduser(), chassis, wheels))


def parse_robot(table: Any, *, base_dir: Path | None) -> Any:
    """The robot of a ``[robot]`` table (paths relative to ``base_dir``, the scenario file's
    folder; the working folder for a scenario built in code)."""
    t = validation.table(table, ROBOT_KEYS, "robot")
    if "model" not in t:
        raise ScenarioError("[robot] needs model = \"PATH.xml\" (the robot's MJCF file, "
                            "relative to the scenario file)")
    model = validation.string(t["model"], "robot.model")
    chassis = t.get("chassis")
    if chassis is not None:
        chassis = validation.string(chassis, "robot.chassis")
    wheels = t.get("wheels")
    if wheels is not None:
        if (not isinstance(wheels, list) or len(wheels) != 2
                or not all(isinstance(w, str) and w for w in wheels)):
            raise ScenarioError(f"robot.wheels must be [\"RIGHT_JOINT\", \"LEFT_JOINT\"], two "
                                f"hinge joint names, got {wheels!r}")
        wheels = (wheels[0], wheels[1])
    path = Path(model).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    return robot_from_path(path, chassis=chassis, wheels=wheels)


def check_robot_params(robot: Any, params: Any) -> None:
    """ScenarioError if ``params`` change what the robot's file fixes (its caster)."""
    from ddwmr_twin.plants.mujoco.robot.build import check_fixed

    try:
        check_fixed(robot, params)
    except ParameterError as exc:
        raise ScenarioError(f"parameters: {exc}") from None


def robot_overrides(robot: Any, base: Any, table: dict[str, Any]) -> Any:
    """``base`` (the robot's parameters so far) with the ``[parameters]`` ``table`` applied;
    a side whose ``coulomb_friction_nm`` was still the file's (its wheel joint's
    ``frictionloss`` through ``base``'s gearbox) and that ``table`` does not set follows a new
    gearbox, so the dry friction at the wheel stays the file's.

    Raises:
        ParameterError: an unknown key or a bad value. ScenarioError: ``table`` changes what
            the file fixes (:func:`check_robot_params`).
    """
    import dataclasses

    from ddwmr_twin.plants.mujoco.robot.figures import motor_friction_nm

    params = base.with_overrides(table)
    changes = {}
    for side, wheel in zip(("right", "left"), robot.wheels, strict=True):
        given = {**table.get("drive", {}), **table.get(side, {})}
        old, new = base.side(side), params.side(side)
        if ("coulomb_friction_nm" not in given and old.coulomb_friction_nm
                == motor_friction_nm(wheel.frictionloss_nm, old)):
            changes[side] = dataclasses.replace(new, coulomb_friction_nm=motor_friction_nm(
                wheel.frictionloss_nm, new))
    params = dataclasses.replace(params, **changes)
    check_robot_params(robot, params)
    return params
