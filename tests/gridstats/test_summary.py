"""Headline numbers of a report: counts above the null, spacing, decoding error (gridstats.summary, `report`)."""

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from gridstats.cli import app
from gridstats.summary import format_headline, headline


def hand_table(meta=None):
    # 5 units; bars chosen so that units 0, 2 and 4 reach theirs on gridness (unit 4 exactly at the bar)
    cols = {
        "score_60": [1.2, 0.3, 0.9, np.nan, 0.5],
        "grid_threshold": [0.4, 0.4, 0.6, 0.4, 0.5],
        "spacing": [1.0, 2.0, 3.0, 4.0, 5.0],
        "border": [0.1, 0.7, 0.2, 0.6, 0.0],
        "border_threshold": [0.5] * 5,
        "mvl": [0.1, 0.2, 0.9, 0.5, 0.3],
        "hd_threshold": [0.47] * 5,
        "class": ["grid", "border", "head-direction", "none", "grid"],
    }
    t = pa.table(cols)
    meta = meta or {"source": {"null_file": "untrained.npz"}, "shuffle": {"n_shuffles": 20}}
    return t.replace_schema_metadata({b"gridstats": json.dumps(meta)})


def test_headline_counts_and_medians_by_hand():
    pos = np.zeros((4, 2))
    dec = np.array([[3.0, 4.0], [0.0, 0.0], [0.0, 1.0], [0.0, 2.0]])  # errors 500, 0, 100, 200 cm
    s = headline(hand_table(), side_m=6.0, decoded_positions=dec, positions=pos)
    assert s["n_units"] == 5 and s["top_score_60"] == 1.2
    assert s["n_above_null_grid"] == 3 and s["frac_above_null_grid"] == pytest.approx(0.6)
    assert s["spacing_above_null_m"] == [1.0, 3.0, 5.0] and s["median_spacing_above_null_m"] == 3.0
    assert s["median_spacing_above_null_frac"] == pytest.approx(0.5)
    assert (s["n_grid"], s["n_border"], s["n_hd"]) == (2, 1, 1)
    assert (s["n_above_null_border"], s["n_above_null_hd"]) == (2, 2)  # border 0.7, 0.6; mvl 0.9, 0.5
    assert s["median_decoding_error_cm"] == pytest.approx(150.0) and s["mean_decoding_error_cm"] == pytest.approx(200.0)
    assert s["null_file"] == "untrained.npz" and s["n_shuffles"] == 20
    text = format_headline(s)
    assert "top 60° gridness: 1.20" in text and "3 of 5 (60.0%)" in text and "150.0 cm" in text
    assert "20 shuffles and of null file untrained.npz" in text


def test_headline_without_decoding_or_nulls_says_so():
    s = headline(hand_table(meta={"source": {"null_file": None}, "shuffle": None}), side_m=6.0)
    assert "median_decoding_error_cm" not in s
    assert "no null (fixed bar only)" in format_headline(s) and "decoding" not in format_headline(s)


@pytest.fixture
def acts(synth, rng, tmp_path):
    """4 hexagonal grid units of known spacing plus 2 noise units, with a decoder that is off by 0.3 m."""
    pos, hd = synth.random_walk(40_000, rng)
    spacings = (1.2, 1.6, 2.0, 2.4)
    grids = [np.maximum(synth.hex_grid(pos[:, 0], pos[:, 1], s, 10.0), 0) for s in spacings]
    act = np.stack(grids + [rng.uniform(0, 1, 40_000)] * 2, axis=1).astype(np.float32)
    path = tmp_path / "a.npz"
    np.savez(path, activations=act.reshape(20, 2000, 6), positions=pos.reshape(20, 2000, 2).astype(np.float32),
             headings=hd.reshape(20, 2000).astype(np.float32), extent=np.array([[-3.2, 3.2], [-3.2, 3.2]]),
             decoded_positions=(pos + [0.3, 0.0]).reshape(20, 2000, 2).astype(np.float32))
    return path, spacings


def test_report_prints_and_writes_the_headline(acts, tmp_path):
    path, spacings = acts
    fig = tmp_path / "curves.png"
    fig.write_bytes(_png())
    r = CliRunner().invoke(app, ["report", str(path), "--out", str(tmp_path / "rep"), "--top", "4",
                                 "--shuffles", "3", "--figure", str(fig)])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "rep" / "summary.json").read_text())
    table = pq.read_table(tmp_path / "rep" / "scores.parquet")
    s60, bar = np.asarray(table["score_60"]), np.asarray(table["grid_threshold"])
    assert s["n_above_null_grid"] == int((s60 >= bar).sum()) >= 4  # the four lattices, by an independent count
    np.testing.assert_allclose(sorted(s["spacing_above_null_m"])[:4], spacings, rtol=0.1)
    assert s["median_decoding_error_cm"] == pytest.approx(30.0, abs=1e-3)
    assert s["n_shuffles"] == 3
    assert (tmp_path / "rep" / "headline.txt").read_text().strip() in r.output
    assert r.output.rstrip().endswith(f"report: {tmp_path / 'rep' / 'report.html'}")
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "<h2>Headline</h2>" in page and "<h2>curves</h2>" in page and page.count("data:image/png;base64,") == 7


def _png():
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1))
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


@pytest.mark.parametrize("name", ["missing.png", "curves.txt"])
def test_report_refuses_a_bad_figure_in_one_line(acts, tmp_path, name):
    path, _ = acts
    if name.endswith(".txt"):
        (tmp_path / name).write_text("x")
    r = CliRunner().invoke(app, ["report", str(path), "--out", str(tmp_path / "rep"), "--figure", str(tmp_path / name)])
    assert r.exit_code == 2 and "expected --figure to name an existing .png file" in r.output
    assert not (tmp_path / "rep" / "report.html").exists()


def test_decoded_positions_must_match_positions(acts, tmp_path):
    from gridstats import GridstatsInputError
    from gridstats.io import read_activations

    path, _ = acts
    with np.load(path) as z:
        d = dict(z)
    d["decoded_positions"] = d["decoded_positions"][:, :10]
    np.savez(tmp_path / "b.npz", **d)
    with pytest.raises(GridstatsInputError, match="decoded_positions"):
        read_activations(tmp_path / "b.npz")
