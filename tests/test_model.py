"""The compiled MuJoCo model equals the parameters; named elements are found or refused."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from ddwmr_twin.errors import ModelError, ParameterError
from ddwmr_twin.io.resources import model_path
from ddwmr_twin.model.names import DEFAULT_INTEGRATOR, DEFAULT_TIMESTEP_S
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams
from ddwmr_twin.plants.mujoco.actuators import ACTUATORS, NativeDCMotor, make_actuator
from ddwmr_twin.plants.mujoco.model import (
    CHASSIS_INERTIA_RATIO,
    INTEGRATORS,
    RobotHandles,
    build_model,
    build_spec,
    compile_spec,
)
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin

NAMES = {
    mujoco.mjtObj.mjOBJ_BODY: ("chassis", "right_wheel", "left_wheel"),
    mujoco.mjtObj.mjOBJ_JOINT: ("chassis_free", "right_wheel", "left_wheel"),
    mujoco.mjtObj.mjOBJ_GEOM: ("floor", "caster", "right_wheel_contact", "left_wheel_contact",
                               "right_wheel_tyre", "left_wheel_tyre", "right_wheel_spoke",
                               "left_wheel_spoke"),
    mujoco.mjtObj.mjOBJ_ACTUATOR: ("right_wheel_torque", "left_wheel_torque"),
    mujoco.mjtObj.mjOBJ_SENSOR: ("chassis_pos", "chassis_quat", "chassis_linvel",
                                 "chassis_angvel", "right_wheel_speed", "left_wheel_speed"),
    mujoco.mjtObj.mjOBJ_SITE: ("chassis_origin",),
}

PERTURBED = PAPER_PARAMS.with_overrides({
    "chassis_mass_kg": 13.5, "chassis_yaw_inertia_kgm2": 0.42, "half_track_m": 0.22,
    "com_offset_m": 0.04, "caster_distance_m": 0.27, "caster_radius_m": 0.02,
    "right": {"wheel_radius_m": 0.07, "wheel_mass_kg": 0.6, "wheel_inertia_kgm2": 0.00026},
    "left": {"wheel_radius_m": 0.065, "wheel_mass_kg": 0.45, "wheel_inertia_kgm2": 0.00017},
    "contact": {"wheel_friction": 1.2, "wheel_solref_timeconst_s": 0.004,
                "wheel_solref_dampratio": 0.9},
})
CASES = [pytest.param(PAPER_PARAMS, id="nominal"), pytest.param(PERTURBED, id="per-side")]


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    assert i >= 0, f"{name} missing"
    return i


@pytest.mark.parametrize("params", CASES)
def test_mass_properties_equal_parameters(params: RobotParams) -> None:
    m = build_model(params)
    body = lambda name: _id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
    c = body("chassis")
    izz = params.chassis_yaw_inertia_kgm2 - params.chassis_mass_kg * params.com_offset_m**2
    assert m.body_mass[c] == pytest.approx(params.chassis_mass_kg, rel=1e-12)
    np.testing.assert_allclose(m.body_ipos[c], [params.com_offset_m, 0, 0], atol=1e-12)
    np.testing.assert_allclose(m.body_iquat[c], [1, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(
        m.body_inertia[c], [CHASSIS_INERTIA_RATIO * izz, CHASSIS_INERTIA_RATIO * izz, izz],
        rtol=1e-12)
    for side, y_sign in (("right", -1.0), ("left", 1.0)):
        d = params.side(side)
        w = body(f"{side}_wheel")
        assert m.body_mass[w] == pytest.approx(d.wheel_mass_kg, rel=1e-12)
        np.testing.assert_allclose(m.body_ipos[w], 0.0, atol=1e-12)
        np.testing.assert_allclose(m.body_iquat[w], [1, 0, 0, 0], atol=1e-12)
        np.testing.assert_allclose(  # hinge about body y: J_W; diameters: J_W/2
            m.body_inertia[w], [d.wheel_inertia_kgm2 / 2, d.wheel_inertia_kgm2,
                                d.wheel_inertia_kgm2 / 2], rtol=1e-12)
        assert m.body_pos[w][1] == pytest.approx(y_sign * params.half_track_m, rel=1e-12)
        g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_wheel_contact")
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert m.geom_size[g][0] == pytest.approx(d.wheel_radius_m, rel=1e-12)
        assert m.geom_friction[g][0] == pytest.approx(params.contact.wheel_friction, rel=1e-12)
        np.testing.assert_allclose(m.geom_solref[g], [params.contact.wheel_solref_timeconst_s,
                                                      params.contact.wheel_solref_dampratio])
        assert m.geom_condim[g] == 3 and m.geom_priority[g] == 1
    caster = _id(m, mujoco.mjtObj.mjOBJ_GEOM, "caster")
    assert m.geom_size[caster][0] == pytest.approx(params.caster_radius_m, rel=1e-12)
    assert m.geom_pos[caster][0] == pytest.approx(params.caster_distance_m, rel=1e-12)
    assert m.geom_condim[caster] == 1 and m.geom_priority[caster] == 1


@pytest.mark.parametrize("params", CASES)
def test_totals_from_compiled_model(params: RobotParams) -> None:
    """Total mass and yaw inertia about the axle midpoint, computed by MuJoCo's kinematics."""
    m = build_model(params)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert m.body_mass.sum() == pytest.approx(params.total_mass_kg, rel=1e-12)
    origin = d.site_xpos[_id(m, mujoco.mjtObj.mjOBJ_SITE, "chassis_origin")]
    j = 0.0
    for b in range(1, m.nbody):
        rot = d.ximat[b].reshape(3, 3)
        inertia_world = rot @ np.diag(m.body_inertia[b]) @ rot.T
        dx, dy = d.xipos[b][:2] - origin[:2]
        j += inertia_world[2, 2] + m.body_mass[b] * (dx * dx + dy * dy)
    assert j == pytest.approx(params.total_yaw_inertia_kgm2, rel=1e-12)


@pytest.mark.parametrize("params", CASES)
def test_geometry_touches_floor_at_reset(params: RobotParams) -> None:
    # Wheels of different radii and the caster all start exactly on the floor.
    m = build_model(params)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for name in ("right_wheel_contact", "left_wheel_contact", "caster"):
        g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert d.geom_xpos[g][2] - m.geom_size[g][0] == pytest.approx(0.0, abs=1e-12), name
    for side in ("right", "left"):
        g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_wheel_contact")
        assert d.geom_xpos[g][2] == pytest.approx(params.side(side).wheel_radius_m, abs=1e-12)


def test_every_named_element_exists() -> None:
    m = build_model(PAPER_PARAMS)
    for kind, names in NAMES.items():
        for name in names:
            _id(m, kind, name)
    h = RobotHandles.resolve(m)
    assert h.wheel_dof[0] != h.wheel_dof[1]
    assert m.nu == 2 and m.na == 0


def test_raw_xml_loads_and_holds_nominal_values() -> None:
    ensure_plugin()                       # the file's wheel actuators are plugin instances
    m = mujoco.MjModel.from_xml_path(str(model_path()))
    for kind, names in NAMES.items():
        for name in names:
            _id(m, kind, name)
    c = _id(m, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    assert m.body_mass[c] == pytest.approx(PAPER_PARAMS.chassis_mass_kg)
    # the file's option is the twin's default (model.names), so MuJoCo's viewer steps alike
    assert m.opt.timestep == DEFAULT_TIMESTEP_S
    assert m.opt.integrator == INTEGRATORS[DEFAULT_INTEGRATOR]
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    m2 = build_model(PAPER_PARAMS)
    np.testing.assert_allclose(m.body_mass, m2.body_mass, rtol=1e-12)
    np.testing.assert_allclose(m.body_inertia, m2.body_inertia, rtol=1e-12)
    np.testing.assert_allclose(m.body_ipos, m2.body_ipos, atol=1e-12)


@pytest.mark.parametrize(("kind", "name"), [
    ("sensor", "chassis_quat"), ("sensor", "right_wheel_speed"),
    ("actuator", "left_wheel_torque"), ("site", "chassis_origin")])
def test_missing_named_element_is_model_error(kind: str, name: str) -> None:
    spec = build_spec(PAPER_PARAMS).copy()
    element = getattr(spec, kind)(name)
    if kind == "site":
        # the frame sensors refer to the site; rename it instead of deleting it
        element.name = "renamed"
        with pytest.raises(ModelError):
            RobotHandles.resolve(compile_spec(spec))
        return
    spec.delete(element)
    with pytest.raises(ModelError, match=name):
        RobotHandles.resolve(compile_spec(spec))


def test_compile_failure_is_model_error() -> None:
    spec = build_spec(PAPER_PARAMS)
    spec.body("chassis").mass = -1.0
    with pytest.raises(ModelError, match="could not compile"):
        compile_spec(spec)


def test_native_configure_spec_without_actuator_is_model_error() -> None:
    spec = build_spec(PAPER_PARAMS, wheel_actuators="torque")
    spec.delete(spec.actuator("right_wheel_torque"))
    with pytest.raises(ModelError, match="right_wheel_torque"):
        NativeDCMotor(PAPER_PARAMS).configure_spec(spec)


@pytest.mark.parametrize("params", CASES)
def test_native_dcmotor_mapping(params: RobotParams) -> None:
    """The native backend's compiled dcmotors carry the exact mapping of docs/model.md."""
    assert ACTUATORS["native"] is NativeDCMotor
    plant = MujocoPlant(params, actuator="native")
    m = plant.model
    assert m.na == 2
    for side, a in zip(("right", "left"), plant.handles.actuator, strict=True):
        d = params.side(side)
        assert m.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_DCMOTOR
        assert m.actuator_trnid[a][0] == _id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{side}_wheel")
        assert m.actuator_gear[a][0] == pytest.approx(d.gear_ratio, rel=1e-12)
        assert m.actuator_damping[a] == pytest.approx(
            d.gear_efficiency * d.viscous_friction_nms, rel=1e-12)
        assert m.actuator_actearly[a]
        # gainprm = [R, K] with K = √(η K_t K_e); dynprm[0] = L/R
        assert m.actuator_gainprm[a][0] == pytest.approx(d.resistance_ohm, rel=1e-12)
        assert m.actuator_gainprm[a][1] == pytest.approx(
            math.sqrt(d.gear_efficiency * d.torque_constant_nm_per_a * d.ke_vs), rel=1e-12)
        assert m.actuator_dynprm[a][0] == pytest.approx(d.inductance_h / d.resistance_ohm,
                                                        rel=1e-12)
    # supply clip before the √η scaling of the command
    assert plant.set_voltage(30.0, -30.0) == (24.0, -24.0)
    c = math.sqrt(params.right.gear_efficiency)
    assert plant.data.ctrl[plant.handles.actuator[0]] == pytest.approx(24.0 * c, rel=1e-12)


def test_native_refuses_current_limit() -> None:
    p = dataclasses.replace(PAPER_PARAMS, current_limit_a=5.0)
    with pytest.raises(ParameterError, match="current_limit_a"):
        make_actuator("native", p)
    with pytest.raises(ParameterError, match="current_limit_a"):
        MujocoPlant(p, actuator="native")
    MujocoPlant(p, actuator="python")          # ours supports it, in Python
    MujocoPlant(p, actuator="plugin")          # and as the plugin


def test_unknown_actuator_is_parameter_error() -> None:
    with pytest.raises(ParameterError, match=r"'bogus'.*native.*python"):
        make_actuator("bogus", PAPER_PARAMS)
