import json

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import gridstats as gs
from gridstats.cli import app
from gridstats.io import read_activations


@pytest.fixture
def arrays(synth, rng):
    """Episodes (N, steps, U): 4 grid units and 2 noise units."""
    pos, hd = synth.random_walk(40_000, rng)
    grids = [np.maximum(synth.hex_grid(pos[:, 0], pos[:, 1], s, 10.0), 0) for s in (1.2, 1.6, 2.0, 2.4)]
    act = np.stack(grids + [rng.uniform(0, 1, 40_000)] * 2, axis=1).astype(np.float32)
    return {
        "activations": act.reshape(20, 2000, 6),
        "positions": pos.reshape(20, 2000, 2).astype(np.float32),
        "headings": hd.reshape(20, 2000).astype(np.float32),
        "extent": np.array([[-3.2, 3.2], [-3.2, 3.2]]),
        "config": json.dumps({"seed": 7}),
    }


def write_h5(path, a):
    with h5py.File(path, "w") as f:
        for k in ("activations", "positions", "headings", "extent"):
            f[k] = a[k]
        f["config"] = a["config"]  # a string dataset, as the slgcm exporter writes it


def write_parquet_nested(path, a):
    # One row per trajectory, (steps, k) arrays as nested fixed-size lists, constants in the metadata.
    cols = {}
    for k in ("activations", "positions", "headings"):
        arr = a[k]
        col = pa.array(arr.reshape(-1))
        for d in reversed(arr.shape[1:]):
            col = pa.FixedSizeListArray.from_arrays(col, d)
        cols[k] = col
    meta = {"extent": json.dumps(a["extent"].tolist()), "config": a["config"]}
    pq.write_table(pa.table(cols).replace_schema_metadata(meta), path)


def write_parquet_flat(path, a):
    act = a["activations"].reshape(-1, 6)
    pos = a["positions"].reshape(-1, 2)
    t = pa.table({"activations": pa.FixedSizeListArray.from_arrays(pa.array(act.ravel()), 6),
                  "x": pos[:, 0], "y": pos[:, 1], "headings": a["headings"].ravel()})  # fmt: skip
    pq.write_table(t, path)


@pytest.mark.parametrize("fmt", ["npz", "h5", "parquet", "parquet-flat", "npy"])
def test_every_format_reads_the_same_samples(tmp_path, arrays, fmt):
    if fmt == "npz":
        path = tmp_path / "a.npz"
        np.savez(path, **arrays)
    elif fmt == "h5":
        path = tmp_path / "a.h5"
        write_h5(path, arrays)
    elif fmt == "parquet":
        path = tmp_path / "a.parquet"
        write_parquet_nested(path, arrays)
    elif fmt == "parquet-flat":
        path = tmp_path / "a.parquet"
        write_parquet_flat(path, arrays)
    else:
        path = tmp_path / "a.npy"
        np.save(path, arrays["activations"])
        np.save(tmp_path / "a.positions.npy", arrays["positions"])
    d = read_activations(path)
    np.testing.assert_array_equal(d["activations"], arrays["activations"].reshape(-1, 6))
    np.testing.assert_array_equal(d["positions"], arrays["positions"].reshape(-1, 2))
    if fmt != "npy":
        np.testing.assert_array_equal(d["headings"], arrays["headings"].ravel())
    if fmt in ("npz", "h5", "parquet"):
        assert d["extent"] == ((-3.2, 3.2), (-3.2, 3.2)) and d["config"] == {"seed": 7}


def test_missing_key_and_shape_mismatch_are_named(tmp_path, arrays):
    np.savez(tmp_path / "a.npz", activations=arrays["activations"])
    with pytest.raises(gs.GridstatsInputError, match="expected key 'positions'"):
        read_activations(tmp_path / "a.npz")
    np.savez(tmp_path / "b.npz", activations=arrays["activations"], positions=arrays["positions"][:, :10])
    with pytest.raises(gs.GridstatsInputError, match=r"'positions' of shape \(20, 2000, 2\)"):
        read_activations(tmp_path / "b.npz")
    np.savez(tmp_path / "c.npz", activations=arrays["activations"], positions=arrays["positions"],
             headings=arrays["headings"][:, :5])  # fmt: skip
    with pytest.raises(gs.GridstatsInputError, match="'headings' of shape"):
        read_activations(tmp_path / "c.npz")


def test_cli_score_writes_parquet_and_csv(tmp_path, arrays):
    np.savez(tmp_path / "a.npz", **arrays)
    r = CliRunner().invoke(app, ["score", str(tmp_path / "a.npz"), "--out", str(tmp_path / "s.parquet")])
    assert r.exit_code == 0, r.output
    t = pq.read_table(tmp_path / "s.parquet")
    assert t["class"].to_pylist() == ["grid"] * 4 + ["none"] * 2
    assert json.loads(t.schema.metadata[b"gridstats"])["source"]["config"] == {"seed": 7}
    r = CliRunner().invoke(app, ["score", str(tmp_path / "a.npz"), "--out", str(tmp_path / "s.csv"),
                                 "--extent", "-3.2,3.2,-3.2,3.2", "--bins", "24"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert (tmp_path / "s.csv").read_text().startswith('"unit","score_60"')
    assert not list(tmp_path.glob(".*tmp*"))  # the temporary names were renamed away


@pytest.mark.parametrize(
    "args, message",
    [
        (["score", "{d}/missing.npz", "--out", "{d}/s.parquet"], "no file at"),
        (["score", "{d}/a.npz", "--out", "{d}/s.txt"], "expected --out ending in .parquet or .csv"),
        (["score", "{d}/a.npz", "--out", "{d}/s.parquet", "--extent", "1,2,3"], "XMIN,XMAX,YMIN,YMAX"),
        (["score", "{d}/bad.npz", "--out", "{d}/s.parquet"], "expected key 'positions'"),
        (["score", "{d}/a.npz", "--out", "{d}/nodir/s.parquet"], "existing directory"),
    ],
)
def test_cli_bad_input_gives_one_line_and_nonzero_exit(tmp_path, arrays, args, message):
    np.savez(tmp_path / "a.npz", **arrays)
    np.savez(tmp_path / "bad.npz", activations=arrays["activations"])
    r = CliRunner().invoke(app, [a.format(d=tmp_path) for a in args])
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("gridstats: error:") and message in lines[0]
    assert "Traceback" not in r.output


def test_cli_plot_and_report_write_figures(tmp_path, arrays):
    np.savez(tmp_path / "a.npz", **arrays)
    r = CliRunner().invoke(app, ["report", str(tmp_path / "a.npz"), "--out", str(tmp_path / "rep"), "--top", "4"])
    assert r.exit_code == 0, r.output
    rep = tmp_path / "rep"
    for name in ("grid_ratemaps", "grid_sacs", "border_ratemaps", "hd_polar", "spacing_histogram", "hex_share_histogram"):
        assert (rep / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert (rep / f"{name}.pdf").read_bytes()[:4] == b"%PDF"
    page = (rep / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 6 and "grid: 4" in page  # hex_share_histogram is the 6th
    r = CliRunner().invoke(app, ["plot", str(tmp_path / "a.npz"), "--out", str(tmp_path / "figs"), "--top", "2"])
    assert r.exit_code == 0 and (tmp_path / "figs" / "grid_sacs.pdf").exists()


def test_help_explains_commands():
    r = CliRunner().invoke(app, ["--help"])
    assert r.exit_code == 0 and all(c in r.output for c in ("score", "plot", "report"))
    r = CliRunner().invoke(app, ["score", "--help"])
    assert "--null" in r.output and "--extent" in r.output


@pytest.mark.parametrize("args", [["score", "x.npz", "--out", "s.parquet", "--bins", "1"], ["score"], ["nosuch"]])
def test_usage_errors_are_one_line_too(tmp_path, args):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "gridstats.cli", *args], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stdout == "" and len(r.stderr.strip().splitlines()) == 1
    assert r.stderr.startswith("gridstats: error:")


def test_cli_null_file_and_shuffles_are_used_and_recorded(tmp_path, arrays, rng):
    np.savez(tmp_path / "a.npz", **arrays)
    null = dict(arrays, activations=rng.standard_normal(arrays["activations"].shape).astype(np.float32))
    np.savez(tmp_path / "null.npz", **null)
    out = tmp_path / "s.parquet"
    r = CliRunner().invoke(app, ["score", str(tmp_path / "a.npz"), "--out", str(out), "--null",
                                 str(tmp_path / "null.npz"), "--shuffles", "3", "--seed", "11"])  # fmt: skip
    assert r.exit_code == 0, r.output
    t = pq.read_table(out)
    meta = json.loads(t.schema.metadata[b"gridstats"])
    assert meta["shuffle"]["seed"] == 11 and len(meta["shuffle"]["shifts"]) == 3
    null_bar = meta["null"]["score_60"]["95"]
    bars = np.asarray(t["grid_threshold"])
    # every bar is at least the fixed one, the null file's 95th percentile and the unit's own shuffles
    assert (bars >= max(0.37, null_bar) - 1e-12).all()
    np.testing.assert_allclose(bars, np.maximum(max(0.37, null_bar), np.asarray(t["score_60_p95"])))
    assert t["class"].to_pylist()[:4] == ["grid"] * 4


def _bad_files(d, a):
    """Files that must be refused as bad input (exit 2), each with the words its error must contain."""
    np.savez(d / "ok.npz", activations=a["activations"], positions=a["positions"])
    (d / "garbage.npz").write_bytes(b"hello world")
    (d / "truncated.npz").write_bytes((d / "ok.npz").read_bytes()[:5000])
    (d / "garbage.h5").write_bytes(b"hello world")
    (d / "garbage.parquet").write_bytes(b"hello world")
    with h5py.File(d / "group.h5", "w") as f:
        f.create_group("activations")
        f["positions"] = a["positions"]
    np.savez(d / "no_units.npz", activations=np.zeros((100, 0)), positions=np.zeros((100, 2)))
    np.savez(d / "no_samples.npz", activations=np.zeros((0, 3)), positions=np.zeros((0, 2)))
    return {
        "garbage.npz": "could not read it as .npz",
        "truncated.npz": "could not read it as .npz",
        "garbage.h5": "could not read it as .h5",
        "garbage.parquet": "could not read it as .parquet",
        "group.h5": "expected 'activations' to be a dataset, got a Group",
        "no_units.npz": "'activations' with at least one sample and one unit, got shape (100, 0)",
        "no_samples.npz": "'activations' with at least one sample and one unit, got shape (0, 3)",
    }


def test_damaged_or_empty_files_are_bad_input_not_internal_errors(tmp_path, arrays):
    expected = _bad_files(tmp_path, arrays)
    for name, message in expected.items():
        r = CliRunner().invoke(app, ["score", str(tmp_path / name), "--out", str(tmp_path / "s.parquet")])
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        assert r.exit_code == 2, (name, r.output)
        assert len(lines) == 1 and lines[0].startswith("gridstats: error:"), (name, r.output)
        assert message in lines[0] and "internal" not in lines[0], (name, lines[0])


def test_bad_extent_option_is_not_blamed_on_the_file(tmp_path, arrays):
    np.savez(tmp_path / "a.npz", **arrays)
    r = CliRunner().invoke(app, ["score", str(tmp_path / "a.npz"), "--out", str(tmp_path / "s.parquet"),
                                 "--extent", "1,0,0,1"])  # fmt: skip
    assert r.exit_code == 2
    assert r.output.startswith("gridstats: error: expected") and "a.npz" not in r.output


def test_cli_shuffles_use_the_smoothing_and_nan_mode_of_the_scores(tmp_path, arrays):
    np.savez(tmp_path / "a.npz", **arrays)
    out = tmp_path / "s.parquet"
    r = CliRunner().invoke(app, ["score", str(tmp_path / "a.npz"), "--out", str(out), "--sigma", "2",
                                 "--nan-mode", "zero", "--shuffles", "2", "--bins", "16"])  # fmt: skip
    assert r.exit_code == 0, r.output
    settings = json.loads(pq.read_table(out).schema.metadata[b"gridstats"])["shuffle"]["settings"]
    assert settings["sigma"] == 2.0 and settings["nan_mode"] == "zero" and settings["bins"] == [16, 16]


def test_plot_with_nothing_to_plot_says_so(tmp_path, arrays):
    n = arrays["activations"].shape
    np.savez(tmp_path / "nan.npz", activations=np.full(n, np.nan), positions=arrays["positions"])
    r = CliRunner().invoke(app, ["plot", str(tmp_path / "nan.npz"), "--out", str(tmp_path / "figs")])
    errors = [ln for ln in r.output.splitlines() if ln.startswith("gridstats: error:")]
    assert r.exit_code == 2 and len(errors) == 1 and "nothing to plot" in errors[0]
    assert not list((tmp_path / "figs").glob("*.png"))


def test_shuffles_of_a_single_sample_are_refused_clearly():
    with pytest.raises(gs.GridstatsInputError, match="at least 2 samples to shuffle, got 1"):
        gs.shuffle_thresholds(np.zeros((1, 2)), None, np.ones((1, 3)), n_shuffles=2, bins=4)


def test_sac_figure_follows_nan_mode(tmp_path, arrays, monkeypatch):
    import gridstats.report as report

    seen = []
    real = report.autocorrelograms
    monkeypatch.setattr(report, "autocorrelograms", lambda m, **kw: seen.append(kw) or real(m, **kw))
    np.savez(tmp_path / "a.npz", **arrays)
    r = CliRunner().invoke(app, ["plot", str(tmp_path / "a.npz"), "--out", str(tmp_path / "f"), "--top", "2",
                                 "--nan-mode", "zero"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert seen == [{"nan_mode": "zero"}]


def test_cli_several_null_files_raise_every_bar_to_the_strictest(tmp_path, arrays, rng):
    """--null twice: each unit's bar is the larger of the two nulls' 95th percentiles, per score."""
    import json

    import pyarrow.parquet as pq

    np.savez(tmp_path / "a.npz", **arrays)
    weak = dict(arrays, activations=rng.standard_normal(arrays["activations"].shape).astype(np.float32))
    # a strong null: the units themselves, so its 95th percentile is near the top of their own scores
    np.savez(tmp_path / "weak.npz", **weak)
    np.savez(tmp_path / "strong.npz", **arrays)
    bars = {}
    # both orders: the strictest bar must win, not the last file given
    for name, nulls in {"weak": ["weak"], "strong": ["strong"], "both": ["weak", "strong"],
                        "both_reversed": ["strong", "weak"]}.items():
        out = tmp_path / f"{name}.parquet"
        args = ["score", str(tmp_path / "a.npz"), "--out", str(out)]
        for n in nulls:
            args += ["--null", str(tmp_path / f"{n}.npz")]
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 0, r.output
        meta = json.loads(pq.read_table(out).schema.metadata[b"gridstats"])
        bars[name] = {k: v["95"] for k, v in meta["null"].items()}
        if name == "both":
            assert meta["source"]["null_files"] == [str(tmp_path / "weak.npz"), str(tmp_path / "strong.npz")]
    for k in bars["both"]:
        want = np.nanmax([bars["weak"][k], bars["strong"][k]])
        assert bars["both"][k] == pytest.approx(want) and bars["both_reversed"][k] == pytest.approx(want), k
    assert any(bars["strong"][k] > bars["weak"][k] for k in bars["both"])  # the two nulls really differ


def test_merge_null_thresholds_keeps_the_larger_bar_and_ignores_nan():
    from gridstats import merge_null_thresholds

    a = {"score_60": {95: 0.5, 99: 0.9}, "mvl": {95: float("nan")}}
    b = {"score_60": {95: 0.7, 99: 0.6}, "mvl": {95: 0.2}, "border": {95: 0.1}}
    m = merge_null_thresholds(a, b)
    assert m == {"score_60": {95: 0.7, 99: 0.9}, "mvl": {95: 0.2}, "border": {95: 0.1}}
    assert a["score_60"][95] == 0.5  # inputs untouched
