"""Robot logs in and out: CSV and ROS 2 bags round-trip a twin run, bad logs are refused
with one line, the excitation scenario is what it claims."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import ddwmr_twin as dt
from ddwmr_twin.calibration.logs import log_from_result
from ddwmr_twin.errors import LogError, ScenarioError
from ddwmr_twin.io.log_bag import BagTopics, read_bag_log, write_bag_log
from ddwmr_twin.io.log_csv import read_csv_log, write_csv_log
from ddwmr_twin.io.robot_log import COLUMNS, RobotLog
from ddwmr_twin.sim.sensors import SensorConfig
from ddwmr_twin.sim.voltage import VoltageSeries


@pytest.fixture(scope="module")
def twin_log() -> RobotLog:
    """A short excitation run through the realistic sensor chain (held pose fixes, encoder
    counts, current noise), started away from the origin and heading."""
    sc = dt.load_scenario("excitation")
    sc = sc.with_changes(initial_pose=dt.Pose(0.3, -0.2, 2.9),
                         extra={**sc.extra, "sensors": SensorConfig.preset("realistic", seed=3)})
    return log_from_result(dt.run(sc, plant="analytic", duration_s=2.0))


def _cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ddwmr_twin", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_csv_round_trip_is_bit_exact(tmp_path, twin_log):
    path = tmp_path / "run.csv"
    write_csv_log(twin_log, path)
    back = read_csv_log(path)
    assert back.same_samples(twin_log)
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)
    write_csv_log(twin_log, tmp_path / "again.csv")
    assert (tmp_path / "again.csv").read_bytes() == path.read_bytes()


@pytest.mark.parametrize("suffix", [".mcap", ".db3"])
def test_bag_round_trip_and_documented_topics(tmp_path, twin_log, suffix):
    from rosbags.rosbag2 import Reader

    path = tmp_path / f"run{suffix}"
    write_bag_log(twin_log, path, wheel_radius_m=(0.0675, 0.0675), half_track_m=0.2)
    with Reader(path) as reader:
        topics = {k: v.msgtype for k, v in reader.topics.items()}
        counts = {k: v.msgcount for k, v in reader.topics.items()}
    assert topics == {"/joint_states": "sensor_msgs/msg/JointState",
                      "/wheel_voltages": "std_msgs/msg/Float64MultiArray",
                      "/wheel_currents": "std_msgs/msg/Float64MultiArray",
                      "/odom": "nav_msgs/msg/Odometry", "/tf": "tf2_msgs/msg/TFMessage"}
    assert set(counts.values()) == {twin_log.n_samples}
    back = read_bag_log(path)
    # a bag stores times in whole nanoseconds and the heading as a quaternion
    assert back.same_samples(twin_log, time_tol_s=1e-9, heading_tol_rad=1e-12)
    assert not back.same_samples(twin_log)       # the heading does go through a quaternion


def test_bag_pose_from_tf_and_renamed_topics(tmp_path, twin_log):
    topics = BagTopics(joint_states="/robot/joints", voltages="/robot/volts",
                       currents="/robot/amps", pose="/tf", right_joint="wr", left_joint="wl")
    path = tmp_path / "renamed.mcap"
    write_bag_log(twin_log, path, topics=topics)
    with pytest.raises(LogError, match="no topic /joint_states"):
        read_bag_log(path)
    back = read_bag_log(path, topics=topics)
    assert back.same_samples(twin_log, time_tol_s=1e-9, heading_tol_rad=1e-12)
    wrong = BagTopics(joint_states="/robot/joints", voltages="/robot/volts", pose="/tf")
    with pytest.raises(LogError, match="no joint 'right_wheel'"):
        read_bag_log(path, topics=wrong)


def test_bag_aligns_topics_of_different_rates(tmp_path, twin_log):
    """Voltages held from their message on (zero-order hold), pose interpolated."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    path = tmp_path / "bag"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cj = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        cu = w.add_connection("/wheel_voltages", "std_msgs/msg/Float64MultiArray", typestore=ts)
        co = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        for k in range(11):                                  # joints at 100 Hz from 1 s
            ns = 1_000_000_000 + 10_000_000 * k
            msg = T["sensor_msgs/msg/JointState"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                    sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                name=["left_wheel", "right_wheel"], position=np.zeros(0),
                velocity=np.array([2.0 * k, 1.0 * k]), effort=np.zeros(0))
            w.write(cj, ns, ts.serialize_cdr(msg, msg.__msgtype__))
        for k, volts in enumerate(([1.0, 2.0], [3.0, 4.0])):  # voltages at 0.99 s and 1.045 s
            ns = 990_000_000 + 55_000_000 * k
            msg = T["std_msgs/msg/Float64MultiArray"](layout=T["std_msgs/msg/MultiArrayLayout"](
                dim=[], data_offset=0), data=np.array(volts))
            w.write(cu, ns, ts.serialize_cdr(msg, msg.__msgtype__))
        for k in range(3):                                   # pose at 20 Hz, turning left
            ns = 1_000_000_000 + 50_000_000 * k
            th = 3.0 + 0.2 * k                               # crosses +π: unwrapped
            q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(th / 2),
                                                   w=math.cos(th / 2))
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](
                x=0.1 * k, y=0.0, z=0.0), orientation=q)
            msg = T["nav_msgs/msg/Odometry"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                    sec=ns // 10**9, nanosec=ns % 10**9), frame_id="odom"),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](
                        linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                    covariance=np.zeros(36)))
            w.write(co, ns, ts.serialize_cdr(msg, msg.__msgtype__))
    log = read_bag_log(path)
    np.testing.assert_allclose(log.time_s, 0.01 * np.arange(11), atol=1e-12)
    np.testing.assert_array_equal(log.wheel_speed_rad_s[:, 0], np.arange(11.0))  # by name
    u = log.voltage_v
    assert np.all(u[:5] == [1.0, 2.0]) and np.all(u[5:] == [3.0, 4.0])
    np.testing.assert_allclose(log.pose[:, 0], 0.02 * np.arange(11), atol=1e-12)
    np.testing.assert_allclose(log.pose[:, 2], 3.0 + 0.04 * np.arange(11), atol=1e-9)
    assert log.current_a is None


@pytest.mark.parametrize("text, word", [
    ("", "is empty"),
    ("time_s,voltage_right_v,voltage_left_v,wheel_speed_right_rad_s\n0,0,0,0\n",
     "required column 'wheel_speed_left_rad_s' is missing"),
    ("time_s,voltage_right_v,voltage_left_v,wheel_speed_right_rad_s,wheel_speed_left_rad_s,"
     "current_rigth_a\n0,0,0,0,0,0\n", "unknown column 'current_rigth_a'"),
    ("time_s,voltage_right_v,voltage_left_v,wheel_speed_right_rad_s,wheel_speed_left_rad_s,"
     "x_m,y_m\n0,0,0,0,0,0,0\n", "pose columns come together"),
    ("time_s,voltage_right_v,voltage_left_v,wheel_speed_right_rad_s,wheel_speed_left_rad_s\n"
     "0,0,0,0,0\n0.1,0,0,0\n", "line 3 has 4 fields"),
    ("time_s,voltage_right_v,voltage_left_v,wheel_speed_right_rad_s,wheel_speed_left_rad_s\n"
     "0,0,0,0,0\n0.1,1,x,0,0\n", "line 3, column voltage_left_v: 'x' is not a number"),
    ("time_s,voltage_right_v,voltage_left_v,wheel_speed_right_rad_s,wheel_speed_left_rad_s\n"
     "0,0,0,0,0\n0.1,1,nan,0,0\n", "voltage_left_v is nan at row 2"),
    ("time_s,voltage_right_v,voltage_left_v,wheel_speed_right_rad_s,wheel_speed_left_rad_s\n"
     "0,0,0,0,0\n0.1,1,1,0,0\n0.1,1,1,0,0\n", "strictly increasing: row 3"),
    ("time_s,time_s\n0,0\n", "appears twice"),
])
def test_malformed_csv_names_the_culprit(tmp_path, text, word):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(LogError, match=word.replace("(", r"\(").replace(")", r"\)")):
        read_csv_log(path)


def _write(tmp_path, t, u, w, name="log.csv"):
    path = tmp_path / name
    log = RobotLog(time_s=t, voltage_v=u, wheel_speed_rad_s=w)
    write_csv_log(log, path)
    return path


def _good(n=1000):
    t = 0.002 * np.arange(n)
    u = np.column_stack([3.0 * np.sin(2 * np.pi * t), 3.0 * np.cos(3 * np.pi * t)])
    return t, u, 0.5 * u


@pytest.mark.parametrize("case, word", [
    ("missing", "required column 'voltage_left_v' is missing"),
    ("time", "strictly increasing"),
    ("nan", "is nan at row"),
    ("supply", "beyond the supply of ±24 V"),
    ("short", "too short"),
    ("constant", "constant voltage on both sides (2 V, 2 V throughout): resistance and "
                 "back-EMF cannot be told apart"),
    ("suffix", "unknown kind of file"),
])
def test_fit_refuses_bad_logs_exit_2_nothing_written(tmp_path, case, word):
    t, u, w = _good()
    if case == "missing":
        path = tmp_path / "log.csv"
        path.write_text("time_s,voltage_right_v,wheel_speed_right_rad_s,"
                        "wheel_speed_left_rad_s\n0,0,0,0\n")
    elif case in ("time", "nan"):
        path = _write(tmp_path, t, u, w)
        lines = path.read_text().splitlines()
        row = lines[400].split(",")
        if case == "time":
            row[0] = lines[399].split(",")[0]
        else:
            row[3] = "nan"
        lines[400] = ",".join(row)
        path.write_text("\n".join(lines) + "\n")
    elif case == "supply":
        u = u.copy()
        u[500, 1] = 30.0
        path = _write(tmp_path, t, u, w)
    elif case == "short":
        path = _write(tmp_path, t[:50], u[:50], w[:50])
    elif case == "constant":        # one side idle is a log; both sides are none
        u = np.full_like(u, 2.0)
        path = _write(tmp_path, t, u, w)
    else:
        path = tmp_path / "log.txt"
        path.write_text("hello")
    out = _cli("fit", str(path), "--json", str(tmp_path / "fit.json"), "--toml",
               str(tmp_path / "fit.toml"))
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert word in lines[0]
    assert not (tmp_path / "fit.json").exists() and not (tmp_path / "fit.toml").exists()


def test_run_writes_log_and_bag_that_read_back(tmp_path):
    out = _cli("excitation", "--plant", "analytic", "--duration", "1", "--sensors",
               "realistic", "--log", "run.csv", "--bag", "run.mcap", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    a = read_csv_log(tmp_path / "run.csv")
    b = read_bag_log(tmp_path / "run.mcap")
    assert a.n_samples == 501 and a.has_currents and a.has_pose
    assert a.same_samples(b, time_tol_s=1e-9, heading_tol_rad=1e-12)
    bad = _cli("excitation", "--plant", "analytic", "--duration", "1", "--bag", "run.bag",
               cwd=tmp_path)
    assert bad.returncode == 2 and "must end in .mcap or .db3" in bad.stderr
    bad = _cli("eight", "--samples", "2", "--log", "x.csv", cwd=tmp_path)
    assert bad.returncode == 2 and "--log and --bag write one run" in bad.stderr


# ------------------------------------------------------------------------- the excitation

def test_excitation_within_supply_both_sides_bounded_travel():
    sc = dt.load_scenario("excitation")
    prof = sc.voltage_profile
    assert isinstance(prof, VoltageSeries)
    u = prof.voltage_v
    assert prof.peak_v <= sc.params.supply_voltage_v
    np.testing.assert_allclose(np.abs(u).max(axis=0), 8.0, rtol=0.05)   # faded at the ends
    assert np.all(u[0] == 0.0) and np.all(np.abs(u[-1]) < 1e-12)      # starts and ends at 0
    # the two sides share no tone: orthogonal over the period (the fades break it a little)
    assert abs(np.corrcoef(u[:, 0], u[:, 1])[0, 1]) < 0.02
    r = dt.run(sc, plant="analytic")
    assert np.hypot(r.x_m, r.y_m).max() < 0.5               # stays near its start [m]
    assert np.ptp(r.theta_rad) > 0.3                         # it does turn
    assert np.abs(r.wheel_speed_rad_s[-1]).max() < 0.1       # ends near rest


def test_excitation_is_mild_enough_for_the_mujoco_twin():
    """No caster lift or wheel slip: the MuJoCo twin follows the rolling model."""
    sc = dt.load_scenario("excitation")
    a = dt.run(sc, plant="analytic", duration_s=6.0)
    m = dt.run(sc, plant="mujoco", duration_s=6.0)
    diff = np.abs(a.wheel_speed_rad_s - m.wheel_speed_rad_s)
    assert diff.max() < 0.02 * np.abs(a.wheel_speed_rad_s).max()


def test_prbs_and_bad_excitation_tables():
    base = {"mode": "open_loop", "duration_s": 2.0, "plant": {"type": "analytic"}}
    sc = dt.scenario_from_dict({**base, "open_loop": {"excitation": {
        "type": "prbs", "amplitude_v": 1.5, "bit_period_s": 0.02, "order": 7}}})
    u = sc.voltage_profile.voltage_v
    assert set(np.unique(u)) == {-1.5, 1.5}
    assert np.all(u[:10] == u[0])                            # held for a bit (10 ticks)
    assert not np.array_equal(u[:, 0], u[:, 1])
    for table, word in (
            ({"type": "prbs", "bit_period_s": 0.003}, "whole number of control periods"),
            ({"type": "multisine", "amplitude_v": 30.0}, "exceeds the supply voltage"),
            ({"type": "multisine", "order": 5}, "order is not a key of a multisine"),
            ({"type": "chirp"}, "'chirp' is unknown"),
            ({"type": "multisine", "band_hz": [5.0, 1.0]}, "low < high")):
        with pytest.raises(ScenarioError, match=word):
            dt.scenario_from_dict({**base, "open_loop": {"excitation": table}})


def test_voltage_series_zero_order_hold():
    s = VoltageSeries(np.array([0.0, 0.5, 1.0]), np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]))
    assert s.at(-0.1) == (0.0, 0.0)
    assert s.at(0.0) == (1.0, 2.0) and s.at(0.4999) == (1.0, 2.0)
    assert s.at(0.5 - 1e-12) == (3.0, 4.0)                   # grid rounding
    assert s.at(0.7) == (3.0, 4.0) and s.at(9.0) == (5.0, 6.0)
