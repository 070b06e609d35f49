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
mujoco is imported only for a scenario that has this table.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError, ScenarioError

__all__ = ["ROBOT_KEYS", "parse_robot", "robot_from_path", "check_robot_params"]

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
