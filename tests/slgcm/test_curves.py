"""Training curves from a Lightning CSV log (slgcm.outputs.curves)."""

import numpy as np
import pytest

from slgcm.errors import ConfigError
from slgcm.outputs.curves import metrics_beside, plot_training_curves, read_metrics

# Lightning's CSVLogger writes one row per logging call, with blanks for the metrics not logged in it; a resumed
# run appends, so step 20 appears twice (the resumed value must win).
LOG = """epoch,lr-Adam,step,train/loss,val/loss,val/pos_err_cm
,0.001,9,,,
0,,9,7.5,,
0,,19,7.0,,
0,,19,,6.9,120.0
0,,29,6.5,,
0,,19,,6.8,110.0
"""


def test_read_metrics_by_hand(tmp_path):
    (tmp_path / "metrics.csv").write_text(LOG)
    m = read_metrics(tmp_path / "metrics.csv")
    steps, v = m["train/loss"]
    np.testing.assert_array_equal(steps, [9, 19, 29])
    np.testing.assert_array_equal(v, [7.5, 7.0, 6.5])
    np.testing.assert_array_equal(m["val/loss"][0], [19])
    assert m["val/loss"][1].tolist() == [6.8] and m["val/pos_err_cm"][1].tolist() == [110.0]
    assert m["lr-Adam"][1].tolist() == [0.001] and "epoch" not in m


def test_plot_and_errors(tmp_path):
    (tmp_path / "metrics.csv").write_text(LOG)
    out = plot_training_curves(read_metrics(tmp_path / "metrics.csv"), tmp_path / "curves.png")
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert plot_training_curves({"lr-Adam": (np.array([1]), np.array([1e-3]))}, tmp_path / "none.png") is None
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ConfigError, match="'step' column"):
        read_metrics(tmp_path / "bad.csv")
    with pytest.raises(ConfigError, match="readable metrics CSV"):
        read_metrics(tmp_path / "missing.csv")


def test_metrics_beside_finds_the_run_log(tmp_path):
    ckpt = tmp_path / "run" / "checkpoints" / "last.ckpt"
    ckpt.parent.mkdir(parents=True)
    assert metrics_beside(ckpt) is None
    (tmp_path / "run" / "csv").mkdir()
    (tmp_path / "run" / "csv" / "metrics.csv").write_text(LOG)
    assert metrics_beside(ckpt) == (tmp_path / "run" / "csv" / "metrics.csv").resolve()
