"""trajgen import from text and array logs (TUM, KITTI, CSV, npz): values against analytic paths, the FORMAT
identities, gaps, the split by block, resume and refusal, and bad input (one line, exit 2, nothing written)."""

import hashlib
import json

import _import_helpers as H  # registered by tests/trajgen/conftest.py: this folder is not a package
import numpy as np
import pytest

from trajgen.dataset.manifest import validate

R, V, W, EPOCH = H.R, H.V, H.W, H.EPOCH
cli, circle, write_tum, jittered, shards, wrap, start_steps = (
    H.cli, H.circle, H.write_tum, H.jittered, H.shards, H.wrap, H.start_steps)
check_identities, finals = H.check_identities, H.finals


@pytest.fixture(scope="module")
def circle_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("circle")
    t = jittered(100.0)
    pos, hd = circle(t)
    return write_tum(d / "circle.tum", EPOCH + t, pos, hd)


@pytest.fixture(scope="module")
def circle_ds(circle_log, tmp_path_factory):
    from trajgen.importing import ImportOptions, import_log

    out = tmp_path_factory.mktemp("ds") / "circle"
    import_log(circle_log, out, ImportOptions(kind="tum", n_steps=20, block_steps=40, licence="cc0-1.0"))
    return out


def test_circle_positions_and_headings_come_back(circle_ds):
    m, data = shards(circle_ds)
    for split, a in data.items():
        s = start_steps(a)
        np.testing.assert_allclose(s, np.round(s), atol=1e-3)  # every window starts on the dt grid
        k = np.round(s)[:, None] + np.arange(1, 21)  # the step index of each target
        pos, hd = circle(0.2 * k)
        assert np.abs(a["target_pos"] - pos).max() < 1e-5, split
        assert np.abs(wrap(a["target_hd"] - hd)).max() < 1e-5, split
        init_pos, init_hd = circle(0.2 * np.round(s))
        assert np.abs(a["init_pos"] - init_pos).max() < 1e-5
        assert np.abs(wrap(a["init_hd"] - init_hd)).max() < 1e-5
        # the true mean speed of a step is the chord over dt; the yaw rate is exactly W
        np.testing.assert_allclose(a["lin_vel"], 2 * R * np.sin(W * 0.2 / 2) / 0.2, atol=1e-4)
        np.testing.assert_allclose(a["ang_vel"], W, atol=1e-4)
    assert m["backend"] == "import" and m["schema_version"] == 1 and m["geometry"]["shape"] == "polygon"
    assert m["absent_fields"] == ["action", "cmd_ang"]
    assert "action" not in m["fields"] and "cmd_ang" not in m["fields"] and "odom_pos" not in m["fields"]
    src = m["source"]
    assert src["kind"] == "tum" and src["file"] == "circle.tum" and src["heading"] == "log"
    assert src["n_stretches"] == 1 and src["plane"] == "xy" and src["licence"] == "cc0-1.0"
    assert abs(src["duration_s"] - 100.0) < 1e-6 and src["t_start_s"] == EPOCH


def test_split_by_block_shares_no_pose(circle_ds):
    m, data = shards(circle_ds)
    steps = {split: {int(x) for s in np.round(start_steps(a)) for x in range(int(s), int(s) + 21)}
             for split, a in data.items()}
    assert not steps["train"] & steps["eval"]
    n_train, n_eval = (m["splits"][s]["n_trajectories"] for s in ("train", "eval"))
    # 500 steps in blocks of 40 steps (41 poses): 12 blocks of 2 windows each; 4 of them eval
    assert (n_train, n_eval) == (16, 8) and m["source"]["n_blocks"] == {"train": 8, "eval": 4}
    assert m["shards"][0]["traj_id_first"] == 0 and m["shards"][-1]["traj_id_last"] == 23


def test_format_identities(circle_ds):
    _, data = shards(circle_ds)
    for a in data.values():
        check_identities(a, 0.2)


def test_card_validate_info(circle_ds, circle_log, capsys):
    text = (circle_ds / "README.md").read_text()
    assert text.startswith("---\nlicense: cc0-1.0\n")
    assert "circle.tum" in text and hashlib.sha256(circle_log.read_bytes()).hexdigest() in text
    assert (circle_ds / "arena.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert validate(circle_ds) == []
    rc, out, _ = cli(capsys, "info", circle_ds)
    assert rc == 0 and "import from tum circle.tum" in out and "absent       action, cmd_ang" in out
    rc, out, _ = cli(capsys, "validate", circle_ds)
    assert rc == 0 and out.startswith("OK 2 shards verified")
    (circle_ds / "README.md").unlink()
    rc, out, _ = cli(capsys, "card", circle_ds)
    assert rc == 0 and (circle_ds / "README.md").read_text() == text
    rc, _, err = cli(capsys, "manifest", circle_ds)
    assert rc == 2 and "made by `trajgen import`; rerun that same command" in err
    rc, _, err = cli(capsys, "generate", "--out", circle_ds, "--backend", "kinematic", "-q")
    assert rc == 2 and "already holds another dataset" in err


def test_picture_shows_train_and_eval(circle_ds):
    import zlib

    png = (circle_ds / "arena.png").read_bytes()
    i = png.index(b"IDAT")
    (n,) = np.frombuffer(png[i - 4 : i], dtype=">u4")
    raw = np.frombuffer(zlib.decompress(png[i + 4 : i + 4 + int(n)]), dtype=np.uint8).reshape(480, 1 + 480 * 3)
    img = raw[:, 1:].reshape(480, 480, 3)
    blue = np.all(img == (31, 119, 180), axis=-1).sum()
    red = np.all(img == (214, 39, 40), axis=-1).sum()
    assert blue > 100 and red > 50  # both splits are drawn along the circle


def test_gap_splits_the_log(tmp_path, capsys):
    t = jittered(60.0)
    t = np.concatenate([t[t < 25], t[t > 32]])  # 7 s without a pose
    pos, hd = circle(t)
    src = write_tum(tmp_path / "gap.tum", t, pos, hd)
    rc, _, err = cli(capsys, "import", src, "--kind", "tum", "--out", tmp_path / "ds", "--steps", 10, "--block", 20, "-q")
    assert rc == 0, err
    m, data = shards(tmp_path / "ds")
    assert m["source"]["n_stretches"] == 2 and m["source"]["gap_s"] == pytest.approx(0.4)
    for a in data.values():
        pos = np.concatenate([a["init_pos"][:, None], a["target_pos"]], axis=1)
        step = np.linalg.norm(np.diff(pos, axis=1), axis=-1)
        assert step.max() < V * 0.2 * 1.001  # no window jumps over the gap
        ang = np.arctan2(pos[..., 1], pos[..., 0]) % (2 * np.pi) / W
        assert not ((ang > 25) & (ang < 32)).any()  # and none lies in it
    # windows per stretch: the second starts on its own grid at its first stamp
    s = np.concatenate([start_steps(a) * 0.2 for a in data.values()])
    late = s[s > 32]
    np.testing.assert_allclose((late - t[t > 32][0]) / 0.2, np.round((late - t[t > 32][0]) / 0.2), atol=1e-3)


def test_kitti_plane_xz(tmp_path, capsys):
    t = np.arange(0, 40, 0.1)
    a = W * t  # a circle in the x-z plane, counter-clockwise seen from above (from -y)
    x, z = R * np.cos(a), R * np.sin(a)
    h = a + np.pi / 2  # the camera looks along the path: forward (its z axis) = (cos h, 0, sin h)
    fwd = np.stack([np.cos(h), np.zeros_like(h), np.sin(h)], axis=1)
    down = np.tile([0.0, 1.0, 0.0], (len(t), 1))
    right = np.cross(down, fwd)
    rot = np.stack([right, down, fwd], axis=2)  # columns x, y, z of the camera
    rows = np.concatenate([rot, np.stack([x, -1.5 * np.ones_like(x), z], axis=1)[:, :, None]], axis=2)
    np.savetxt(tmp_path / "00.txt", rows.reshape(-1, 12), fmt="%.12e")
    np.savetxt(tmp_path / "times.txt", t, fmt="%.6e")
    rc, _, err = cli(capsys, "import", tmp_path / "00.txt", "--kind", "kitti", "--times", tmp_path / "times.txt",
                     "--out", tmp_path / "ds", "--steps", 10, "--block", 20, "-q")
    assert rc == 0, err
    m, data = shards(tmp_path / "ds")
    assert m["source"]["plane"] == "xz" and m["source"]["times_file"] == "times.txt"
    for arr in data.values():
        ang = np.arctan2(arr["target_pos"][..., 1], arr["target_pos"][..., 0])
        np.testing.assert_allclose(np.hypot(*np.moveaxis(arr["target_pos"], -1, 0)), R, atol=1e-5)
        assert np.abs(wrap(arr["target_hd"] - (ang + np.pi / 2))).max() < 1e-5
        assert (arr["lin_vel"] > 0).all() and np.allclose(arr["ang_vel"], W, atol=1e-4)  # forward, turning left


def quaternion_of(rot):
    """(n, 4) (qx, qy, qz, qw) of rotation matrices (n, 3, 3) with a positive trace (Shepperd's first case)."""
    w = np.sqrt(1 + np.trace(rot, axis1=1, axis2=2)) / 2
    x = (rot[:, 2, 1] - rot[:, 1, 2]) / (4 * w)
    y = (rot[:, 0, 2] - rot[:, 2, 0]) / (4 * w)
    z = (rot[:, 1, 0] - rot[:, 0, 1]) / (4 * w)
    return np.stack([x, y, z, w], axis=1)


def test_tum_plane_xz_agrees_with_kitti(tmp_path, capsys):
    t = np.arange(0, 40, 0.1)
    h = np.pi / 2 + 0.3 * np.sin(0.2 * t)  # heading in the (x, z) plane, counter-clockwise seen from -y
    fwd = np.stack([np.cos(h), np.zeros_like(h), np.sin(h)], axis=1)
    rot = np.stack([np.cross(np.tile([0.0, 1.0, 0.0], (len(t), 1)), fwd), np.tile([0.0, 1.0, 0.0], (len(t), 1)), fwd], axis=2)
    xz = np.cumsum(0.05 * fwd[:, [0, 2]], axis=0)  # driving forward along the optical axis
    xyz = np.stack([xz[:, 0], np.full(len(t), -1.5), xz[:, 1]], axis=1)
    assert (np.trace(rot, axis1=1, axis2=2) > -0.5).all()  # quaternion_of's formula holds
    np.savetxt(tmp_path / "cam.tum", np.column_stack([t, xyz, quaternion_of(rot)]), fmt="%.12f")
    rows = np.concatenate([rot, xyz[:, :, None]], axis=2).reshape(-1, 12)
    np.savetxt(tmp_path / "cam.txt", rows, fmt="%.12e")
    np.savetxt(tmp_path / "times.txt", t, fmt="%.6f")
    common = ["--steps", 10, "--block", 20, "-q"]
    assert cli(capsys, "import", tmp_path / "cam.tum", "--kind", "tum", "--plane", "xz", "--out", tmp_path / "a",
               *common)[0] == 0
    assert cli(capsys, "import", tmp_path / "cam.txt", "--kind", "kitti", "--times", tmp_path / "times.txt", "--out",
               tmp_path / "b", *common)[0] == 0
    _, a = shards(tmp_path / "a")
    _, b = shards(tmp_path / "b")
    for split in a:
        np.testing.assert_allclose(a[split]["target_pos"], b[split]["target_pos"], atol=1e-6)
        assert np.abs(wrap(a[split]["target_hd"] - b[split]["target_hd"])).max() < 1e-5
        assert (a[split]["lin_vel"] > 0).all()  # forward along the optical axis
    k = np.round(start_steps_xz(b["train"]["init_pos"], xz)).astype(int)
    assert np.abs(wrap(b["train"]["init_hd"] - h[2 * k])).max() < 1e-5  # 0.2 s steps of a 0.1 s log


def start_steps_xz(init_pos, xz):
    """The index in the log of each window's init pose (its nearest log position)."""
    d = np.linalg.norm(init_pos[:, None, :].astype(np.float64) - xz[None], axis=-1)
    return np.argmin(d, axis=1) / 2


def test_csv_named_columns_and_reversing(tmp_path, capsys):
    t = np.arange(0, 30, 0.05)
    x = -0.3 * t  # driving backwards along -x while facing +x
    lines = ["frame,yaw_rad,time_s,px,py,quality"] + [f"{i},0.0,{ti:.4f},{xi:.6f},1.0,9" for i, (ti, xi) in
                                                      enumerate(zip(t, x, strict=True))]
    (tmp_path / "log.csv").write_text("\n".join(lines) + "\n")
    rc, _, err = cli(capsys, "import", tmp_path / "log.csv", "--kind", "csv", "--columns", "time_s,px,py,yaw_rad",
                     "--out", tmp_path / "ds", "--steps", 10, "--block", 20, "-q")
    assert rc == 0, err
    m, data = shards(tmp_path / "ds")
    assert m["source"]["columns"] == ["time_s", "px", "py", "yaw_rad"]
    for a in data.values():
        np.testing.assert_allclose(a["lin_vel"], -0.3, atol=1e-5)  # signed: backwards
        assert (a["target_hd"] == 0).all() and (a["ang_vel"] == 0).all()
        check_identities(a, 0.2)


def test_npz_heading_from_tangent_and_standing_still(tmp_path, capsys):
    t = jittered(80.0, seed=3)
    moving_t = np.where(t < 30, t, np.where(t < 40, 30.0, t - 10))  # stands still from 30 s to 40 s
    pos, hd = circle(moving_t)
    np.savez(tmp_path / "path.npz", t=t, pos=pos)
    rc, _, err = cli(capsys, "import", tmp_path / "path.npz", "--kind", "npz", "--out", tmp_path / "ds", "--steps", 10,
                     "--block", 20, "--stride", 5, "-q")
    assert rc == 0, err
    m, data = shards(tmp_path / "ds")
    assert m["source"]["heading"] == "tangent"
    n_still = 0
    for a in data.values():
        pos_all = np.concatenate([a["init_pos"][:, None], a["target_pos"]], axis=1).astype(np.float64)
        hd_all = np.concatenate([a["init_hd"][:, None], a["target_hd"]], axis=1)
        tangent = np.arctan2(pos_all[..., 1], pos_all[..., 0]) + np.pi / 2
        step = np.linalg.norm(np.diff(pos_all, axis=1), axis=-1)
        # where the path moves on both sides of a pose, the heading is the circle's tangent
        moving = np.zeros_like(hd_all, dtype=bool)
        moving[:, 1:-1] = (step[:, :-1] > 0.0999) & (step[:, 1:] > 0.0999)  # full speed: not next to the stop
        assert np.abs(wrap(hd_all - tangent)[moving]).max() < 1e-5
        # standing still, the heading holds: no turn where the position does not change
        still = step < 1e-9
        n_still += still.sum()
        assert (a["ang_vel"][still] == 0).all()
        check_identities(a, 0.2)
    assert n_still > 30


def test_hdf5_and_arena_file(tmp_path, circle_log, capsys):
    (tmp_path / "room.yaml").write_text("shape: circle\nside_m: 21\n")
    rc, _, err = cli(capsys, "import", circle_log, "--kind", "tum", "--out", tmp_path / "h5", "--steps", 20, "--block", 40,
                     "--format", "h5", "--arena-file", tmp_path / "room.yaml", "-q")
    assert rc == 0, err
    m, data = shards(tmp_path / "h5")
    assert m["format"] == "hdf5" and m["schema_version"] == 2 and m["geometry"]["shape"] == "circle"
    assert m["arena"]["xmin"] == -10.5 and validate(tmp_path / "h5") == []
    rc, _, err = cli(capsys, "import", circle_log, "--kind", "tum", "--out", tmp_path / "sq", "--steps", 20, "--block", 40,
                     "--arena", "30x22", "-q")
    m2, data2 = shards(tmp_path / "sq")
    assert rc == 0 and m2["schema_version"] == 1 and m2["geometry"]["shape"] == "rectangle"
    for split in data:
        for k in data[split]:
            assert np.array_equal(data[split][k], data2[split][k]), k  # the same windows, whatever the format


def test_resume_repair_and_refusal(tmp_path, circle_log, capsys):
    out = tmp_path / "ds"
    args = ["import", circle_log, "--kind", "tum", "--out", out, "--steps", 20, "--block", 40, "--per-shard", 5, "-q"]
    assert cli(capsys, *args)[0] == 0
    m = json.loads((out / "manifest.json").read_text())
    assert len(m["shards"]) == 6  # 16 train windows in 4 shards, 8 eval in 2
    rc, _, err = cli(capsys, *args)
    assert rc == 0 and "made 0 shard(s), kept 6" in err
    assert json.loads((out / "manifest.json").read_text()) == m  # untouched
    victim = out / m["shards"][1]["path"]
    blob = bytearray(victim.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    victim.write_bytes(bytes(blob))
    rc, _, err = cli(capsys, *args)
    assert rc == 0 and "made 1 shard(s), kept 5" in err and validate(out) == []
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    rc, _, err = cli(capsys, *[a if a != 20 else 10 for a in args])
    assert rc == 2 and err.count("\n") == 1 and "already holds another dataset" in err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("case", ["backwards", "short", "garbage", "binary", "missing", "columns", "outside", "nan",
                                  "same_stamp", "empty"])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, case):
    t = np.arange(0, 30, 0.1)
    pos, hd = circle(t)
    src = tmp_path / "log.tum"
    kind, extra = "tum", []
    if case == "backwards":
        t2 = t.copy()
        t2[100] = t2[98]
        write_tum(src, t2, pos, hd)
        want = "stamps that never go backwards"
    elif case == "short":
        write_tum(src, t[:20], pos[:20], hd[:20])  # 1.9 s: 9 steps of 0.2 s, and a window needs 20
        want = "too short for one window"
    elif case == "garbage":
        src.write_text("0 1 2 3 0 0 0 1\n0.1 1 2 x 0 0 0 1\n")
        want = "expected 8 numbers per line"
    elif case == "binary":
        src.write_bytes(bytes(range(256)) * 10)
        want = "expected 8 numbers per line"
    elif case == "missing":
        src = tmp_path / "nope.tum"
        want = "cannot read"
    elif case == "columns":
        src = tmp_path / "log.csv"
        src.write_text("time,x,y\n0,0,0\n1,1,1\n")
        kind, extra = "csv", ["--columns", "t,x,y"]
        want = "expected the column(s) t (--columns), got time, x, y"
    elif case == "outside":
        write_tum(src, t, pos, hd)
        extra = ["--arena", "4x4"]
        want = "expected the path inside the arena"
    elif case == "same_stamp":
        write_tum(src, np.zeros_like(t), pos, hd)
        want = "expected at least 2 distinct stamps"
    elif case == "empty":
        src.write_text("# t x y z qx qy qz qw\n")
        want = "got no data"
    else:
        pos[7, 0] = np.nan
        write_tum(src, t, pos, hd)
        want = "NaN"
    out = tmp_path / "ds"
    rc, stdout, err = cli(capsys, "import", src, "--kind", kind, "--out", out, "--steps", 20, "--block", 40, *extra)
    assert rc == 2, err
    assert err.startswith("trajgen: error: ") and err.count("\n") == 1 and want in err, err
    assert stdout == "" and finals(out) == []


@pytest.mark.parametrize("kind", ["tum", "kitti", "csv", "npz", "rosbag"])
@pytest.mark.parametrize("seed", [0, 1])
def test_random_bytes_are_one_line(tmp_path, capsys, kind, seed):
    rng = np.random.default_rng(seed)
    blob = rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()
    src = tmp_path / {"rosbag": "x.bag", "npz": "x.npz"}.get(kind, "x.txt")
    src.write_bytes(blob if seed else b"t,x,y,yaw\n" + blob)
    (tmp_path / "times.txt").write_bytes(blob)
    extra = ["--times", tmp_path / "times.txt"] if kind == "kitti" else []
    rc, stdout, err = cli(capsys, "import", src, "--kind", kind, "--out", tmp_path / "ds", *extra)
    assert rc == 2 and err.startswith("trajgen: error: ") and err.count("\n") == 1, err
    assert stdout == "" and finals(tmp_path / "ds") == []


def test_refuses_a_folder_of_something_else(tmp_path, circle_log, capsys):
    out = tmp_path / "ds"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    rc, _, err = cli(capsys, "import", circle_log, "--kind", "tum", "--out", out, "--steps", 20, "--block", 40)
    assert rc == 2 and "is not empty and is not a trajgen dataset" in err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
