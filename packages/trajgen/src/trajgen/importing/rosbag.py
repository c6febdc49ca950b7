"""ROS bags (ROS 1 ``.bag``, ROS 2 ``.db3`` and ``.mcap``) through ``rosbags`` (pure Python, ``trajgen[ros]``).

Messages read, with the time of each from its header stamp:

- ``nav_msgs/msg/Odometry``: ``pose.pose`` (and whether ``twist.twist`` is filled, for the source block);
- ``geometry_msgs/msg/PoseStamped``: ``pose``; ``geometry_msgs/msg/PoseWithCovarianceStamped`` (e.g. AMCL's
  ``/amcl_pose``): ``pose.pose`` (it lies where a PoseStamped's pose does);
- ``tf2_msgs/msg/TFMessage`` (``/tf``, ``/tf_static``): the transforms from frame PARENT to frame CHILD
  (``--tf PARENT:CHILD``), a direct edge of the tree.

``rosbags`` is imported only here, when a bag is read.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Iterator
from pathlib import Path
from struct import Struct
from typing import Any

import numpy as np

from trajgen.errors import SourceError
from trajgen.importing.log import PoseLog, project, yaw_of_quaternion

ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POSE_COV_STAMPED = "geometry_msgs/msg/PoseWithCovarianceStamped"
TF = "tf2_msgs/msg/TFMessage"
SUPPORTED = (ODOMETRY, POSE_STAMPED, POSE_COV_STAMPED, TF)
#: tf2_msgs is not in rosbags' bundled stores; ROS 2 bags without embedded definitions need it registered
TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"
INSTALL = "reading ROS bags needs the rosbags package: pip install 'trajgen[ros]' (or pip install rosbags)"


def _anyreader() -> Any:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:
        raise SourceError(INSTALL) from None
    return AnyReader


@functools.lru_cache(maxsize=1)
def _default_store() -> Any:
    """The types of ROS 2 Humble and tf2_msgs, for bags that carry no message definitions (built once)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(TF_MSG, TF))
    return store


def bag_paths(path: Path) -> list[Path]:
    """What AnyReader opens: the ``.bag`` file, or the ROS 2 bag folder (a ``.db3``/``.mcap`` file's folder
    when it holds ``metadata.yaml``, else the file itself)."""
    path = Path(path)
    if path.is_file() and path.suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").is_file():
        return [path.parent]
    return [path]


#: Messages decoded together by :func:`decode_poses` (bounds the temporary index arrays to about 25 MB).
CHUNK = 50_000


def _gather(buf: np.ndarray, at: np.ndarray, n_bytes: int, dtype: str) -> np.ndarray:
    """The values of ``dtype`` in the ``n_bytes`` bytes of ``buf`` from each offset ``at`` (k,): (k, n_bytes/size)."""
    return np.ascontiguousarray(buf[at[:, None] + np.arange(n_bytes)]).view(dtype)


def decode_poses(raws: list[bytes | memoryview], *, ros2: bool, odom: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Stamps (k,) s, poses (k, 7) = (x, y, z, qx, qy, qz, qw) and twists (k, 6) (Odometry only, else None) of
    serialized Odometry (``odom``), PoseStamped or PoseWithCovarianceStamped messages (the pose right after the
    header in both), read at their field offsets, all at once (numpy).

    ROS 2 (CDR): a 4-byte encapsulation header (little-endian only here), then fields aligned to their size from
    byte 4, strings as a uint32 length (with the final NUL) and the bytes. ROS 1: packed, the header with ``seq``
    first, strings as a length and the bytes. With it a bag is read 4–6× faster than with rosbags' deserializer
    (bench/trajgen_import.py).

    Raises
    ------
    ValueError
        A message shorter than its fields, or a big-endian CDR message.
    """
    lens = np.fromiter((len(r) for r in raws), dtype=np.int64, count=len(raws))
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
    buf = np.frombuffer(b"".join(raws), dtype=np.uint8)
    if (lens < 16).any():
        raise ValueError("message shorter than its header")
    if ros2 and (buf[starts + 1] != 1).any():
        raise ValueError("big-endian CDR")
    sec = _gather(buf, starts + 4, 4, "<i4" if ros2 else "<u4")[:, 0].astype(np.float64)
    nsec = _gather(buf, starts + 8, 4, "<u4")[:, 0].astype(np.float64)
    rel = 16 + _gather(buf, starts + 12, 4, "<u4")[:, 0].astype(np.int64)
    if odom:
        if ros2:
            rel = 4 + ((rel - 1) & ~3)
        if (rel + 4 > lens).any():
            raise ValueError("message shorter than its child_frame_id")
        rel = rel + 4 + _gather(buf, starts + rel, 4, "<u4")[:, 0].astype(np.int64)
    if ros2:
        rel = 4 + ((rel + 3) & ~7)
    end = rel + (56 + 288 + 48 if odom else 56)
    if (end > lens).any():
        raise ValueError("message shorter than its pose")
    pose = _gather(buf, starts + rel, 56, "<f8")
    twist = _gather(buf, starts + rel + 344, 48, "<f8") if odom else None
    return sec + 1e-9 * nsec, pose, twist


#: The ``op`` field of a ROS 1 message data record and of a connection record, with its length prefix.
_OP_MESSAGE, _OP_CONNECTION = b"\x04\x00\x00\x00op=\x02", b"\x04\x00\x00\x00op=\x07"


def _ros1_data(reader: Any, conns: list[Any]) -> Iterator[memoryview] | None:
    """The message data of ``conns`` in a ROS 1 bag, in time order, read from its chunks by the bag's index
    (what rosbags' ``Reader.messages`` does, without parsing each record's header into a dict, building a tuple
    and copying the data: ``read_bag`` runs about 1.7× faster on a ROS 1 bag); None where the reader is not one
    ROS 1 bag in the layout of rosbags 0.10–0.11 (``indexes``, ``chunks``, ``bio``), and then rosbags' public
    iteration is used. Tested to give what that iteration gives, bit for bit.

    Record layout (ROS bag 2.0): ``<u32 header length><fields><u32 data length><data>``, each field
    ``<u32 length>name=value``; the index points at a message data record (op 0x02), or at connection records
    (op 0x07) just before it.
    """
    try:
        (bag,) = reader.readers
        entries = sorted(itertools.chain.from_iterable(bag.indexes[c.id] for c in conns))
        chunks, bio = bag.chunks, bag.bio
        if not entries or not all(hasattr(e, "chunk_pos") and hasattr(e, "offset") for e in entries[:1]):
            return None
    except (AttributeError, KeyError, TypeError, ValueError):
        return None

    def records() -> Iterator[memoryview]:
        cache: dict[int, tuple[bytes, memoryview]] = {}
        u32 = Struct("<I").unpack_from
        for e in entries:
            got = cache.get(e.chunk_pos)
            if got is None:
                info = chunks[e.chunk_pos]
                bio.seek(info.datapos)
                raw = info.decompressor(bio.read(info.datasize))
                if len(cache) >= 4:  # entries of one topic run through the chunks in order
                    cache.pop(next(iter(cache)))
                got = cache[e.chunk_pos] = (raw, memoryview(raw))
            data, view = got
            off = e.offset
            while True:
                (hl,) = u32(data, off)
                (dl,) = u32(data, off + 4 + hl)
                if data.find(_OP_MESSAGE, off + 4, off + 4 + hl) >= 0:
                    yield view[off + 8 + hl : off + 8 + hl + dl]
                    break
                if data.find(_OP_CONNECTION, off + 4, off + 4 + hl) < 0:
                    raise SourceError(f"expected a message record at offset {off} of a chunk, got another; the bag is "
                                      "damaged")
                off += 8 + hl + dl  # a connection record before the message

    return records()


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
        The pose source (Odometry, PoseStamped, PoseWithCovarianceStamped, or a TFMessage topic with ``tf``).
        Empty: the tf topic when ``tf`` is given, else the only pose topic of the bag.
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
    store = _default_store()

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
                poses = [c.topic for c in reader.connections if c.msgtype in (ODOMETRY, POSE_STAMPED, POSE_COV_STAMPED)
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
    t: list[float] = []
    xyz: list[tuple[float, float, float]] = []
    quat: list[tuple[float, float, float, float]] = []
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = []
    raws: list[bytes | memoryview] = []
    n = 0

    def decode() -> None:
        try:
            parts.append(decode_poses(raws, ros2=bool(reader.is2), odom=msgtype == ODOMETRY))
        except ValueError as exc:
            raise SourceError(f"{path.name}: a message of {topic} is not a {msgtype} ({exc})") from None
        raws.clear()

    fast = _ros1_data(reader, conns) if msgtype != TF else None
    if fast is not None:
        for raw in fast:
            n += 1
            raws.append(raw)
            if len(raws) == CHUNK:
                decode()
    for conn, _, raw in reader.messages(connections=conns) if fast is None else ():
        n += 1
        if msgtype != TF:
            raws.append(raw)
            if len(raws) == CHUNK:
                decode()
            continue
        msg = reader.deserialize(raw, conn.msgtype)
        for tr in msg.transforms:
            if tr.header.frame_id.lstrip("/") == parent.lstrip("/") and tr.child_frame_id.lstrip("/") == child.lstrip("/"):
                t.append(_stamp(tr.header))
                v, r = tr.transform.translation, tr.transform.rotation
                xyz.append((v.x, v.y, v.z))
                quat.append((r.x, r.y, r.z, r.w))
    if raws:
        decode()
    if parts:
        stamps = np.concatenate([p[0] for p in parts])
        poses = np.concatenate([p[1] for p in parts])
        twists = [p[2] for p in parts if p[2] is not None]
        twist = int(np.any([(tw[:, [0, 1, 5]] != 0).any() for tw in twists])) if twists else 0
    else:
        stamps = np.asarray(t, dtype=np.float64)
        poses = np.concatenate([np.asarray(xyz, dtype=np.float64).reshape(-1, 3),
                                np.asarray(quat, dtype=np.float64).reshape(-1, 4)], axis=1)
        twist = 0
    facts[f"{key}_messages"] = n
    facts[f"{key}_type"] = msgtype
    if msgtype == ODOMETRY:
        facts[f"{key}_twist"] = twist > 0
    if not len(stamps):
        what = f"no transform {parent} -> {child}" if msgtype == TF else "no message"
        raise SourceError(f"{path.name}: topic {topic} ({flag}) has {what}; expected at least 2 poses")
    return PoseLog(stamps, project(poses[:, :3], plane), yaw_of_quaternion(poses[:, 3:], plane),
                   f"{path.name} {topic}" + (f" ({tf})" if tf else ""))
