"""What the twin tells the user about a robot derived from their MJCF file: each derived
figure under the parameter it names with that parameter's value and unit, a flipped wheel
axis said, what drove the wheels in the file listed, the refusals naming the culprits, and a
wheel written with Euler angles scaled like one written with a quaternion.

Gaps found by the sampled mutation run of ``plants`` (docs/testing.md): each test fails on
the mutant named in its docstring."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest
from robot_files import CAR, CAR_TEXT, HEAVY, LEFT_WHEEL, PAPER, car_variant

from ddwmr_twin.errors import RobotFileError
from ddwmr_twin.plants.mujoco.robot.build import build_robot_spec
from ddwmr_twin.plants.mujoco.robot.derive import derive
from ddwmr_twin.plants.mujoco.robot.source import RobotSource
from ddwmr_twin.sim.scenario import PlantConfig

NAMES = {CAR: ("car", ("right", "left")),
         HEAVY: ("base", ("wheel_right_joint", "wheel_left_joint")),
         PAPER: ("chassis", ("right_wheel", "left_wheel"))}

UNIT_OF_SUFFIX = {"_kgm2": "kg·m²", "_kg": "kg", "_m": "m", "_nms": "N·m·s/rad",
                  "_nm": "N·m", "_s": "s", "_v": "V"}
"""The unit a parameter's name says (docs: SI units stated in names)."""


def _parameter(params, key: str) -> float:
    """The value of ``key`` (``right.wheel_radius_m``) in ``params``; K_e unset is K_t."""
    obj = params
    for part in key.split("."):
        owner, obj = obj, getattr(obj, part)
    if obj is None and part == "back_emf_constant_vs":
        return owner.ke_vs
    return float(obj)


@pytest.mark.parametrize("path", [CAR, HEAVY, PAPER], ids=["car", "heavy_base", "paper"])
def test_every_derived_figure_is_the_parameter_it_names_in_the_unit_its_name_says(path):
    """Each derived row's key is a parameter of the derived robot holding the row's value;
    the unit of a row read from the file is the one its name's suffix says (kills
    ``figures._rows`` mutants renaming ``chassis_mass_kg`` or the half-track's unit)."""
    robot = derive(RobotSource(path, *NAMES[path]))
    keys = [d.key for d in robot.derived]
    assert len(keys) == len(set(keys))
    assert {"chassis_mass_kg", "half_track_m", "right.wheel_radius_m",
            "left.wheel_radius_m"} <= set(keys)
    for d in robot.derived:
        assert _parameter(robot.params, d.key) == d.value, d.key
        if "Table 2" in d.source:
            continue                    # not read from the file: the paper's figures
        suffix = next((s for s in UNIT_OF_SUFFIX if d.key.endswith(s)), None)
        if suffix is not None:
            assert d.unit == UNIT_OF_SUFFIX[suffix], d.key


def test_a_flipped_wheel_axis_is_said_in_that_wheels_radius_row(tmp_path):
    """The left wheel's body turned so its z axis points right: its radius row says the
    axis was flipped, the right wheel's does not (kills ``_rows``' flip text dropped)."""
    path = car_variant(tmp_path, "left_frame_flipped",
                       (LEFT_WHEEL, LEFT_WHEEL.replace('zaxis="0 1 0"', 'zaxis="0 -1 0"')))
    rows = {d.key: d.source for d in derive(RobotSource(path, "car", ("right", "left"))).derived}
    assert "axis flipped" in rows["left.wheel_radius_m"]
    assert "axis flipped" not in rows["right.wheel_radius_m"]
    plain = {d.key: d.source for d in derive(RobotSource(CAR, "car", ("right", "left"))).derived}
    assert "axis flipped" not in plain["left.wheel_radius_m"]


def test_the_derived_robot_lists_what_drove_its_wheels_in_the_file():
    """The car drives its wheels with two motors on two fixed tendons: the derived robot says
    it took away those actuators and tendons by their names in the file (kills
    ``figures.design`` passing ``removed=None``)."""
    m = mujoco.MjModel.from_xml_path(str(CAR))
    actuators = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(m.nu)]
    tendons = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, t) for t in range(m.ntendon)]
    removed = " ".join(derive(RobotSource(CAR, "car", ("right", "left"))).removed)
    for name in [*actuators, *tendons]:
        assert re.search(rf"\b{name}\b", removed), (name, removed)
    assert "actuator" in removed and "tendon" in removed


def test_two_wheels_at_the_same_place_are_refused_naming_both(tmp_path):
    """Both wheel bodies at one place: a RobotFileError naming both wheel joints (kills
    ``figures.design`` raising without its message)."""
    path = car_variant(tmp_path, "wheels_together",
                       (LEFT_WHEEL, LEFT_WHEEL.replace('pos="-.07 .06 0"', 'pos="-.07 -.06 0"')))
    with pytest.raises(RobotFileError, match=r"'right' and 'left' are at the same place"):
        derive(RobotSource(path, "car", ("right", "left")))


def test_an_unknown_chassis_lists_the_first_bodies_and_counts_the_rest(tmp_path):
    """A file of 20 named bodies and a chassis name that is none of them: the error lists the
    first 12 and says how many more there are (8; kills ``_listing``'s count mutated)."""
    extra = "".join(f'<body name="crate{i}" pos="{i} 2 0.1"><geom type="box" size=".05 .05 '
                    f'.05"/></body>' for i in range(17))
    path = car_variant(tmp_path, "crates", ("</worldbody>", extra + "</worldbody>"))
    m = mujoco.MjModel.from_xml_path(str(path))
    n_bodies = m.nbody - 1
    assert n_bodies == 20
    with pytest.raises(RobotFileError, match=r"robot\.chassis 'lorry'") as err:
        derive(RobotSource(path, "lorry", ("right", "left")))
    assert f"and {n_bodies - 12} more" in str(err.value)
    assert "'crate16'" not in str(err.value)


def test_a_wheel_geom_turned_by_euler_angles_about_its_axis_scales_like_the_plain_one(
        tmp_path):
    """The right wheel's cylinder written with ``euler="0 0 40"`` (a turn about its own axis:
    the same wheel): a 10 % larger wheel radius gives the plain car's compiled wheel
    geometry, to 1e-12 (kills ``scaling._scale`` dropping the Euler angles' quaternion)."""
    assert CAR_TEXT.count('<geom class="wheel"/>') == 2
    right = '<joint name="right"/>\n        <geom class="wheel"/>'
    turned = car_variant(tmp_path, "euler_wheel", (right, right.replace(
        'class="wheel"/>', 'class="wheel" euler="0 0 40"/>')))
    sizes = []
    for path in (CAR, turned):
        robot = derive(RobotSource(path, "car", ("right", "left")))
        p = robot.params
        p = p.with_overrides({"right": {"wheel_radius_m": 1.1 * p.right.wheel_radius_m}})
        spec, names = build_robot_spec(robot, p, timestep_s=PlantConfig().timestep_s,
                                       integrator="implicitfast", wheel_actuators="torque")
        m = spec.compile()
        body = int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT,
                                                  names.wheel_joints[0])])
        geoms = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == body]
        sizes.append(np.array([m.geom_size[g] for g in geoms]))
        assert m.geom_size[geoms[0]][0] == pytest.approx(p.right.wheel_radius_m, rel=1e-12)
    np.testing.assert_allclose(sizes[1], sizes[0], rtol=1e-12)


@pytest.mark.parametrize("kind", ["cylinder", "capsule"])
@pytest.mark.parametrize("orientation", ['zaxis="0 1 0"', 'euler="90 0 0"', 'zaxis="1 0 0"'])
def test_a_cylinder_caster_lying_on_its_side_is_a_roller_of_its_radius(tmp_path, kind,
                                                                      orientation):
    """The car's sphere caster replaced by a cylinder or capsule of the same radius lying on
    its side (axis across or along the car): its lowest point is its radius below its centre,
    at the same distance ahead of the axle as the sphere's, the middle of the line it rests on
    (to 1e-12). Before, an axis level to rounding (its down component ±1e-17) put the point
    at one end: 0.14 m instead of 0.15 m along the car (found from ``geometry.lowest_point``'s
    surviving mutant that divides the axial term by the sign of that component)."""
    sphere = 'type="sphere" size=".015"'
    cylinder = f'type="{kind}" size=".015 .01" {orientation}'
    path = car_variant(tmp_path, "roller", (sphere, cylinder))
    roller = derive(RobotSource(path, "car", ("right", "left"))).params
    ball = derive(RobotSource(CAR, "car", ("right", "left"))).params
    assert roller.caster_radius_m == pytest.approx(0.015, abs=1e-12)
    assert roller.caster_distance_m == pytest.approx(ball.caster_distance_m, abs=1e-12)
