"""trajgen import --kind rosbag: bags written here by rosbags' own writers (ROS 1 .bag, ROS 2 .db3 and .mcap),
Odometry with and without twist, PoseStamped, tf; the odom_* fields; missing topics and unsupported types."""

import sys

import _import_helpers as H  # registered by tests/trajgen/conftest.py: this folder is not a package
import numpy as np
import pytest

R, W, check_identities, circle, cli, finals, shards, wrap = (
    H.R, H.W, H.check_identities, H.circle, H.cli, H.finals, H.shards, H.wrap)

pytest.importorskip("rosbags")

from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

EPOCH = 1_700_000_000
ODOM_TURN, ODOM_SHIFT = 0.7, np.array([3.0, -2.0])  # the odometry frame: turned and shifted from the world


def stamps(duration=60.0, rate=25.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(0, duration, 1 / rate) + rng.uniform(-0.2, 0.2, int(round(duration * rate))) / rate
    t[0] = 0.0
    return np.sort(t)


class Msgs:
    """Message builders of one typestore (ROS 1 headers have a seq)."""

    def __init__(self, store):
        self.ts = get_typestore(store)
        self.ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms\n", "tf2_msgs/msg/TFMessage"))
        self.T = self.ts.types
        self.ros1 = store == Stores.ROS1_NOETIC

    def header(self, t, frame, i):
        sec = int(np.floor(t))
        stamp = self.T["builtin_interfaces/msg/Time"](sec=EPOCH + sec, nanosec=int(round((t - sec) * 1e9)) % 10**9)
        kw = {"seq": i} if self.ros1 else {}
        return self.T["std_msgs/msg/Header"](**kw, stamp=stamp, frame_id=frame)

    def pose(self, xy, hd):
        T = self.T
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(xy[0]), y=float(xy[1]), z=0.3),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=float(np.sin(hd / 2)), w=float(np.cos(hd / 2))))

    def odometry(self, t, xy, hd, i, *, twist, frame="odom"):
        T = self.T
        v3 = T["geometry_msgs/msg/Vector3"]
        tw = T["geometry_msgs/msg/Twist"](linear=v3(x=0.5 if twist else 0.0, y=0.0, z=0.0),
                                          angular=v3(x=0.0, y=0.0, z=W if twist else 0.0))
        return T["nav_msgs/msg/Odometry"](
            header=self.header(t, frame, i), child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(xy, hd), covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)))

    def pose_stamped(self, t, xy, hd, i):
        return self.T["geometry_msgs/msg/PoseStamped"](header=self.header(t, "map", i), pose=self.pose(xy, hd))

    def pose_cov(self, t, xy, hd, i):
        T = self.T
        return T["geometry_msgs/msg/PoseWithCovarianceStamped"](
            header=self.header(t, "map", i),
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(xy, hd), covariance=np.full(36, 0.01)))

    def tf(self, t, xy, hd, i):
        T = self.T

        def tr(parent, child, xy, hd):
            p = self.pose(xy, hd)
            return T["geometry_msgs/msg/TransformStamped"](
                header=self.header(t, parent, i), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=p.position.x, y=p.position.y, z=p.position.z),
                    rotation=p.orientation))

        return T["tf2_msgs/msg/TFMessage"](transforms=[tr("base_link", "laser", (0.2, 0.0), 0.0),
                                                       tr("map", "base_link", xy, hd)])

    def string(self, text):
        return self.T["std_msgs/msg/String"](data=text)


def to_odom_frame(pos, hd):
    c, s = np.cos(ODOM_TURN), np.sin(ODOM_TURN)
    return pos @ np.array([[c, s], [-s, c]]) + ODOM_SHIFT, hd + ODOM_TURN


def write_bag(path, store, *, twist=True, backwards_at=None, duration=40.0):
    """A bag of /ground_truth (Odometry, twist or not), /odom (Odometry in a turned and shifted frame, 40 Hz),
    /pose (PoseStamped), /tf (map -> base_link beside another transform) and /chatter (String)."""
    mk = Msgs(store)
    t = stamps(duration)
    pos, hd = circle(t)
    to = stamps(duration, rate=20.0, seed=1)
    opos, ohd = to_odom_frame(*circle(to))
    topics = {"/ground_truth": "nav_msgs/msg/Odometry", "/odom": "nav_msgs/msg/Odometry",
              "/pose": "geometry_msgs/msg/PoseStamped", "/tf": "tf2_msgs/msg/TFMessage", "/chatter": "std_msgs/msg/String",
              "/amcl_pose": "geometry_msgs/msg/PoseWithCovarianceStamped"}
    records = []
    for i, ti in enumerate(t):
        ts = ti if backwards_at is None or i != backwards_at else ti - 1.0
        records += [(ti, "/ground_truth", mk.odometry(ts, pos[i], hd[i], i, twist=twist, frame="map")),
                    (ti, "/pose", mk.pose_stamped(ti, pos[i], hd[i], i)), (ti, "/tf", mk.tf(ti, pos[i], hd[i], i)),
                    (ti, "/amcl_pose", mk.pose_cov(ti, pos[i], hd[i], i))]
    records += [(ti, "/odom", mk.odometry(ti, opos[i], ohd[i], i, twist=twist)) for i, ti in enumerate(to)]
    records.append((0.5, "/chatter", mk.string("hello")))
    records.sort(key=lambda r: r[0])
    if store == Stores.ROS1_NOETIC:
        from rosbags.rosbag1 import Writer

        with Writer(path) as w:
            conns = {k: w.add_connection(k, v, typestore=mk.ts) for k, v in topics.items()}
            for ti, k, msg in records:
                w.write(conns[k], int((EPOCH + ti) * 1e9), mk.ts.serialize_ros1(msg, topics[k]))
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if path.name.endswith("mcap") else StoragePlugin.SQLITE3
        with Writer(path, version=9, storage_plugin=plugin) as w:
            conns = {k: w.add_connection(k, v, typestore=mk.ts) for k, v in topics.items()}
            for ti, k, msg in records:
                w.write(conns[k], int((EPOCH + ti) * 1e9), mk.ts.serialize_cdr(msg, topics[k]))
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("bags")
    return {"ros1": write_bag(d / "run.bag", Stores.ROS1_NOETIC),
            "ros2": write_bag(d / "run_db3", Stores.ROS2_HUMBLE, twist=False),
            "mcap": write_bag(d / "run_mcap", Stores.ROS2_HUMBLE)}


def check_circle(a):
    """Targets on the analytic circle, headings its tangent, yaw rate W."""
    p = a["target_pos"].astype(np.float64)
    np.testing.assert_allclose(np.hypot(p[..., 0], p[..., 1]), R, atol=1e-5)
    assert np.abs(wrap(a["target_hd"] - (np.arctan2(p[..., 1], p[..., 0]) + np.pi / 2))).max() < 1e-5
    np.testing.assert_allclose(a["ang_vel"], W, atol=1e-4)
    np.testing.assert_allclose(a["lin_vel"], 2 * R * np.sin(W * 0.2 / 2) / 0.2, atol=1e-4)


@pytest.mark.parametrize("which", ["ros1", "ros2", "mcap", "mcap_file"])
def test_ground_truth_and_odometry(bags, which, tmp_path, capsys):
    out = tmp_path / "ds"
    src = bags[which] if which != "mcap_file" else next(bags["mcap"].glob("*.mcap"))  # the file in its bag folder
    rc, _, err = cli(capsys, "import", src, "--kind", "rosbag", "--topic", "/ground_truth", "--odom-topic",
                     "/odom", "--out", out, "--steps", 20, "--block", 40, "-q")
    assert rc == 0, err
    m, data = shards(out)
    src = m["source"]
    assert src["topic"] == "/ground_truth" and src["odom_topic"] == "/odom" and src["topic_type"] == "nav_msgs/msg/Odometry"
    assert src["topic_twist"] is (which != "ros2") and src["odom_twist"] is (which != "ros2")
    assert src["file"] == ("run_mcap" if which == "mcap" else src["file"])
    assert src["n_poses"] == 1000 and src["odom_n_poses"] == 800 and src["t_start_s"] == EPOCH
    assert {"odom_pos", "odom_hd", "odom_lin_vel", "odom_ang_vel", "odom_ego_vel"} <= set(m["fields"])
    assert m["absent_fields"] == ["action", "cmd_ang"] and "rosbags" in m["versions"]
    for a in data.values():
        check_circle(a)
        check_identities(a, 0.2)
        check_identities(a, 0.2, prefix="odom_")
        # the odometry is the same path in a turned frame: moved to each window's start, it is the ground truth
        assert np.abs(a["odom_pos"] - a["target_pos"]).max() < 1e-5
        assert np.abs(wrap(a["odom_hd"] - a["target_hd"])).max() < 1e-5


def test_pose_stamped_pose_with_covariance_and_tf_give_the_same_windows(bags, tmp_path, capsys):
    got = {}
    for name, extra in (("pose", ["--topic", "/pose"]), ("tf", ["--tf", "map:base_link"]),
                        ("amcl", ["--topic", "/amcl_pose"]), ("gt", ["--topic", "/ground_truth"])):
        rc, _, err = cli(capsys, "import", bags["ros1"], "--kind", "rosbag", *extra, "--out", tmp_path / name,
                         "--steps", 20, "--block", 40, "-q")
        assert rc == 0, err
        m, got[name] = shards(tmp_path / name)
        assert "odom_pos" not in m["fields"]
    check_circle(got["tf"]["train"])
    assert m["source"]["tf"] is None
    for name in ("pose", "tf", "amcl"):
        for split in ("train", "eval"):
            for k, v in got["gt"][split].items():
                np.testing.assert_array_equal(got[name][split][k], v, err_msg=f"{name} {k}")


def test_ros1_chunk_reader_equals_rosbags_iteration(bags, monkeypatch):
    """The ROS 1 fast path (message data read from the chunks by the bag's index) gives what rosbags' public
    iteration gives, bit for bit, for every topic kind it serves."""
    import trajgen.importing.rosbag as rb

    for topic in ("/ground_truth", "/pose", "/odom", "/amcl_pose"):
        fast = rb.read_bag(bags["ros1"], topic=topic)
        with monkeypatch.context() as m:
            m.setattr(rb, "_ros1_data", lambda reader, conns: None)
            slow = rb.read_bag(bags["ros1"], topic=topic)
        for a, b in ((fast[0].t, slow[0].t), (fast[0].pos, slow[0].pos), (fast[0].hd, slow[0].hd)):
            assert np.array_equal(a, b), topic
        assert fast[2] == slow[2]


@pytest.mark.parametrize("case", ["missing", "odom_missing", "unsupported", "tf_pair", "backwards", "not_a_bag",
                                  "no_rosbags"])
def test_bad_bags(bags, tmp_path, capsys, monkeypatch, case):
    src, extra = bags["ros1"], ["--topic", "/ground_truth"]
    if case == "missing":
        extra, want = ["--topic", "/gt"], ("expected the topic /gt (--topic), got none; the bag has /amcl_pose "
                                           "(geometry_msgs/msg/PoseWithCovarianceStamped), /chatter (std_msgs/msg/String), "
                                           "/ground_truth (nav_msgs/msg/Odometry), /odom")
    elif case == "odom_missing":
        extra, want = [*extra, "--odom-topic", "/wheel"], "expected the topic /wheel (--odom-topic)"
    elif case == "unsupported":
        extra, want = ["--topic", "/chatter"], "topic /chatter is std_msgs/msg/String; expected nav_msgs/msg/Odometry"
    elif case == "tf_pair":
        extra, want = ["--tf", "map:base_footprint"], "has no transform map -> base_footprint"
    elif case == "backwards":
        src = write_bag(tmp_path / "back.bag", Stores.ROS1_NOETIC, backwards_at=200, duration=20.0)
        want = "expected stamps that never go backwards"
    elif case == "not_a_bag":
        src = tmp_path / "junk.bag"
        src.write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 4)
        want = "as a ROS bag"
    else:
        monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
        want = "pip install 'trajgen[ros]'"
    out = tmp_path / "ds"
    rc, stdout, err = cli(capsys, "import", src, "--kind", "rosbag", *extra, "--out", out, "--steps", 20, "--block", 40)
    assert rc == 2, err
    assert err.startswith("trajgen: error: ") and err.count("\n") == 1 and want in err, err
    assert stdout == "" and finals(out) == []
