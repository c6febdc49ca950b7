"""ScoreSettings: one frozen object for the options that score, its shuffles, rate maps and figures share."""

import dataclasses
import json

import numpy as np
import pytest

import gridstats as gs
from gridstats import GridstatsInputError, ScoreSettings

EXT = ((-1.0, 1.0), (-1.0, 1.0))


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(3)
    pos = rng.uniform(-1, 1, (4000, 2))
    hd = rng.uniform(0, 2 * np.pi, 4000)
    act = np.stack([np.cos(6 * pos[:, 0]) + np.cos(6 * pos[:, 1]), rng.uniform(0, 1, 4000),
                    np.exp(2 * np.cos(hd))], axis=1)  # fmt: skip
    return pos, hd, act


def assert_same_table(a, b):
    assert a.column_names == b.column_names and a.schema.metadata == b.schema.metadata
    for name in a.column_names:
        np.testing.assert_array_equal(np.asarray(a[name]), np.asarray(b[name]))  # NaN where NaN


def test_values_are_checked_and_normalised_and_the_object_is_frozen():
    s = ScoreSettings(bins=16, extent=[[-1, 1], [0, 2]], sigma=1, min_occupancy=2.0, hd_bins=np.int64(24))
    assert s.bins == (16, 16) and s.extent == ((-1.0, 1.0), (0.0, 2.0))
    assert type(s.sigma) is float and type(s.min_occupancy) is int and type(s.hd_bins) is int
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.sigma = 2.0  # type: ignore[misc]  # the assignment the test expects to fail
    assert dataclasses.replace(s, sigma=2.0).sigma == 2.0 and s.sigma == 1.0
    assert ScoreSettings() == ScoreSettings(bins=(32, 32), sigma=0) and hash(ScoreSettings()) == hash(ScoreSettings())
    for kw, message in [({"bins": 1}, "bins"), ({"extent": ((1, 0), (0, 1))}, "extent"), ({"sigma": -1}, "sigma"),
                        ({"min_occupancy": 0}, "min_occupancy"), ({"nan_mode": "nan"}, "nan_mode")]:  # fmt: skip
        with pytest.raises(GridstatsInputError, match=message):
            ScoreSettings(**kw)


def test_unknown_keys_are_an_error():
    with pytest.raises(TypeError, match="sigmaa"):
        ScoreSettings(sigmaa=1.0)  # type: ignore[call-arg]  # the misspelling the test expects to be refused
    with pytest.raises(GridstatsInputError, match=r"unknown keys \['n_units', 'sigmaa'\]"):
        ScoreSettings.from_dict({"sigmaa": 1.0, "n_units": 3})
    s = ScoreSettings(bins=(8, 10), extent=EXT, sigma=0.5, nan_mode="zero", min_max=True)
    assert ScoreSettings.from_dict(s.to_dict()) == s
    assert ScoreSettings.from_dict(json.loads(json.dumps(s.to_dict()))) == s


def test_the_metadata_config_is_the_settings_as_a_dict(data):
    pos, hd, act = data
    s = ScoreSettings(bins=12, extent=EXT, sigma=1.0, hd_bins=18, nan_mode="zero")
    meta = json.loads(gs.score(pos, hd, act, settings=s).schema.metadata[b"gridstats"])
    assert meta["config"] == {**s.to_dict(), "n_samples": 4000, "n_units": 3}
    # geometry is left out when there is none, so that such settings are recorded as before it existed
    plain = {k: v for k, v in dataclasses.asdict(s).items() if not (k == "geometry" and v is None)}
    assert s.to_dict() == json.loads(json.dumps(plain)) and "geometry" not in s.to_dict()


def test_settings_give_what_the_keywords_give(data):
    pos, hd, act = data
    kw = dict(bins=(10, 12), extent=EXT, sigma=1.5, min_occupancy=2, hd_bins=24, nan_mode="zero", min_max=True)
    s = ScoreSettings(**kw)
    with pytest.warns(gs.GridstatsWarning):
        a, b = gs.score(pos, hd, act, **kw), gs.score(pos, hd, act, settings=s)
    assert_same_table(a, b)
    kw["bins"] = 10
    s = ScoreSettings(**kw)
    sa = gs.shuffle_thresholds(pos, hd, act, n_shuffles=3, **kw)
    sb = gs.shuffle_thresholds(pos, hd, act, n_shuffles=3, settings=s)
    assert sa["settings"] == sb["settings"] == s.to_dict()
    for k in sa["per_unit"]:
        for p in sa["per_unit"][k]:
            np.testing.assert_array_equal(sa["per_unit"][k][p], sb["per_unit"][k][p])
    assert_same_table(gs.score(pos, hd, act, settings=s, shuffle=sa), gs.score(pos, hd, act, shuffle=sb, **kw))
    m = dict(bins=10, extent=EXT, sigma=1.5, min_occupancy=2)
    np.testing.assert_array_equal(gs.ratemaps(pos, act, **m), gs.ratemaps(pos, act, settings=s))


def test_settings_and_a_different_keyword_together_are_refused(data):
    pos, hd, act = data
    s = ScoreSettings(bins=10, extent=EXT)
    with pytest.raises(GridstatsInputError, match=r"either settings= or the keywords \['sigma'\]"):
        gs.score(pos, hd, act, settings=s, sigma=1.0)
    with pytest.raises(GridstatsInputError, match=r"keywords \['bins'\]"):
        gs.ratemaps(pos, act, settings=s, bins=12)
    with pytest.raises(GridstatsInputError, match="gridstats.ScoreSettings"):
        gs.score(pos, hd, act, settings={"bins": 10})  # type: ignore[arg-type]  # the wrong type the test expects to be refused


def test_differences_name_each_setting_that_differs():
    s = ScoreSettings(bins=8, extent=EXT, sigma=1.0)
    assert s.differences(s.to_dict()) == []
    close = dict(s.to_dict(), extent=[[-1.0, 1.0 + 1e-14], [-1.0, 1.0]])
    assert s.differences(close) == []
    other = dict(s.to_dict(), sigma=0.0, nan_mode="zero")
    assert s.differences(other) == ["sigma 0.0 (shuffles) vs 1.0", "nan_mode 'zero' (shuffles) vs 'exclude'"]
    assert ScoreSettings().resolve([[0, 0], [2, 1]]).extent == ((0.0, 2.0), (0.0, 1.0))
