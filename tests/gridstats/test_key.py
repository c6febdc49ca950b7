"""``--key``: score another per-trajectory array of an activations file (issue 15, item 7), and the report's
hexagonality figure."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import gridstats as gs
from gridstats.io import read_activations

EXT = ((-1.0, 1.0), (-1.0, 1.0))


def _data(N=4, T=1500, K=5, H=3, seed=0):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-1, 1, (N, T, 2)).astype(np.float32)
    act = rng.random((N, T, K)).astype(np.float32)
    x, y = pos[..., 0], pos[..., 1]
    lstm = np.stack([np.cos(8 * x) + np.cos(8 * y), np.cos(9 * x), rng.random((N, T))], axis=-1)[..., :H]
    return {"activations": act, "positions": pos, "lstm": lstm.astype(np.float32),
            "lstm_cell": (2 * lstm).astype(np.float32), "extent": np.array(EXT),
            "traj_id": np.arange(N), "bad": rng.random((N, T - 1, 2)).astype(np.float32)}  # fmt: skip


def _write(path, d):
    if path.suffix == ".npz":
        np.savez(path, **d)
    elif path.suffix == ".h5":
        with h5py.File(path, "w") as f:
            for k, v in d.items():
                f[k] = v
    else:
        N = d["positions"].shape[0]
        cols = {}
        for k in ("activations", "positions", "lstm", "lstm_cell"):
            v = d[k]
            flat = pa.array(v.reshape(-1))
            inner = pa.FixedSizeListArray.from_arrays(flat, v.shape[-1])
            cols[k] = pa.FixedSizeListArray.from_arrays(inner, v.shape[1])
        cols["traj_id"] = pa.array(np.arange(N))
        t = pa.table(cols).replace_schema_metadata({b"extent": json.dumps([list(e) for e in EXT]).encode()})
        pq.write_table(t, path)
    return path


@pytest.mark.parametrize("suffix", [".npz", ".h5", ".parquet"])
def test_read_activations_reads_the_key(tmp_path, suffix):
    d = _data()
    path = _write(tmp_path / f"a{suffix}", d)
    r = read_activations(path, key="lstm")
    assert r["key"] == "lstm" and r["activations"].shape == (4 * 1500, 3)
    np.testing.assert_array_equal(r["activations"], d["lstm"].reshape(-1, 3))
    assert read_activations(path)["key"] == "activations"
    with pytest.raises(gs.GridstatsInputError, match=r"expected key 'nosuch' to score, got keys \[.*'lstm'.*\]"):
        read_activations(path, key="nosuch")


def test_a_key_of_the_wrong_shape_is_one_error(tmp_path):
    path = _write(tmp_path / "a.npz", _data())
    with pytest.raises(gs.GridstatsInputError, match=r"expected 'bad' of shape \(N, steps, K\) matching 'positions'"):
        read_activations(path, key="bad")
    with pytest.raises(gs.GridstatsInputError, match="expected 'traj_id' of shape"):
        read_activations(path, key="traj_id")
    np.save(tmp_path / "p.npy", np.zeros((10, 2)))
    np.save(tmp_path / "p.positions.npy", np.zeros((10, 2)))
    with pytest.raises(gs.GridstatsInputError, match="holds the activations alone"):
        read_activations(tmp_path / "p.npy", key="lstm")


def _cli(tmp_path, *args):
    r = subprocess.run([sys.executable, "-m", "gridstats.cli", *map(str, args)], capture_output=True, text=True,
                       cwd=tmp_path)  # fmt: skip
    return r.returncode, r.stdout, r.stderr


def test_score_key_through_the_command(tmp_path):
    path = _write(tmp_path / "a.npz", _data())
    code, out, err = _cli(tmp_path, "score", path, "--key", "lstm", "--out", tmp_path / "s.parquet", "--bins", 16)
    assert code == 0, err
    t = pq.read_table(tmp_path / "s.parquet")
    assert t.num_rows == 3 and "(3 units" in out
    meta = json.loads(t.schema.metadata[b"gridstats"])
    assert meta["source"]["key"] == "lstm"
    # the same as scoring the array through the API
    d = _data()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        api = gs.score(d["positions"], None, d["lstm"], bins=16, extent=EXT)
    np.testing.assert_array_equal(np.asarray(t["score_60"]), np.asarray(api["score_60"]))
    np.testing.assert_array_equal(np.asarray(t["hex_share"]), np.asarray(api["hex_share"]))
    code, _, err = _cli(tmp_path, "score", path, "--out", tmp_path / "d.parquet", "--bins", 16)
    assert code == 0 and json.loads(pq.read_table(tmp_path / "d.parquet").schema.metadata[b"gridstats"])["source"]["key"] == "activations"


@pytest.mark.parametrize("key, message", [
    ("nosuch", "expected key 'nosuch' to score, got keys ['activations', 'bad', 'extent', 'lstm', 'lstm_cell', "
               "'positions', 'traj_id']"),
    ("bad", "expected 'bad' of shape (N, steps, K) matching 'positions' (4, 1500, 2), got (4, 1499, 2)"),
])  # fmt: skip
@pytest.mark.parametrize("command", ["score", "report"])
def test_bad_key_is_one_line_and_exit_2(tmp_path, key, message, command):
    path = _write(tmp_path / "a.npz", _data())
    out = tmp_path / ("s.parquet" if command == "score" else "rep")
    code, stdout, err = _cli(tmp_path, command, path, "--key", key, "--out", out)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "s.parquet").exists()


def test_report_with_key_has_the_share_histogram_and_column(tmp_path):
    path = _write(tmp_path / "a.npz", _data())
    code, out, err = _cli(tmp_path, "report", path, "--key", "lstm_cell", "--out", tmp_path / "rep", "--bins", 16)
    assert code == 0, err
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "hex share histogram" in page and "<th>score_60</th><th>hex_share</th>" in page
    assert (tmp_path / "rep" / "hex_share_histogram.png").stat().st_size > 1000
    meta = json.loads(pq.read_table(tmp_path / "rep" / "scores.parquet").schema.metadata[b"gridstats"])
    assert meta["source"]["key"] == "lstm_cell"


def test_help_explains_key(tmp_path):
    code, out, _ = _cli(tmp_path, "score", "--help")
    assert code == 0 and "--key" in out and "lstm" in out


def test_share_histogram_takes_arrays():
    from gridstats.plots import share_histogram

    fig = share_histogram(np.array([0.1, 0.9, np.nan, 0.95]), np.array([0.9]))
    ax = fig.axes[0]
    assert "six-fold share" in ax.get_xlabel() and len(ax.patches) == 50
