"""A user's robot on the command line: bad files and tables are one line and exit 2 with
nothing written; ``robot`` prints and writes the derived design model, which ``--params``
reads back to the same run; ``--robot`` takes any scenario, study and controller comparison
to the user's robot; its recording draws the user's own bodies."""

from __future__ import annotations

import json

import numpy as np
import pytest
from robot_files import (
    CAR,
    CAR_CIRCLE,
    HEAVY,
    HEAVY_EIGHT,
    RIGHT_WHEEL,
    WHEEL_GEOM,
    car_scenario,
    car_variant,
)
from rrd_reader import Rrd

from ddwmr_twin.cli.main import main


def _run(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


BAD_FILES = {
    # name: (edits of car.xml, [robot] names (chassis, wheels), expected words)
    "unknown_body": ((), ("truck", ("right", "left")),
                     "robot.chassis 'truck' is not a body of the file; bodies: 'car'"),
    "unknown_joint": ((), ("car", ("rigth", "left")),
                      "robot.wheels right 'rigth' is not a joint of the file; hinge joints: "
                      "'left', 'right'"),
    "not_a_hinge": ((('<joint name="right"/>', '<joint name="right" type="slide"/>'),),
                    ("car", ("right", "left")), "wheel joint 'right' is a slide joint"),
    "axes_not_parallel": (((RIGHT_WHEEL, RIGHT_WHEEL.replace('zaxis="0 1 0"',
                                                             'zaxis="1 1 0"')),),
                          ("car", ("right", "left")), "are not parallel"),
    "axis_not_horizontal": (((RIGHT_WHEEL, RIGHT_WHEEL.replace('zaxis="0 1 0"',
                                                               'zaxis="0 1 0.3"')),),
                            ("car", ("right", "left")), "is not horizontal"),
    "same_side": (((RIGHT_WHEEL, RIGHT_WHEEL.replace('pos="-.07 -.06 0"',
                                                     'pos="-.07 .03 0"')),),
                  ("car", ("right", "left")), "are on the same side of the chassis' centre "
                                              "of mass"),
    "zero_mass_chassis": ((('<geom name="chasis" type="mesh" mesh="chasis"/>',
                            '<geom name="chasis" type="mesh" mesh="chasis" mass="0"/>'),
                           ('size=".015" condim="1"', 'size=".015" condim="1" mass="0"')),
                          ("car", ("right", "left")), "body 'car' has no mass"),
    "no_wheel_collision_geom": (((WHEEL_GEOM, WHEEL_GEOM.replace(
        '/>', ' contype="0" conaffinity="0"/>')),), ("car", ("right", "left")),
        "has no collision geom"),
    "unparsable": ((("<worldbody>", "<worldbody><body><geom"),), ("car", ("right", "left")),
                   "MuJoCo cannot read"),
    "no_floor": ((('<geom type="plane" size="3 3 .01" material="grid"/>', ""),),
                 ("car", ("right", "left")), "there is no floor: add a plane"),
    "swapped_wheels": ((), ("car", ("left", "right")),
                       "behind the axle with right = 'left', left = 'right'"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_bad_robot_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, case):
    edits, (chassis, wheels), words = BAD_FILES[case]
    model = car_variant(tmp_path, case, *edits)
    scenario = car_scenario(tmp_path, model, chassis=chassis, wheels=wheels)
    out = tmp_path / "m.json"
    code, stdout, err = _run(capsys, [str(scenario), "--json", str(out)])
    assert code == 2, err
    assert not out.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert words in lines[0], lines[0]
    assert stdout == ""


def test_bad_robot_tables_and_options(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    base = CAR_CIRCLE.read_text()
    cases = {
        base.replace('model = "car.xml"', 'model = "nope.xml"'): "does not exist",
        base.replace('wheels = ["right", "left"]', 'wheels = ["right"]'):
            "robot.wheels must be [\"RIGHT_JOINT\", \"LEFT_JOINT\"]",
        base.replace('chassis = "car"', 'chassis = "car"\nmass = 3'): "unknown key 'robot.mass'",
        base + "\n[parameters.right]\nwheel_mass_kg = -1\n": "wheel_mass_kg",
        base.replace("[parameters]", "[parameters]\ncaster_distance_m = 0.3"):
            "caster_distance_m = 0.3 m, but car.xml's caster gives 0.15 m",
    }
    for text, words in cases.items():
        sc.write_text(text.replace('model = "car.xml"', f'model = "{CAR}"')
                      if "nope.xml" not in text else text)
        code, _, err = _run(capsys, [str(sc)])
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert words in err, err
    code, _, err = _run(capsys, ["circle", "--robot", str(tmp_path / "none.xml")])
    assert code == 2 and "--robot" in err and "does not exist" in err
    two = car_variant(tmp_path, "two_free", (
        '<body name="car" pos="0 0 .03">',
        '<body name="crate" pos="1 1 .1"><freejoint/><geom type="box" size=".1 .1 .1"/>'
        '</body>\n    <body name="car" pos="0 0 .03">'))
    code, _, err = _run(capsys, ["circle", "--robot", str(two)])
    assert code == 2 and "2 free bodies ('crate', 'car')" in err and "[robot] chassis" in err
    # the design model may differ from the file: [controller_model] overrides are allowed
    sc.write_text(base.replace('model = "car.xml"', f'model = "{CAR}"')
                  + "\n[controller_model]\ncaster_distance_m = 0.14\n")
    assert _run(capsys, [str(sc), "--duration", "0.5", "--quiet"])[0] == 0


def test_robot_command_prints_and_writes_the_design_model_that_params_reads_back(
        tmp_path, capsys):
    js, toml = tmp_path / "car.json", tmp_path / "car.toml"
    code, out, err = _run(capsys, ["robot", str(CAR_CIRCLE), "--json", str(js), "--toml",
                                   str(toml)])
    assert code == 0, err
    assert "removed what drove the wheels" in err and "actuators forward, turn" in err
    assert "chassis_mass_kg" in out and "body_mass of car" in out
    assert "resistance_ohm" in out and "the scenario's [parameters] (Table 2: 0.7424)" in out
    data = json.loads(js.read_text())
    assert data["chassis"] == "car" and data["wheels"] == ["right", "left"]
    assert data["casters"] == ["front wheel"]
    from ddwmr_twin.calibration.parameters import parameters_table
    from ddwmr_twin.sim.scenario import load_scenario

    sc = load_scenario(CAR_CIRCLE)
    assert data["parameters"] == json.loads(json.dumps(parameters_table(sc.params)))
    runs = []
    for extra in ([], ["--params", str(js)], ["--params", str(toml)]):
        out_json = tmp_path / f"run{len(runs)}.json"
        assert main([str(CAR_CIRCLE), "--duration", "2", "--json", str(out_json), "--quiet",
                     *extra]) == 0
        m = json.loads(out_json.read_text())
        m.pop("wall_time_s")
        runs.append(m)
    assert runs[0] == runs[1] == runs[2]
    code, out, _ = _run(capsys, ["robot", str(HEAVY)])
    assert code == 0 and "axis flipped to point left" in out and "Table 2 (not in an MJCF" in out
    code, _, err = _run(capsys, ["robot", "circle"])
    assert code == 2 and "has no [robot] table" in err


def test_robot_option_takes_a_builtin_scenario_a_study_and_a_comparison(tmp_path, capsys):
    out = tmp_path / "m.json"
    code, _, err = _run(capsys, ["step", "--robot", str(HEAVY), "--json", str(out)])
    assert code == 0, err
    assert "found by shape: chassis 'base'" in err
    assert "runs at the scenario's timestep" in err and "not the file's 0.001 s" in err
    m = json.loads(out.read_text())
    assert m["step_response"]["v_peak"] > 0.0          # the heavy base moved, forward
    study = tmp_path / "study.json"
    code, _, err = _run(capsys, [str(HEAVY_EIGHT), "--samples", "2", "--duration", "1",
                                 "--seed", "3", "--json", str(study), "--no-progress",
                                 "--quiet"])
    assert code == 0, err
    s = json.loads(study.read_text())
    assert s["samples"] == 2 and not s["failed_samples"]
    cmp = tmp_path / "cmp.json"
    code, _, err = _run(capsys, ["compare-controllers", str(CAR_CIRCLE), "--controllers",
                                 "paper,kanayama", "--duration", "2", "--json", str(cmp),
                                 "--quiet", "--no-progress"])
    assert code == 0, err
    assert set(json.loads(cmp.read_text())["controllers"]) == {"paper", "kanayama"}


def test_the_recording_draws_the_users_own_bodies(tmp_path, capsys):
    """The car's recording has the car's bodies and geoms (escaped names, no warnings), their
    poses MuJoCo's own, and none of the paper robot's."""
    rec = tmp_path / "car.rrd"
    code, _, err = _run(capsys, [str(CAR_CIRCLE), "--duration", "2", "--compare", "--record",
                                 str(rec), "--quiet"])
    assert code == 0, err
    assert "Unescaped" not in err
    rrd = Rrd(rec)
    paths = rrd.paths
    for plant in ("mujoco", "analytic"):
        base = f"/plants/{plant}/robot"
        assert f"{base}/bodies/car" in paths
        assert f"{base}/bodies/right\\ wheel" in paths, sorted(p for p in paths if base in p)
        assert any(p.startswith(f"{base}/visual_geometries/car/") for p in paths)
        assert not any("chassis_body" in p or "bodies/chassis" in p for p in paths)
    t = rrd.values("/plants/mujoco/robot/bodies/car", "Transform3D:translation")
    # the car's frame is the axle midpoint at wheel-centre height (0.03 m above the floor)
    assert np.allclose(t[:, 0, 2], 0.03, atol=2e-3)


def test_slip_patch_needs_wheels_that_govern_their_contact(tmp_path, capsys):
    extra = ('\n[[faults]]\ntype = "slip_patch"\ntime_s = 0.0\ncenter_m = [0.25, 0.0]\n'
             'size_m = [0.2, 0.2]\nfriction = 0.1\n')
    sc = car_scenario(tmp_path, CAR, extra=extra)
    code, _, err = _run(capsys, [str(sc), "--duration", "1"])
    assert code == 2 and "slip_patch needs each wheel's contact geom to govern" in err


def test_replay_robot_reproduces_a_log_of_the_users_robot(tmp_path, capsys):
    """A 3 s closed-loop log of the car replayed open loop on the car's twin (``--robot`` a
    TOML file with a [robot] table, its motors from ``--nominal``): the wheel speeds within
    0.5 % of their peak RMS (measured 0.01 %: the twin replays its own run; the replay's
    start and zero-order hold are the only differences); on the paper's robot they are far
    off (a different robot)."""
    log = tmp_path / "car.csv"
    assert main([str(CAR_CIRCLE), "--duration", "3", "--log", str(log), "--quiet"]) == 0
    motors = tmp_path / "motors.toml"
    code, _, err = _run(capsys, ["robot", str(CAR_CIRCLE), "--toml", str(motors), "--quiet"])
    assert code == 0, err
    out = tmp_path / "replay.json"
    code, _, err = _run(capsys, ["replay", str(log), "--robot", str(CAR_CIRCLE), "--nominal",
                                 str(motors), "--json", str(out), "--quiet"])
    assert code == 0, err
    diff = json.loads(out.read_text())["runs"]["nominal"]["differences"]
    for side in ("right", "left"):
        assert diff[f"wheel_speed_{side}_rad_s"]["rms_percent_of_peak"] < 0.5, diff
    paper = tmp_path / "paper.json"
    code, _, err = _run(capsys, ["replay", str(log), "--nominal", str(motors), "--json",
                                 str(paper), "--quiet"])
    assert code == 0, err
    far = json.loads(paper.read_text())["runs"]["nominal"]["differences"]
    assert far["x_m"]["max"] > 10 * diff["x_m"]["max"]
