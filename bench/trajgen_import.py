"""trajgen import: poses per second from a text log and messages per second from a bag, each against its
baseline measured in this process, alternating rounds (median of the rounds).

- TUM text log of N poses (100 Hz, a circle): ``trajgen.importing.import_log`` (read, resample to 0.2 s, 100-step
  windows in blocks of 200 steps, fields, Parquet shards, manifest and card) and its reader alone (``read_tum``),
  against ``numpy.loadtxt`` of the same file (the aim: at least 100,000 poses/s imported);
- a ROS 1 bag and a ROS 2 bag (sqlite3) of M nav_msgs/Odometry messages: the import's bag reader (``read_bag``,
  stamps and poses of every message; ROS 1 from the chunks by the bag's index) and the whole import, against rosbags' reader alone (``AnyReader`` opened
  and every raw message of the topic iterated, nothing decoded), and rosbags' own deserializer for reference
  (the aim: at least 50,000 messages/s).

    python bench/trajgen_import.py [--poses N] [--messages M] [--rounds R]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from trajgen.importing import ImportOptions, import_log
from trajgen.importing.rosbag import read_bag
from trajgen.importing.text import read_tum


def circle(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = 0.05 * t
    return np.stack([10 * np.cos(a), 10 * np.sin(a)], axis=1), a + np.pi / 2


def write_tum(path: Path, n: int) -> Path:
    t = np.arange(n) / 100.0
    pos, hd = circle(t)
    q = np.stack([np.zeros(n), np.zeros(n), np.sin(hd / 2), np.cos(hd / 2)], axis=1)
    np.savetxt(path, np.column_stack([1.7e9 + t, pos, np.zeros(n), q]), fmt="%.9f", header="t x y z qx qy qz qw")
    return path


def write_bag(path: Path, n: int, ros1: bool) -> Path:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = ts.types
    t = np.arange(n) / 50.0
    pos, hd = circle(t)
    v3 = T["geometry_msgs/msg/Vector3"]
    cov = np.zeros(36)
    if ros1:
        from rosbags.rosbag1 import Writer as W1

        writer = W1(path)
    else:
        from rosbags.rosbag2 import Writer as W2

        writer = W2(path, version=9)
    with writer as w:
        conn = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
        for i in range(n):
            sec, nsec = 1_700_000_000 + int(t[i]), int(round((t[i] % 1) * 1e9)) % 10**9
            stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
            header = T["std_msgs/msg/Header"](**({"seq": i} if ros1 else {}), stamp=stamp, frame_id="odom")
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=pos[i, 0], y=pos[i, 1], z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(hd[i] / 2), w=np.cos(hd[i] / 2)))
            msg = T["nav_msgs/msg/Odometry"](
                header=header, child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=v3(x=0.5, y=0.0, z=0.0), angular=v3(x=0.0, y=0.0, z=0.05)),
                    covariance=cov))
            w.write(conn, int(sec * 1e9) + nsec, serialize(msg, "nav_msgs/msg/Odometry"))
    return path


def timed(fn, *args, **kwargs) -> float:
    t0 = time.perf_counter()
    fn(*args, **kwargs)
    return time.perf_counter() - t0


def reader_alone(path: Path) -> int:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = [c for c in r.connections if c.topic == "/odom"]
        return sum(1 for _ in r.messages(connections=conns))


def deserialized(path: Path) -> int:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        conns = [c for c in r.connections if c.topic == "/odom"]
        return sum(1 for c, _, raw in r.messages(connections=conns) if r.deserialize(raw, c.msgtype) is not None)


def text_log(n: int, rounds: int, tmp: Path) -> None:
    src = write_tum(tmp / "log.tum", n)
    opts = ImportOptions(kind="tum", n_steps=100, block_steps=200)
    base, ours, reader = [], [], []
    for r in range(rounds):
        base.append(n / timed(np.loadtxt, src))
        reader.append(n / timed(read_tum, src, "xy"))
        ours.append(n / timed(import_log, src, tmp / f"tum{r}", opts))
    b, o, k = statistics.median(base), statistics.median(ours), statistics.median(reader)
    print(f"TUM text log, {n} poses ({src.stat().st_size / 1e6:.1f} MB), median of {rounds} rounds:")
    print(f"  numpy.loadtxt alone                       {b:>10,.0f} poses/s")
    print(f"  read_tum (loadtxt + yaw + projection)     {k:>10,.0f} poses/s   ratio {k / b:.2f}")
    print(f"  trajgen import, whole (to a dataset)      {o:>10,.0f} poses/s   ratio {o / b:.2f}   aim >= 100,000: "
          f"{'met' if o >= 1e5 else 'NOT met'}")


def bags(m: int, rounds: int, tmp: Path) -> None:
    for name, ros1 in (("ROS 1 .bag", True), ("ROS 2 .db3", False)):
        src = write_bag(tmp / ("odom.bag" if ros1 else "odom_ros2"), m, ros1)
        opts = ImportOptions(kind="rosbag", topic="/odom", n_steps=100, block_steps=200)
        base, deser, reader, ours = [], [], [], []
        for r in range(rounds):
            base.append(m / timed(reader_alone, src))
            reader.append(m / timed(read_bag, src, topic="/odom"))
            ours.append(m / timed(import_log, src, tmp / f"bag{int(ros1)}{r}", opts))
            if r == 0:
                deser.append(m / timed(deserialized, src))
        b, d, k, o = (statistics.median(x) for x in (base, deser, reader, ours))
        print(f"{name}, {m} nav_msgs/Odometry messages, median of {rounds} rounds:")
        print(f"  rosbags AnyReader alone (raw messages)    {b:>10,.0f} msgs/s")
        print(f"  rosbags AnyReader + deserialize           {d:>10,.0f} msgs/s   ratio {d / b:.2f} (one round)")
        print(f"  read_bag (fixed-offset decoding)          {k:>10,.0f} msgs/s   ratio {k / b:.2f}")
        print(f"  trajgen import, whole (to a dataset)      {o:>10,.0f} msgs/s   ratio {o / b:.2f}   aim >= 50,000: "
              f"{'met' if o >= 5e4 else 'NOT met'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--poses", type=int, default=500_000, help="poses in the TUM log")
    ap.add_argument("--messages", type=int, default=100_000, help="Odometry messages per bag")
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        text_log(a.poses, a.rounds, Path(d))
        bags(a.messages, a.rounds, Path(d))


if __name__ == "__main__":
    main()
