"""Robot logs as ROS 2 bags (MCAP or sqlite3), read and written through ``rosbags``.

Pure Python, no ROS installation. Default topics and message types (each overridable with a
:class:`BagTopics`), frames after REP-103 (x forward, y left, z up; SI) and REP-105 (``odom``
→ ``base_link``, ``base_link`` at the axle midpoint):

========================  =================================  ================================
what                      default topic                      message type
========================  =================================  ================================
wheel speeds [rad/s]      ``/joint_states``                  ``sensor_msgs/msg/JointState``:
                                                             ``velocity`` of the joints
                                                             ``right_wheel``, ``left_wheel``
terminal voltages [V]     ``/wheel_voltages``                ``std_msgs/msg/Float64MultiArray``
                                                             ``data = [right, left]`` (as a
                                                             ros2_control forward command
                                                             controller takes), or a
                                                             ``JointState`` (``effort``)
armature currents [A]     ``/wheel_currents`` (optional)     as the voltages
pose (optional)           ``/odom``                          ``nav_msgs/msg/Odometry``
                                                             (``odom`` → ``base_link``), or
                                                             ``tf2_msgs/msg/TFMessage`` on
                                                             ``/tf`` (the ``odom`` →
                                                             ``base_link`` transform)
========================  =================================  ================================

Reading: the wheel-speed messages set the samples (their header stamps, relative to the
first, are ``time_s``); a voltage is held from its message until the next (zero-order hold,
as a driver holds its duty), currents and the pose are interpolated linearly to the sample
times (the heading unwrapped first); samples before the first voltage, or outside the span
of the current or pose messages, are dropped. Stamped messages (JointState, Odometry, TF)
are timed by their header stamp, the others by their bag time. If the pose topic is absent
but ``/tf`` carries ``odom`` → ``base_link``, that is used. Writing puts one message per
sample on every topic (and the same pose on ``/odom`` and ``/tf``), timed at the sample
time in whole nanoseconds from 0; a twin run read back gives the same samples (times to the
nanosecond, the heading through a quaternion to ~1e-15 rad, all else bit for bit).
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ddwmr_twin.errors import LogError, OutputError
from ddwmr_twin.io.outputs import set_default_mode
from ddwmr_twin.io.robot_log import RobotLog

__all__ = ["BagTopics", "BAG_SUFFIXES", "TOPIC_KEYS", "read_bag_log", "write_bag_log"]

BAG_SUFFIXES = (".mcap", ".db3")
"""File endings of the bags written: ``.mcap`` (MCAP storage) or ``.db3`` (sqlite3)."""
TOPIC_KEYS = ("joint_states", "voltages", "currents", "pose")
"""Names of the overridable topics (``--topic KEY=TOPIC`` on the command line)."""

_JOINT_STATE = "sensor_msgs/msg/JointState"
_ARRAY = "std_msgs/msg/Float64MultiArray"
_ODOM = "nav_msgs/msg/Odometry"
_TF = "tf2_msgs/msg/TFMessage"


@dataclass(frozen=True, kw_only=True)
class BagTopics:
    """Where the signals are in a bag (defaults in the module docstring).

    Attributes:
        joint_states: topic of the wheel speeds (``sensor_msgs/msg/JointState``).
        voltages: topic of the terminal voltages.
        currents: topic of the armature currents (optional when reading).
        pose: topic of the pose (``nav_msgs/msg/Odometry`` or ``tf2_msgs/msg/TFMessage``).
        right_joint, left_joint: joint names of the wheels in the JointState messages.
        odom_frame, base_frame: the frames of the pose (REP-105).
    """

    joint_states: str = "/joint_states"
    voltages: str = "/wheel_voltages"
    currents: str = "/wheel_currents"
    pose: str = "/odom"
    right_joint: str = "right_wheel"
    left_joint: str = "left_wheel"
    odom_frame: str = "odom"
    base_frame: str = "base_link"

    def with_overrides(self, overrides: dict[str, str]) -> BagTopics:
        """A copy with topics replaced (keys :data:`TOPIC_KEYS`, values starting with ``/``);
        LogError naming an unknown key or a bad topic."""
        import dataclasses

        for key, topic in overrides.items():
            if key not in TOPIC_KEYS:
                raise LogError(f"unknown topic key {key!r}; accepted: {', '.join(TOPIC_KEYS)}")
            if not isinstance(topic, str) or not topic.startswith("/") or len(topic) < 2:
                raise LogError(f"topic for {key} must be a ROS name starting with '/', got "
                               f"{topic!r}")
        return dataclasses.replace(self, **overrides)


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore  # lazy: rosbags only for bags

    return get_typestore(Stores.ROS2_JAZZY)


# --------------------------------------------------------------------------------- reading

def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


class _Series:
    """Times [ns] and values of one signal, as read."""

    def __init__(self, width: int) -> None:
        self.t: list[int] = []
        self.v: list[tuple[float, ...]] = []
        self.width = width

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        t = np.array(self.t, dtype=np.int64)
        v = np.array(self.v, dtype=float).reshape(-1, self.width)
        order = np.argsort(t, kind="stable")
        return t[order], v[order]


def _pair_of(msg: Any, msgtype: str, topic: str, joints: tuple[str, str], field: str) -> tuple:
    if msgtype == _ARRAY:
        data = np.asarray(msg.data, float)
        if data.size < 2:
            raise LogError(f"topic {topic}: Float64MultiArray has {data.size} values; expected "
                           "[right, left]")
        return float(data[0]), float(data[1])
    names = list(msg.name)
    values = np.asarray(getattr(msg, field), float)
    out = []
    for j in joints:
        if j not in names:
            raise LogError(f"topic {topic}: no joint {j!r} in the JointState (joints: "
                           f"{', '.join(names) or 'none'}); set the joint names")
        k = names.index(j)
        if k >= values.size:
            raise LogError(f"topic {topic}: joint {j!r} has no {field} value")
        out.append(float(values[k]))
    return tuple(out)


def _pose_from_tf(msg: Any, topics: BagTopics) -> list[tuple[int, tuple[float, float, float]]]:
    out = []
    for tr in msg.transforms:
        if (tr.header.frame_id.lstrip("/") == topics.odom_frame
                and tr.child_frame_id.lstrip("/") == topics.base_frame):
            p, q = tr.transform.translation, tr.transform.rotation
            out.append((_stamp_ns(tr.header), (float(p.x), float(p.y), _yaw(q))))
    return out


def read_bag_log(path: str | os.PathLike[str], *, topics: BagTopics | None = None) -> RobotLog:
    """Read a ROS 2 bag (a ``.mcap`` or ``.db3`` file, or a rosbag2 folder) into a log.

    Raises:
        LogError: not a bag, a required topic missing or of an unexpected type (the topics
            found are listed), a joint not in the JointState, or the aligned samples fail
            :class:`RobotLog`'s checks.
    """
    from rosbags.highlevel import AnyReader  # lazy: rosbags only for bags

    tp = topics or BagTopics()
    p = Path(path)
    where = f"bag {str(p)!r}"
    if not p.exists():
        raise LogError(f"{where} does not exist")
    joints = (tp.right_joint, tp.left_joint)
    js, volts, cur, pose = _Series(2), _Series(2), _Series(2), _Series(3)
    chosen = [tp.joint_states, tp.voltages, tp.currents, tp.pose]
    if len(set(chosen)) != len(chosen):
        raise LogError(f"the topics of {', '.join(TOPIC_KEYS)} must differ, got "
                       f"{', '.join(chosen)}")
    try:
        with AnyReader([p], default_typestore=_typestore()) as reader:
            found = {c.topic: c.msgtype for c in reader.connections}
            listing = ", ".join(f"{k} ({v})" for k, v in sorted(found.items())) or "none"

            def need(topic: str, types: tuple[str, ...], what: str, key: str) -> str:
                if topic not in found:
                    raise LogError(f"{where} has no topic {topic} ({what}); topics: {listing}; "
                                   f"choose another with --topic {key}=TOPIC")
                if found[topic] not in types:
                    raise LogError(f"{where}: topic {topic} is {found[topic]}; expected "
                                   f"{' or '.join(types)}")
                return found[topic]

            need(tp.joint_states, (_JOINT_STATE,), "wheel speeds", "joint_states")
            vtype = need(tp.voltages, (_ARRAY, _JOINT_STATE), "voltages", "voltages")
            ctype = (need(tp.currents, (_ARRAY, _JOINT_STATE), "currents", "currents")
                     if tp.currents in found else None)
            pose_topic = tp.pose
            if pose_topic not in found and tp.pose == BagTopics().pose and "/tf" in found:
                pose_topic = "/tf"
            ptype = (need(pose_topic, (_ODOM, _TF), "pose", "pose")
                     if pose_topic in found else None)
            wanted = {tp.joint_states, tp.voltages}
            wanted |= {tp.currents} if ctype else set()
            wanted |= {pose_topic} if ptype else set()
            conns = [c for c in reader.connections if c.topic in wanted]
            for con, t_bag, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, con.msgtype)
                topic = con.topic
                if topic == tp.joint_states:
                    js.t.append(_stamp_ns(msg.header))
                    js.v.append(_pair_of(msg, _JOINT_STATE, topic, joints, "velocity"))
                elif topic == tp.voltages:
                    volts.t.append(_stamp_ns(msg.header) if vtype == _JOINT_STATE else t_bag)
                    volts.v.append(_pair_of(msg, vtype, topic, joints, "effort"))
                elif ctype and topic == tp.currents:
                    cur.t.append(_stamp_ns(msg.header) if ctype == _JOINT_STATE else t_bag)
                    cur.v.append(_pair_of(msg, ctype, topic, joints, "effort"))
                elif ptype == _ODOM:
                    pp, q = msg.pose.pose.position, msg.pose.pose.orientation
                    pose.t.append(_stamp_ns(msg.header))
                    pose.v.append((float(pp.x), float(pp.y), _yaw(q)))
                elif ptype == _TF:
                    for t_ns, v in _pose_from_tf(msg, tp):
                        pose.t.append(t_ns)
                        pose.v.append(v)
    except LogError:
        raise
    except Exception as exc:  # rosbags raises its own classes for every kind of bad file
        raise LogError(f"cannot read {where}: {exc}") from None
    return _align(where, js, volts, cur if ctype else None, pose if ptype else None,
                  source=str(p))


def _align(where: str, js: _Series, volts: _Series, cur: _Series | None,
           pose: _Series | None, *, source: str) -> RobotLog:
    t, w = js.arrays()
    if t.size < 2:
        raise LogError(f"{where}: {t.size} wheel-speed message(s); a log needs at least 2")
    tv, v = volts.arrays()
    if tv.size == 0:
        raise LogError(f"{where}: no voltage messages")
    keep = t >= tv[0]
    extra: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, series in (("current", cur), ("pose", pose)):
        if series is None:
            continue
        ts, vs = series.arrays()
        if ts.size == 0:
            raise LogError(f"{where}: the {name} topic has no messages")
        if name == "pose":
            vs = vs.copy()
            vs[:, 2] = np.unwrap(vs[:, 2])
        keep &= (t >= ts[0]) & (t <= ts[-1])
        extra[name] = (ts, vs)
    if keep.sum() < 2:
        raise LogError(f"{where}: fewer than 2 wheel-speed samples fall within the span of the "
                       "voltage, current and pose messages")
    t, w = t[keep], w[keep]
    k = np.searchsorted(tv, t, side="right") - 1
    u = v[k]
    out: dict[str, np.ndarray | None] = {"current": None, "pose": None}
    for name, (ts, vs) in extra.items():
        rel_s, rel = (ts - t[0]).astype(float), (t - t[0]).astype(float)
        out[name] = np.column_stack([np.interp(rel, rel_s, vs[:, j])
                                     for j in range(vs.shape[1])])
    time_s = (t - t[0]).astype(float) * 1e-9
    return RobotLog(time_s=time_s, voltage_v=u, wheel_speed_rad_s=w, current_a=out["current"],
                    pose=out["pose"], source=source)


# --------------------------------------------------------------------------------- writing

def write_bag_log(log: RobotLog, path: str | os.PathLike[str], *,
                  topics: BagTopics | None = None,
                  wheel_radius_m: tuple[float, float] | None = None,
                  half_track_m: float | None = None) -> None:
    """Write ``log`` as a ROS 2 bag file (``.mcap`` or ``.db3``), atomically.

    Args:
        log: the samples.
        path: the bag file; its ending chooses the storage (:data:`BAG_SUFFIXES`).
        topics: topic names (default :class:`BagTopics`).
        wheel_radius_m, half_track_m: the robot's geometry, to fill the Odometry twist with
            the wheel odometry ν = (r_R ω_R + r_L ω_L)/2, ω = (r_R ω_R − r_L ω_L)/(2W); without
            them the twist is zero and its covariance −1 (unknown).

    Raises:
        OutputError: the ending is not .mcap or .db3, or the file cannot be written.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer  # lazy: rosbags only for bags

    target = Path(path)
    if target.suffix not in BAG_SUFFIXES:
        raise OutputError(f"bag {str(target)!r}: the file name must end in "
                          f"{' or '.join(BAG_SUFFIXES)}")
    plugin = StoragePlugin.MCAP if target.suffix == ".mcap" else StoragePlugin.SQLITE3
    tp = topics or BagTopics()
    ts = _typestore()
    parent = target.parent if str(target.parent) else Path(".")
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".part", dir=str(parent)))
    try:
        bag_dir = tmpdir / "bag"
        with Writer(bag_dir, version=9, storage_plugin=plugin) as writer:
            _write_messages(writer, ts, log, tp, wheel_radius_m, half_track_m)
        storage = bag_dir / f"bag{target.suffix}"
        set_default_mode(storage)
        os.replace(storage, target)
    except OSError as exc:
        raise OutputError(f"bag {str(target)!r}: {exc}") from None
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(tmpdir)


def _write_messages(writer: Any, ts: Any, log: RobotLog, tp: BagTopics,
                    radius: tuple[float, float] | None, half_track: float | None) -> None:
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    JointState, Array = T[_JOINT_STATE], T[_ARRAY]
    Layout, Dim = T["std_msgs/msg/MultiArrayLayout"], T["std_msgs/msg/MultiArrayDimension"]
    Odometry, TFMessage = T[_ODOM], T[_TF]
    PoseCov, Pose = T["geometry_msgs/msg/PoseWithCovariance"], T["geometry_msgs/msg/Pose"]
    TwistCov, Twist = T["geometry_msgs/msg/TwistWithCovariance"], T["geometry_msgs/msg/Twist"]
    Point, Quat, Vec3 = (T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"],
                         T["geometry_msgs/msg/Vector3"])
    TransformStamped, Transform = (T["geometry_msgs/msg/TransformStamped"],
                                   T["geometry_msgs/msg/Transform"])
    ser = ts.serialize_cdr
    c_js = writer.add_connection(tp.joint_states, _JOINT_STATE, typestore=ts)
    c_u = writer.add_connection(tp.voltages, _ARRAY, typestore=ts)
    c_i = (writer.add_connection(tp.currents, _ARRAY, typestore=ts)
           if log.current_a is not None else None)
    c_odom = c_tf = None
    if log.pose is not None:
        if tp.pose != "/tf":
            c_odom = writer.add_connection(tp.pose, _ODOM, typestore=ts)
        c_tf = writer.add_connection("/tf", _TF, typestore=ts)
    layout = Layout(dim=[Dim(label="wheel (right, left)", size=2, stride=2)], data_offset=0)
    names = [tp.right_joint, tp.left_joint]
    empty = np.zeros(0)
    zeros36 = np.zeros(36)
    unknown36 = zeros36.copy()
    unknown36[0] = -1.0
    stamps = np.round(log.time_s * 1e9).astype(np.int64)
    stamps -= stamps[0]
    w = log.wheel_speed_rad_s
    if radius is not None and half_track is not None:
        nu = 0.5 * (radius[0] * w[:, 0] + radius[1] * w[:, 1])
        om = (radius[0] * w[:, 0] - radius[1] * w[:, 1]) / (2.0 * half_track)
        twist_cov = zeros36
    else:
        nu = om = np.zeros(log.n_samples)
        twist_cov = unknown36
    for k in range(log.n_samples):
        ns = int(stamps[k])
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        writer.write(c_js, ns, ser(JointState(
            header=Header(stamp=stamp, frame_id=""), name=names, position=empty,
            velocity=w[k].copy(), effort=empty), _JOINT_STATE))
        writer.write(c_u, ns, ser(Array(layout=layout, data=log.voltage_v[k].copy()), _ARRAY))
        if c_i is not None:
            writer.write(c_i, ns, ser(Array(layout=layout, data=log.current_a[k].copy()),
                                      _ARRAY))
        if log.pose is None:
            continue
        x, y, th = (float(v) for v in log.pose[k])
        q = Quat(x=0.0, y=0.0, z=math.sin(0.5 * th), w=math.cos(0.5 * th))
        head = Header(stamp=stamp, frame_id=tp.odom_frame)
        if c_odom is not None:
            writer.write(c_odom, ns, ser(Odometry(
                header=head, child_frame_id=tp.base_frame,
                pose=PoseCov(pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=q),
                             covariance=zeros36),
                twist=TwistCov(twist=Twist(linear=Vec3(x=float(nu[k]), y=0.0, z=0.0),
                                           angular=Vec3(x=0.0, y=0.0, z=float(om[k]))),
                               covariance=twist_cov)), _ODOM))
        tr = TransformStamped(header=head, child_frame_id=tp.base_frame,
                              transform=Transform(translation=Vec3(x=x, y=y, z=0.0), rotation=q))
        writer.write(c_tf, ns, ser(TFMessage(transforms=[tr]), _TF))
