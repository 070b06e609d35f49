"""The MuJoCo plant's sensor values in one call: the live ``sensordata`` read by one
``struct.unpack_from`` (the simulation loop's hot path)."""

from __future__ import annotations

import struct
from collections.abc import Callable
from functools import partial
from operator import itemgetter

import numpy as np

from ddwmr_twin.plants.mujoco.model import RobotHandles

__all__ = ["sensor_reader"]


def sensor_reader(h: RobotHandles, sensordata: np.ndarray) -> Callable[[], tuple[float, ...]]:
    """A function returning the sensor values :meth:`MujocoPlant.observe` uses, read from the
    live ``sensordata`` in one call: chassis x, y; quaternion w, x, y, z; linear velocity x, y;
    yaw rate; wheel speeds (right, left); per wheel (right, left) angular velocity x, y and
    linear velocity x, y (Python floats; one ``struct.unpack_from`` that skips the rest)."""
    pa, qa, la = h.pos_adr, h.quat_adr, h.linvel_adr
    wheels = [a + i for side in range(2)
              for a in (h.wheel_angvel_adr[side], h.wheel_linvel_adr[side]) for i in (0, 1)]
    adr = [pa, pa + 1, qa, qa + 1, qa + 2, qa + 3, la, la + 1, h.angvel_adr + 2,
           *h.wheel_speed_adr, *wheels]
    if sorted(set(adr)) != adr:       # not in the model's order: pick them from a list
        pick = itemgetter(*adr)
        return lambda: pick(sensordata.tolist())
    fmt, prev = "=", -1
    for a in adr:
        gap = a - prev - 1
        fmt += f"{8 * gap}xd" if gap else "d"
        prev = a
    return partial(struct.Struct(fmt).unpack_from, memoryview(sensordata))
