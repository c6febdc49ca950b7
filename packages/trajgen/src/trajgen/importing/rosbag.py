"""ROS bags (ROS 1 ``.bag``, ROS 2 ``.db3`` and ``.mcap``) through ``rosbags`` (pure Python, ``trajgen[ros]``).

Messages read, with the time of each from its header stamp:

- ``nav_msgs/msg/Odometry``: ``pose.pose`` (and whether ``twist.twist`` is filled, for the source block);
- ``geometry_msgs/msg/PoseStamped``: ``pose``;
- ``tf2_msgs/msg/TFMessage`` (``/tf``, ``/tf_static``): the transforms from frame PARENT to frame CHILD
  (``--tf PARENT:CHILD``), a direct edge of the tree.

``rosbags`` is imported only here, when a bag is read.
"""

from __future__ import annotations

from pathlib import Path
from struct import error as StructError
from struct import unpack_from
from typing import Any

import numpy as np

from trajgen.errors import SourceError
from trajgen.importing.log import PoseLog, project, yaw_of_quaternion

ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TF = "tf2_msgs/msg/TFMessage"
SUPPORTED = (ODOMETRY, POSE_STAMPED, TF)
#: tf2_msgs is not in rosbags' bundled stores; ROS 2 bags without embedded definitions need it registered
TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"
INSTALL = "reading ROS bags needs the rosbags package: pip install 'trajgen[ros]' (or pip install rosbags)"


def _anyreader() -> Any:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise SourceError(INSTALL) from None
    return AnyReader


def bag_paths(path: Path) -> list[Path]:
    """What AnyReader opens: the ``.bag`` file, or the ROS 2 bag folder (a ``.db3``/``.mcap`` file's folder
    when it holds ``metadata.yaml``, else the file itself)."""
    path = Path(path)
    if path.is_file() and path.suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").is_file():
        return [path.parent]
    return [path]


def _fast_pose(raw: bytes | memoryview, *, ros2: bool, odom: bool) -> tuple[float, tuple, tuple | None]:
    """Stamp (s), (x, y, z, qx, qy, qz, qw) and the twist (vx, vy, vz, wx, wy, wz) or None of a serialized
    Odometry (``odom``) or PoseStamped message, read at their fixed offsets (about 10× rosbags' deserializer).

    ROS 2 (CDR): a 4-byte encapsulation header, then fields aligned to their size from there, strings with a
    length and a final NUL. ROS 1: packed, the header with ``seq`` first, strings with a length and no NUL.
    """
    if ros2:
        e = "<" if raw[1] == 1 else ">"
        sec, nsec = unpack_from(e + "iI", raw, 4)
        o = 16 + unpack_from(e + "I", raw, 12)[0]
        if odom:
            o = 4 + ((o - 1) & ~3)  # align the length of child_frame_id to 4 (relative to byte 4)
            o += 4 + unpack_from(e + "I", raw, o)[0]
        o = 4 + ((o + 3) & ~7)  # align the doubles to 8 (relative to byte 4)
    else:
        e = "<"
        sec, nsec = unpack_from("<II", raw, 4)
        o = 16 + unpack_from("<I", raw, 12)[0]
        if odom:
            o += 4 + unpack_from("<I", raw, o)[0]
    pose = unpack_from(e + "7d", raw, o)
    twist = unpack_from(e + "6d", raw, o + 56 + 288) if odom else None
    return sec + 1e-9 * nsec, pose, twist


def _topics_line(reader: Any) -> str:
    return ", ".join(f"{c.topic} ({c.msgtype})" for c in sorted(reader.connections, key=lambda c: c.topic)) or "none"


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def read_bag(path: Path, *, topic: str, odom_topic: str = "", tf: str = "",
             plane: str = "xy") -> tuple[PoseLog, PoseLog | None, dict]:
    """The pose source and the odometry source (or None) of a bag, and facts for the manifest.

    Parameters
    ----------
    topic : str
        The pose source (Odometry or PoseStamped, or a TFMessage topic with ``tf``). Empty: the tf topic when
        ``tf`` is given, else the only Odometry/PoseStamped topic of the bag.
    odom_topic : str
        The odometry source (``odom_*`` fields), optional.
    tf : str
        ``PARENT:CHILD`` for a TFMessage pose source.

    Raises
    ------
    SourceError
        The bag cannot be opened, a topic is missing (the line lists the bag's topics and types), its type is not
        supported, or it has no message (for tf: no PARENT → CHILD transform).
    """
    any_reader = _anyreader()
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(TF_MSG, TF))
    try:
        reader = any_reader(bag_paths(path), default_typestore=store)
        reader.open()
    except FileNotFoundError:
        raise SourceError(f"cannot read {path} (no such file or folder); check the path") from None
    except Exception as exc:  # rosbags raises its own errors (and others) for anything it cannot parse
        raise SourceError(f"cannot read {path} as a ROS bag ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    try:
        by_topic = {c.topic: c for c in reader.connections}
        if not topic:
            if tf:
                topic = "/tf" if "/tf" in by_topic else ""
            else:
                poses = [c.topic for c in reader.connections if c.msgtype in (ODOMETRY, POSE_STAMPED)
                         and c.topic != odom_topic]
                topic = poses[0] if len(set(poses)) == 1 else ""
            if not topic:
                raise SourceError(f"{path.name}: expected --topic (the pose source), got none; the bag has "
                                  f"{_topics_line(reader)}")
        facts: dict[str, Any] = {"topic": topic, "odom_topic": odom_topic or None, "tf": tf or None}
        log = _read_topic(reader, path, topic, tf, plane, facts, "topic")
        odom = _read_topic(reader, path, odom_topic, "", plane, facts, "odom") if odom_topic else None
        facts["messages"] = facts.pop("topic_messages") + facts.pop("odom_messages", 0)
        return log, odom, facts
    finally:
        reader.close()


def _read_topic(reader: Any, path: Path, topic: str, tf: str, plane: str, facts: dict, key: str) -> PoseLog:
    conns = [c for c in reader.connections if c.topic == topic]
    flag = "--topic" if key == "topic" else "--odom-topic"
    if not conns:
        raise SourceError(f"{path.name}: expected the topic {topic} ({flag}), got none; the bag has {_topics_line(reader)}")
    msgtype = conns[0].msgtype
    if msgtype not in SUPPORTED:
        raise SourceError(f"{path.name}: topic {topic} is {msgtype}; expected {', '.join(SUPPORTED)}")
    if msgtype == TF and not tf:
        raise SourceError(f"{path.name}: topic {topic} is a TFMessage; expected --tf PARENT:CHILD to say which transform")
    parent, _, child = tf.partition(":")
    t, xyz, quat = [], [], []
    twist = 0
    n = 0
    ros2 = bool(reader.is2)
    for conn, _, raw in reader.messages(connections=conns):
        n += 1
        if msgtype != TF:
            try:
                stamp, pose, tw = _fast_pose(raw, ros2=ros2, odom=msgtype == ODOMETRY)
            except StructError:
                raise SourceError(f"{path.name}: message {n} of {topic} is truncated or not a {msgtype}") from None
            t.append(stamp)
            xyz.append(pose[:3])
            quat.append(pose[3:])
            if tw is not None:
                twist += bool(tw[0] or tw[1] or tw[5])
            continue
        msg = reader.deserialize(raw, conn.msgtype)
        for tr in msg.transforms:
            if tr.header.frame_id.lstrip("/") == parent.lstrip("/") and tr.child_frame_id.lstrip("/") == child.lstrip("/"):
                t.append(_stamp(tr.header))
                v, r = tr.transform.translation, tr.transform.rotation
                xyz.append((v.x, v.y, v.z))
                quat.append((r.x, r.y, r.z, r.w))
    facts[f"{key}_messages"] = n
    facts[f"{key}_type"] = msgtype
    if msgtype == ODOMETRY:
        facts[f"{key}_twist"] = twist > 0
    if not t:
        what = f"no transform {parent} -> {child}" if msgtype == TF else "no message"
        raise SourceError(f"{path.name}: topic {topic} ({flag}) has {what}; expected at least 2 poses")
    order_t = np.asarray(t, dtype=np.float64)
    q = np.asarray(quat, dtype=np.float64)
    return PoseLog(order_t, project(np.asarray(xyz, dtype=np.float64), plane), yaw_of_quaternion(q, plane),
                   f"{path.name} {topic}" + (f" ({tf})" if tf else ""))
