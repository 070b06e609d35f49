"""What a failed MuJoCo run says: MuJoCo's own warning text on a numerical instability and
the chassis's actual tilt when it tipped over, on both actuator paths (the plugin's C period
and the Python layer's steps).

Gaps found by the sampled mutation run of ``plants`` (docs/testing.md): the message's
``; MuJoCo: …`` detail dropped, and the tilt computed from x² − y² instead of x² + y²."""

from __future__ import annotations

import dataclasses
import math
import re

import mujoco
import numpy as np
import pytest

from ddwmr_twin import load_scenario
from ddwmr_twin.errors import SimulationError
from ddwmr_twin.plants.mujoco.checks import TIP_OVER_TILT_RAD
from ddwmr_twin.sim.loop import make_plant

ACTUATORS = ["plugin", "python"]


def _plant(actuator: str):
    sc = load_scenario("circle")
    sc = sc.with_changes(plant=dataclasses.replace(sc.plant, actuator=actuator))
    return make_plant(sc), 1.0 / sc.controller.rate_hz


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_an_instability_error_carries_mujocos_own_warning_text(actuator):
    """A NaN chassis velocity: the SimulationError names the warning and DOF and ends with
    MuJoCo's own text for it (the QVEL warning at DOF 0)."""
    plant, period = _plant(actuator)
    plant.advance(period)
    plant.data.qvel[0] = np.nan
    with pytest.raises(SimulationError) as exc:
        plant.advance(period)
    text = str(exc.value)
    assert "mjWARN_BADQVEL" in text
    detail = re.search(r"; MuJoCo: (.+)$", text)
    assert detail is not None, text
    assert "QVEL" in detail.group(1) and "DOF 0" in detail.group(1)


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_a_tipped_over_error_gives_the_chassis_tilt_it_ended_the_period_with(actuator):
    """The chassis turned 1.0 rad about a horizontal diagonal (so both the quaternion's x and
    y are non-zero): the error's tilt is the angle between the chassis z axis and the vertical
    at the end of that period, from MuJoCo's own rotation matrix (to the message's 1e-3)."""
    plant, period = _plant(actuator)
    q = plant.handles.free_qpos
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, axis, 1.0)
    plant.data.qpos[q + 3:q + 7] = quat
    mujoco.mj_forward(plant.model, plant.data)
    with pytest.raises(SimulationError, match="tipped over") as exc:
        plant.advance(period)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, plant.data.qpos[q + 3:q + 7])
    tilt = math.acos(mat[8])
    assert tilt > TIP_OVER_TILT_RAD
    said = float(re.search(r"tilt = ([0-9.]+) rad", str(exc.value)).group(1))
    assert said == pytest.approx(tilt, abs=6e-4)

