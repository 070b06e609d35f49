"""The contact forces a recording draws are MuJoCo's own: each wheel's captured contact force
(``MujocoPlant.capture``) is the external force MuJoCo's constraint solve puts on that wheel.

and a horizontal push leaves the contacts carrying the robot's weight.

Gaps found by the sampled mutation run of ``plants`` (docs/testing.md): the force's rotation
to the world frame with a tangent's sign flipped, and a push with a 1 N vertical part, passed
every test."""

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


@pytest.mark.parametrize("push_n", [0.0, 20.0])
def test_a_horizontal_push_leaves_the_contacts_carrying_the_robots_weight(push_n):
    """A push along x (``set_external_wrench(push, 0, 0)``) held for 20 periods from rest:
    the contacts' vertical forces add up to the robot's weight m g (to 2e-4 relative;
    measured 5.6e-5 with 20 N, from the chassis's pitching, 2e-13 without): a horizontal push
    has no vertical part (kills ``set_external_wrench`` with a 1 N vertical force)."""
    plant, period = _plant("plugin")
    m = plant.model
    weight_n = float(m.body_mass.sum()) * -float(m.opt.gravity[2])
    plant.set_external_wrench(push_n, 0.0, 0.0)
    for _ in range(20):
        plant.set_voltage(0.0, 0.0)
        plant.advance(period)
    force = plant.capture()[4]
    touching = ~np.isnan(force[:, 2])
    assert touching.sum() >= 3                       # both wheels and a caster
    assert float(force[touching, 2].sum()) == pytest.approx(weight_n, rel=2e-4)
