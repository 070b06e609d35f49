"""A user's MJCF robot: the design model derived from the file equals MuJoCo's own figures,
the plant built from the file has the parameters written in, and the file's conventions
(wheel axes either way, a frame off the axle, names found by shape) do not change the robot.

Fixtures: MuJoCo's example car (tests/data/car), the hand-written heavy base and the paper's
robot (models/)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from robot_files import CAR, HEAVY, LEFT_WHEEL, PAPER, WHEEL_GEOM, car_variant

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.plants.mujoco.robot.build import build_robot_spec
from ddwmr_twin.plants.mujoco.robot.derive import derive
from ddwmr_twin.plants.mujoco.robot.source import RobotSource
from ddwmr_twin.sim.scenario import PlantConfig

NAMES = {CAR: ("car", ("right", "left")),
         HEAVY: ("base", ("wheel_right_joint", "wheel_left_joint")),
         PAPER: ("chassis", ("right_wheel", "left_wheel"))}
CASTER = {CAR: "front wheel", HEAVY: "caster_left_ball", PAPER: "caster"}

_B, _J, _G = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_GEOM
TIMESTEP_S = PlantConfig().timestep_s       # the twin's default


def _subtree(m: mujoco.MjModel, root: int) -> list[int]:
    out = [root]
    for b in range(root + 1, m.nbody):
        if m.body_parentid[b] in out:
            out.append(b)
    return out


def _mujoco_figures(path) -> dict[str, float]:
    """The figures straight from MuJoCo on the file as it is (``MjModel.from_xml_path``,
    ``mj_forward``, the mass matrix of ``mj_fullM``): no code of the twin."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    chassis_name, wheels = NAMES[path]
    chassis = mujoco.mj_name2id(m, _B, chassis_name)
    j = [mujoco.mj_name2id(m, _J, w) for w in wheels]
    wb = [int(m.jnt_bodyid[k]) for k in j]
    group = [b for b in _subtree(m, chassis) if b not in wb]
    anchors = np.array([d.xanchor[k] for k in j])
    mid = anchors.mean(axis=0)
    left = (anchors[1] - anchors[0]) / np.linalg.norm(anchors[1] - anchors[0])
    fwd = np.cross(left, [0.0, 0.0, 1.0])
    mass = float(m.body_mass[group].sum())
    com = (m.body_mass[group, None] * d.xipos[group]).sum(axis=0) / mass
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    dof = int(m.jnt_dofadr[int(m.body_jntadr[chassis])])
    # the free joint's yaw dof is about the chassis frame's origin (these frames are level):
    # move it to the vertical through the axle midpoint through the whole robot's centre
    total = float(m.body_subtreemass[chassis])
    c_all = d.subtree_com[chassis]
    o = d.xpos[chassis]
    yaw = (full[dof + 5, dof + 5] - total * np.sum((c_all - o)[:2] ** 2)
           + total * np.sum((c_all - mid)[:2] ** 2))
    caster = mujoco.mj_name2id(m, _G, CASTER[path])
    out = {
        "chassis_mass_kg": mass,
        "com_offset_m": float((com - mid) @ fwd),
        "half_track_m": 0.5 * float(np.linalg.norm(anchors[1] - anchors[0])),
        "caster_distance_m": float((d.geom_xpos[caster] - mid) @ fwd),
        "caster_radius_m": float(m.geom_size[caster, 0]),
        "total_mass_kg": float(m.body_subtreemass[chassis]),
        "total_yaw_inertia_kgm2": float(yaw),
    }
    for side, k, b in zip(("right", "left"), j, wb, strict=True):
        wdof = int(m.jnt_dofadr[k])
        tyre = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b and m.geom_contype[g]]
        out[f"{side}.wheel_mass_kg"] = float(m.body_mass[b])
        out[f"{side}.wheel_inertia_kgm2"] = float(full[wdof, wdof])   # incl. armature
        out[f"{side}.wheel_damping_nms"] = float(m.dof_damping[wdof])
        out[f"{side}.wheel_radius_m"] = float(m.geom_size[tyre[0], 0])
    return out


def _twin_figures(params) -> dict[str, float]:
    out = {k: getattr(params, k) for k in ("chassis_mass_kg", "com_offset_m", "half_track_m",
                                           "caster_distance_m", "caster_radius_m",
                                           "total_mass_kg", "total_yaw_inertia_kgm2")}
    for side in ("right", "left"):
        s = params.side(side)
        for k in ("wheel_mass_kg", "wheel_inertia_kgm2", "wheel_damping_nms",
                  "wheel_radius_m"):
            out[f"{side}.{k}"] = getattr(s, k)
    return out


@pytest.mark.parametrize("path", [CAR, HEAVY, PAPER], ids=["car", "heavy_base", "paper"])
def test_derived_design_model_equals_mujocos_own_figures_to_1e_12(path):
    """Masses, anchors, inertias (the yaw inertia from MuJoCo's own mass matrix), radii,
    damping: the twin's derivation against MuJoCo on the unchanged file, to rounding
    (measured: largest difference 1.4e-17, 5.3e-16 relative; 1e-12 for another platform's
    rounding; it was 1e-9)."""
    robot = derive(RobotSource(path, *NAMES[path]))
    mine, theirs = _twin_figures(robot.params), _mujoco_figures(path)
    for key, v in theirs.items():
        assert mine[key] == pytest.approx(v, abs=1e-12, rel=1e-12), key


def test_the_paper_robot_through_the_general_front_end_is_table_2():
    """models/ddwmr.xml found by shape: every mechanical figure of Table 2 and the twin's
    extras (caster, contact) comes back (the yaw inertia about the axle: 0.3125 + 15·0.05²)."""
    robot = derive(RobotSource(PAPER))
    assert robot.by_shape == ("chassis", "wheels")
    assert robot.source.chassis == "chassis"
    assert robot.source.wheels == ("right_wheel", "left_wheel")
    p, q = robot.params, PAPER_PARAMS
    for key in ("chassis_mass_kg", "chassis_yaw_inertia_kgm2", "half_track_m",
                "com_offset_m", "caster_distance_m", "caster_radius_m"):
        assert getattr(p, key) == pytest.approx(getattr(q, key), rel=1e-12, abs=1e-15), key
    for side in ("right", "left"):
        for key in ("wheel_radius_m", "wheel_mass_kg", "wheel_inertia_kgm2"):
            assert getattr(p.side(side), key) == pytest.approx(getattr(q.side(side), key),
                                                               rel=1e-12), key
        assert p.side(side).wheel_damping_nms == 0.0
    assert p.contact == q.contact
    assert robot.removed == ("actuators right_wheel_torque, left_wheel_torque",)


def _compiled(robot, params, kind="torque"):
    spec, names = build_robot_spec(robot, params, timestep_s=TIMESTEP_S, integrator="implicitfast",
                                   wheel_actuators=kind)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return m, d, full, names


def _plant_figures(m, d, full, names) -> dict[str, float]:
    chassis = mujoco.mj_name2id(m, _B, names.chassis)
    j = [mujoco.mj_name2id(m, _J, n) for n in names.wheel_joints]
    wb = [int(m.jnt_bodyid[k]) for k in j]
    group = [b for b in _subtree(m, chassis) if b not in wb]
    mass = float(m.body_mass[group].sum())
    com = (m.body_mass[group, None] * d.xipos[group]).sum(axis=0) / mass
    dof = int(m.jnt_dofadr[int(m.body_jntadr[chassis])])
    base = d.xpos[chassis]
    out = {"total_mass_kg": full[dof, dof], "total_yaw_inertia_kgm2": full[dof + 5, dof + 5],
           "chassis_mass_kg": mass, "com_offset_m": float(com[0] - base[0]),
           "half_track_m": 0.5 * float(d.xanchor[j[1]][1] - d.xanchor[j[0]][1]),
           "base_height_m": float(base[2]),
           "axle_midpoint_x_m": float(0.5 * (d.xanchor[j[0]][0] + d.xanchor[j[1]][0])),
           "axle_midpoint_z_m": float(0.5 * (d.xanchor[j[0]][2] + d.xanchor[j[1]][2]))}
    for side, k in zip(("right", "left"), j, strict=True):
        w = int(m.jnt_dofadr[k])
        out[f"{side}.wheel_inertia_kgm2"] = full[w, w]
        out[f"{side}.wheel_axis_y"] = float(d.xaxis[k][1])
        out[f"{side}.wheel_damping_nms"] = float(m.dof_damping[w])
    return out


@pytest.mark.parametrize("path", [CAR, HEAVY], ids=["car", "heavy_base"])
@pytest.mark.parametrize("changed", [False, True], ids=["derived", "overridden"])
def test_the_plant_model_has_the_parameters_written_in(path, changed):
    """The compiled plant (MuJoCo's mass matrix at rest, anchors, axes) against the parameters,
    as derived and with mass, centre of mass, yaw inertia, half-track, wheel radii, masses,
    inertias and damping all changed: total mass, yaw inertia about the axle midpoint, wheel
    inertia about the axle (armature included) to 1e-9 (measured ≤ 2e-15); the robot frame at
    the axle midpoint at wheel-centre height above the floor; both wheel axes pointing left."""
    robot = derive(RobotSource(path, *NAMES[path]))
    p = robot.params
    if changed:
        p = p.with_overrides({
            "chassis_mass_kg": 1.3 * p.chassis_mass_kg, "com_offset_m": 0.8 * p.com_offset_m,
            "chassis_yaw_inertia_kgm2": 1.1 * p.chassis_yaw_inertia_kgm2,
            "half_track_m": 1.1 * p.half_track_m,
            "right": {"wheel_radius_m": 1.05 * p.right.wheel_radius_m,
                      "wheel_inertia_kgm2": 1.2 * p.right.wheel_inertia_kgm2,
                      "wheel_damping_nms": 0.02},
            "left": {"wheel_mass_kg": 0.9 * p.left.wheel_mass_kg}})
    got = _plant_figures(*_compiled(robot, p))
    # rounding only (measured at most 5.4e-15 relative, 2.8e-17 m): 1e-12 (it was 1e-9)
    assert got["total_mass_kg"] == pytest.approx(p.total_mass_kg, rel=1e-12)
    assert got["total_yaw_inertia_kgm2"] == pytest.approx(p.total_yaw_inertia_kgm2, rel=1e-12)
    assert got["chassis_mass_kg"] == pytest.approx(p.chassis_mass_kg, rel=1e-12)
    assert got["com_offset_m"] == pytest.approx(p.com_offset_m, abs=1e-12)
    assert got["half_track_m"] == pytest.approx(p.half_track_m, abs=1e-12)
    r_mean = 0.5 * (p.right.wheel_radius_m + p.left.wheel_radius_m)
    assert got["base_height_m"] == pytest.approx(robot.floor_z_m + r_mean, abs=1e-12)
    assert abs(got["axle_midpoint_x_m"]) < 1e-12
    assert got["axle_midpoint_z_m"] == pytest.approx(got["base_height_m"], abs=1e-12)
    for side in ("right", "left"):
        s = p.side(side)
        assert got[f"{side}.wheel_inertia_kgm2"] == pytest.approx(s.wheel_inertia_kgm2, rel=1e-12)
        assert got[f"{side}.wheel_axis_y"] == pytest.approx(1.0, abs=1e-12)
        assert got[f"{side}.wheel_damping_nms"] == pytest.approx(s.wheel_damping_nms)


def test_unchanged_parameters_leave_the_files_own_robot():
    """With the derived parameters the plant's bodies are the file's: every body's mass and
    inertia as MuJoCo compiles the file (to 1e-12), the geoms at their places in the world."""
    robot = derive(RobotSource(CAR, *NAMES[CAR]))
    m, d, _, _ = _compiled(robot, robot.params)
    f = mujoco.MjModel.from_xml_path(str(CAR))
    fd = mujoco.MjData(f)
    mujoco.mj_forward(f, fd)
    for b in range(1, f.nbody):
        name = mujoco.mj_id2name(f, _B, b)
        k = mujoco.mj_name2id(m, _B, name)
        assert m.body_mass[k] == pytest.approx(f.body_mass[b], rel=1e-12), name
        assert np.sort(m.body_inertia[k]) == pytest.approx(np.sort(f.body_inertia[b]),
                                                           rel=1e-12), name   # 9.5e-15
    # the car's file puts its origin 0.07 m ahead of the axle: the plant's frame is the axle
    shift = np.array([-0.07, 0.0, 0.0])
    for g in range(f.ngeom):
        if f.geom_bodyid[g] == 0:
            continue
        assert d.geom_xpos[g] == pytest.approx(fd.geom_xpos[g] - shift, abs=1e-12), g
    assert m.nu == 2 and m.ntendon == 0       # the tendon motors gone, our two motors on


def test_the_file_fixes_the_caster_and_a_mesh_wheel_keeps_its_radius(tmp_path):
    """A different caster place is refused (it is the file's geometry); a wheel whose tyre is
    a mesh (a 48-sided prism) rolls on its mean extent, the perimeter over 2π, and cannot be
    given another radius (the twin cannot scale a mesh)."""
    robot = derive(RobotSource(CAR, *NAMES[CAR]))
    with pytest.raises(ParameterError, match=r"caster_distance_m .* the file.s geometry"):
        build_robot_spec(robot, robot.params.with_overrides({"caster_distance_m": 0.2}),
                         timestep_s=TIMESTEP_S, integrator="implicitfast", wheel_actuators="torque")
    sides = 48
    verts = " ".join(f"{0.03 * math.cos(a):.9f} {0.03 * math.sin(a):.9f} {z}"
                     for a in np.linspace(0, 2 * math.pi, sides, endpoint=False)
                     for z in (-0.01, 0.01))
    path = car_variant(tmp_path, "mesh_wheel",
                       ('<mesh name="chasis"', f'<mesh name="tyre" vertex="{verts}"/>\n'
                                               '    <mesh name="chasis"'),
                       (WHEEL_GEOM, '<geom type="mesh" mesh="tyre" rgba=".5 .5 1 1"/>'))
    mesh_robot = derive(RobotSource(path, "car", ("right", "left")))
    perimeter_radius = 0.03 * sides / math.pi * math.sin(math.pi / sides)
    # measured 5.6e-6 relative (the mesh's vertices as MuJoCo stores them)
    assert mesh_robot.params.right.wheel_radius_m == pytest.approx(perimeter_radius, rel=1.7e-5)
    bigger = mesh_robot.params.with_overrides({"right": {"wheel_radius_m": 0.033}})
    with pytest.raises(ParameterError, match="is a mesh"):
        build_robot_spec(mesh_robot, bigger, timestep_s=TIMESTEP_S, integrator="implicitfast",
                         wheel_actuators="torque")


def test_a_wheel_axis_written_the_other_way_is_the_same_robot(tmp_path):
    """The left wheel's hinge written with axis −z of its body (pointing right) and, in a
    second copy, its body turned so its z axis points −y: the twin flips the axis and derives
    the same design model (to 1e-12)."""
    base = derive(RobotSource(CAR, "car", ("right", "left")))
    by_axis = car_variant(tmp_path, "left_axis_flipped",
                          ('<joint name="left"/>', '<joint name="left" axis="0 0 -1"/>'))
    by_frame = car_variant(tmp_path, "left_frame_flipped",
                           (LEFT_WHEEL, LEFT_WHEEL.replace('zaxis="0 1 0"', 'zaxis="0 -1 0"')))
    for path in (by_axis, by_frame):
        r = derive(RobotSource(path, "car", ("right", "left")))
        assert [w.flipped for w in r.wheels] == [False, True]
        assert [w.flipped for w in base.wheels] == [False, False]
        for key in ("chassis_mass_kg", "chassis_yaw_inertia_kgm2", "half_track_m",
                    "com_offset_m", "caster_distance_m"):
            assert getattr(r.params, key) == pytest.approx(getattr(base.params, key),
                                                           rel=1e-12), key
        assert r.params.left.wheel_radius_m == pytest.approx(base.params.left.wheel_radius_m,
                                                             rel=1e-12)


def test_found_by_shape_as_named_and_an_ambiguous_file_names_the_candidates(tmp_path):
    from ddwmr_twin.errors import RobotFileError

    named = derive(RobotSource(CAR, "car", ("right", "left")))
    found = derive(RobotSource(CAR))
    assert found.by_shape == ("chassis", "wheels")
    assert found.source.chassis == "car" and found.source.wheels == ("right", "left")
    assert found.params == named.params
    heavy = derive(RobotSource(HEAVY))    # outward axes: the right one is flipped
    assert heavy.source.wheels == ("wheel_right_joint", "wheel_left_joint")
    assert [w.flipped for w in heavy.wheels] == [True, False]
    two = car_variant(tmp_path, "two_free", (
        '<body name="car" pos="0 0 .03">',
        '<body name="crate" pos="1 1 .1"><freejoint/><geom type="box" size=".1 .1 .1"/>'
        '</body>\n    <body name="car" pos="0 0 .03">'))
    with pytest.raises(RobotFileError, match=r"2 free bodies \('crate', 'car'\)"):
        derive(RobotSource(two))
    assert derive(RobotSource(two, chassis="car")).source.wheels == ("right", "left")


def test_where_the_file_puts_the_robot_and_a_missing_free_joint_do_not_matter(tmp_path):
    """The car turned 1.2 rad and lifted 0.5 m above the floor in its file, and the car
    without its free joint (the twin adds one): the same design model (to 1e-9) and the
    same 2 s of the circle, the twin starting every robot on the floor at the scenario's
    pose. Without the free joint the run is the same to the bit; turned, the robot's frames
    differ by rounding (1e-16), which MuJoCo's cylinder–floor contact (two rim points whose
    choice hangs on the tyre's exact tilt) turns into paths 0.70 mm apart after 2 s (with
    sphere tyres 0.5 µm): within 2 mm."""
    from robot_files import car_scenario

    import ddwmr_twin as dt

    base = derive(RobotSource(CAR, "car", ("right", "left")))
    moved = car_variant(tmp_path, "car_moved", ('<body name="car" pos="0 0 .03">',
                                                '<body name="car" pos="1 -2 .53" '
                                                'euler="0 0 1.2">'))
    loose = car_variant(tmp_path, "car_no_free", ("<freejoint/>", ""))
    runs = []
    for path in (CAR, moved, loose):
        r = derive(RobotSource(path, "car", ("right", "left")))
        assert r.free_joint is (path != loose)
        for key, v in vars(base.params).items():
            if isinstance(v, float):
                assert getattr(r.params, key) == pytest.approx(v, rel=1e-12, abs=1e-12), key
        for side in ("right", "left"):
            for key, v in vars(base.params.side(side)).items():
                if isinstance(v, float):
                    assert getattr(r.params.side(side), key) == pytest.approx(
                        v, rel=1e-12, abs=1e-12), (side, key)   # measured 2e-15
        sc = dt.load_scenario(car_scenario(tmp_path, path)).with_changes(duration_s=2.0)
        runs.append(dt.run(sc))
    turned, loose_run = runs[1], runs[2]
    assert np.array_equal(loose_run.x_m, runs[0].x_m) and np.array_equal(loose_run.y_m,
                                                                         runs[0].y_m)
    assert np.hypot(turned.x_m - runs[0].x_m, turned.y_m - runs[0].y_m).max() < 2e-3
