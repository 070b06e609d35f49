"""The contact forces a recording draws are MuJoCo's own: each wheel's captured contact force
(``MujocoPlant.capture``) is the external force MuJoCo's constraint solve puts on that wheel.

Gap found by the sampled mutation run of ``plants`` (docs/testing.md): the force's rotation
to the world frame with a tangent's sign flipped passed every test."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from ddwmr_twin import load_scenario
from ddwmr_twin.sim.loop import make_plant


def _plant(actuator: str):
    sc = load_scenario("circle")
    sc = sc.with_changes(plant=dataclasses.replace(sc.plant, actuator=actuator))
    return make_plant(sc), 1.0 / sc.controller.rate_hz


@pytest.mark.parametrize("volts", [(12.0, 4.0), (-6.0, 10.0)])
def test_captured_wheel_contact_forces_are_mujocos_external_forces_on_the_wheels(volts):
    """Accelerating and turning (unequal voltages, so both tangential friction components
    are non-zero): each wheel's captured contact force is the external force MuJoCo itself
    puts on that wheel body (``mj_rnePostConstraint``'s ``cfrc_ext``, world frame), to 1e-12
    relative of the wheel's normal force (kills ``capture_into``'s force rotation with a
    tangent's sign flipped; measured: bit-equal here, the margin is for summation order)."""
    plant, period = _plant("plugin")
    for _ in range(5):
        plant.set_voltage(*volts)
        plant.advance(period)
    _, _, _, _, force, normal, _ = plant.capture()
    m, d = plant.model, plant.data
    mujoco.mj_rnePostConstraint(m, d)
    for k in range(2):
        joint = plant.handles.wheel_qpos[k]
        body = int(m.jnt_bodyid[next(j for j in range(m.njnt) if m.jnt_qposadr[j] == joint)])
        external = d.cfrc_ext[body][3:]
        assert normal[k] > 1.0
        assert abs(external[0]) > 1e-3 * normal[k] and abs(external[1]) > 1e-3 * normal[k]
        np.testing.assert_allclose(force[k], external, rtol=0, atol=1e-12 * normal[k])
