"""The records of a user's robot: the derived figures with their sources, mass properties
in the robot frame, the wheels as the twin places them, and :class:`RobotModel`, the whole.

The robot frame is REP-105's ``base_link``: origin at the axle midpoint at wheel-centre
height, x forward, y left, z up (:mod:`ddwmr_twin.plants.mujoco.robot.derive`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.mujoco.robot.source import RobotSource

__all__ = ["Derived", "BodyMass", "WheelFrame", "RobotModel", "RobotFrame", "quat_of"]

_O = mujoco.mjtObj


@dataclass(frozen=True)
class Derived:
    """One figure of the design model and where in the file it came from.

    Attributes:
        key: its ``[parameters]`` key (``right.wheel_radius_m``) or a descriptive name.
        value: its value (SI).
        unit: its unit.
        source: the file's elements it was computed from.
    """

    key: str
    value: float
    unit: str
    source: str


@dataclass(frozen=True)
class BodyMass:
    """A body's mass properties in the robot frame (base_link).

    Attributes:
        name: the body's name.
        mass_kg: its mass [kg].
        com_m: its centre of mass [m], shape (3,).
        inertia_kgm2: its inertia tensor about the centre of mass [kg·m²], (3, 3).
    """

    name: str
    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kgm2: tuple[tuple[float, float, float], ...]

    def tensor(self) -> np.ndarray:
        """:attr:`inertia_kgm2` as an array (3, 3)."""
        return np.array(self.inertia_kgm2, float)

    def yaw_about_origin(self) -> float:
        """Its inertia about the robot frame's z axis [kg·m²]."""
        x, y, _ = self.com_m
        return float(self.tensor()[2, 2] + self.mass_kg * (x * x + y * y))


@dataclass(frozen=True)
class WheelFrame:
    """A drive wheel as the twin places it.

    Attributes:
        joint, body: names of its hinge and its body.
        flipped: its file axis points right; the twin negates it.
        body_pos_m, body_quat: the wheel body's frame in the robot frame (pos, w x y z).
        centre_m: its centre (mid-plane on the axle) in the robot frame [m].
        masses: its bodies' mass properties (robot frame).
        armature_kgm2: the joint's armature [kg·m²].
        geoms: its collision geoms (names).
        radius_m: its rolling radius [m].
        frictionloss_nm: the joint's ``frictionloss``, the wheel's dry friction [N·m at the
            wheel] (``coulomb_friction_nm`` = it / (η_G·i_G): :func:`motor_friction_nm`).
    """

    joint: str
    body: str
    flipped: bool
    body_pos_m: tuple[float, float, float]
    body_quat: tuple[float, float, float, float]
    centre_m: tuple[float, float, float]
    masses: tuple[BodyMass, ...]
    armature_kgm2: float
    geoms: tuple[str, ...]
    radius_m: float
    frictionloss_nm: float = 0.0


@dataclass(frozen=True)
class RobotModel:
    """A user's robot: its file, what the twin found in it and its derived design model.

    Attributes:
        source: the file and the chassis and wheel names (those found by shape filled in).
        file_sha256: digest of the file's bytes when it was read (a plant refuses a file
            changed since).
        by_shape: what was found by shape rather than named.
        base_pos_m, base_quat: the robot frame (axle midpoint, x forward, z up) in the
            chassis body's frame of the file.
        free_joint: whether the chassis has a free joint (else the twin adds one).
        floor: name of the floor plane; ``floor_z_m`` its height [m].
        wheels: (right, left) :class:`WheelFrame`.
        chassis_body: the chassis body's own mass properties; ``chassis_others`` those of
            the other bodies of the chassis (casters, sensors… in the robot frame).
        casters: names of the caster geoms; ``caster_forward_m`` their contact points ahead
            of the axle [m].
        removed: what drove the wheels in the file and was taken away, in words.
        params: the derived parameters (motors, gearbox, supply: Table 2's).
        derived: every derived figure with its source, in table order.
        notes: facts about the file worth a line (rear casters, a lateral centre of mass).
        file_timestep_s, file_integrator: the file's ``<option>`` (the plant uses the
            scenario's ``[plant]`` timestep and integrator instead).
    """

    source: RobotSource
    file_sha256: str
    by_shape: tuple[str, ...]
    base_pos_m: tuple[float, float, float]
    base_quat: tuple[float, float, float, float]
    free_joint: bool
    floor: str
    floor_z_m: float
    wheels: tuple[WheelFrame, WheelFrame]
    chassis_body: BodyMass
    chassis_others: tuple[BodyMass, ...]
    casters: tuple[str, ...]
    caster_forward_m: tuple[float, ...]
    removed: tuple[str, ...]
    params: RobotParams
    derived: tuple[Derived, ...]
    notes: tuple[str, ...]
    file_timestep_s: float = 0.002
    file_integrator: str = "euler"

    @property
    def name(self) -> str:
        """The file's name (for messages)."""
        return self.source.path.name


def quat_of(rot: np.ndarray) -> tuple[float, float, float, float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, float).ravel())
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


class RobotFrame:
    """The robot frame in the world of the file: origin ``o``, rotation ``r`` (columns x
    forward, y left, z up)."""

    def __init__(self, origin: np.ndarray, left: np.ndarray) -> None:
        self.o = origin
        fwd = np.cross(left, [0.0, 0.0, 1.0])
        self.r = np.column_stack([fwd, left, [0.0, 0.0, 1.0]])

    def point(self, p: np.ndarray) -> np.ndarray:
        return self.r.T @ (np.asarray(p, float) - self.o)

    def body(self, model: mujoco.MjModel, data: mujoco.MjData, b: int) -> BodyMass:
        rot = np.array(data.ximat[b], float).reshape(3, 3)
        world = rot @ np.diag(np.array(model.body_inertia[b], float)) @ rot.T
        local = self.r.T @ world @ self.r
        return BodyMass(name=mujoco.mj_id2name(model, _O.mjOBJ_BODY, b) or "",
                        mass_kg=float(model.body_mass[b]),
                        com_m=tuple(float(v) for v in self.point(data.xipos[b])),
                        inertia_kgm2=tuple(tuple(float(v) for v in row) for row in local))
