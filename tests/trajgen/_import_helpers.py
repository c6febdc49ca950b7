"""Helpers of the trajgen import tests (test_import.py, test_import_rosbag.py): an in-process CLI, the analytic
circle, reading a dataset back, the FORMAT identities."""

import signal
import sys

import numpy as np

from trajgen.dataset import load_manifest, read_shard

R, V = 10.0, 0.5  # the analytic circle: radius (m), speed (m/s); one lap takes 2πR/V = 126 s
W = V / R
EPOCH = 1.7e9  # stamps of real logs are Unix times


def cli(capsys, *args):
    """Run ``trajgen ARGS`` in this process; return (exit status, stdout, stderr)."""
    from trajgen.cli import main

    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    argv = sys.argv
    sys.argv = ["trajgen", *map(str, args)]
    try:
        main()
        rc = 0
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 1
    finally:
        sys.argv = argv
        for s, h in handlers.items():
            signal.signal(s, h)
    out, err = capsys.readouterr()
    return rc, out, err


def circle(t, phase=0.0):
    """Positions (n, 2) and headings (n,) on the circle at the stamps ``t`` (s from the start)."""
    a = phase + W * t
    return np.stack([R * np.cos(a), R * np.sin(a)], axis=-1), a + np.pi / 2


def quat_z(hd):
    return np.stack([np.zeros_like(hd), np.zeros_like(hd), np.sin(hd / 2), np.cos(hd / 2)], axis=1)


def write_tum(path, t, pos, hd, z=0.0):
    rows = np.column_stack([t, pos, np.full(len(t), z), quat_z(hd)])
    np.savetxt(path, rows, fmt="%.10f", header="timestamp tx ty tz qx qy qz qw")
    return path


def jittered(duration, rate=100.0, seed=0):
    """Stamps at about ``rate`` Hz with ±30 % jitter, from 0 to ``duration`` s."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, duration, 1 / rate) + rng.uniform(-0.3, 0.3, int(np.ceil(duration * rate))) / rate
    t[0], t[-1] = 0.0, duration
    return np.sort(t)


def shards(out):
    m = load_manifest(out)
    data = {}
    for s in m["shards"]:
        a = read_shard(out / s["path"])
        for k, v in a.items():
            data.setdefault(s["split"], {}).setdefault(k, []).append(v)
    return m, {split: {k: np.concatenate(v) for k, v in d.items()} for split, d in data.items()}


def wrap(a):
    return (np.asarray(a, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


def start_steps(a):
    """Step index of each window's init pose along the analytic circle (from its angle; the log is < 1 lap)."""
    ang = np.unwrap(np.arctan2(a["init_pos"][:, 1], a["init_pos"][:, 0]).astype(np.float64))
    return np.mod(ang, 2 * np.pi) / (W * 0.2)


def check_identities(a, dt, prefix=""):
    """The exact identities of datasets/FORMAT.md, to float32 rounding."""
    hd = np.concatenate([a["init_hd"][:, None], a[prefix + "target_hd" if not prefix else "odom_hd"]], axis=1)
    pos = np.concatenate([a["init_pos"][:, None], a["target_pos" if not prefix else "odom_pos"]], axis=1)
    lin, ang, ego = a[prefix + "lin_vel"], a[prefix + "ang_vel"], a[prefix + "ego_vel"]
    dhd = wrap(np.diff(hd.astype(np.float64), axis=1))
    np.testing.assert_allclose(ang.astype(np.float64) * dt, dhd, atol=2e-6)
    step = np.linalg.norm(np.diff(pos.astype(np.float64), axis=1), axis=-1)
    np.testing.assert_allclose(np.abs(lin.astype(np.float64)) * dt, step, atol=4e-6)
    assert np.array_equal(ego[..., 0], lin)
    np.testing.assert_allclose(ego[..., 1], np.sin(ang.astype(np.float64) * dt), atol=1e-6)
    np.testing.assert_allclose(ego[..., 2], np.cos(ang.astype(np.float64) * dt), atol=1e-6)
    assert a[prefix + "lin_vel"].dtype == np.float32 and ego.dtype == np.float32


def finals(out):
    """Files under a final (not hidden) name below ``out``."""
    return [p for p in out.rglob("*") if p.is_file() and not any(part.startswith(".") for part in p.parts[-2:])] \
        if out.exists() else []


