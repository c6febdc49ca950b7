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
from typing import Any

import numpy as np

from trajgen.errors import SourceError
from trajgen.importing.log import PoseLog, project, yaw_of_quaternion

ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TF = "tf2_msgs/msg/TFMessage"
SUPPORTED = (ODOMETRY, POSE_STAMPED, TF)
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
    from rosbags.typesys import Stores, get_typestore

    try:
        reader = any_reader(bag_paths(path), default_typestore=get_typestore(Stores.ROS2_HUMBLE))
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
    for conn, _, raw in reader.messages(connections=conns):
        n += 1
        msg = reader.deserialize(raw, conn.msgtype)
        if msgtype == TF:
            for tr in msg.transforms:
                if tr.header.frame_id.lstrip("/") == parent.lstrip("/") and tr.child_frame_id.lstrip("/") == child.lstrip("/"):
                    t.append(_stamp(tr.header))
                    v, r = tr.transform.translation, tr.transform.rotation
                    xyz.append((v.x, v.y, v.z))
                    quat.append((r.x, r.y, r.z, r.w))
            continue
        pose = msg.pose.pose if msgtype == ODOMETRY else msg.pose
        t.append(_stamp(msg.header))
        xyz.append((pose.position.x, pose.position.y, pose.position.z))
        o = pose.orientation
        quat.append((o.x, o.y, o.z, o.w))
        if msgtype == ODOMETRY:
            lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
            twist += bool(lin.x or lin.y or ang.z)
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
