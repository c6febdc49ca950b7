"""scripts/gridness_curve.py: which logged validation error a snapshot is shown with."""

import importlib.util
import math
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "gridness_curve.py"
spec = importlib.util.spec_from_file_location("gridness_curve", SCRIPT)
gridness_curve = importlib.util.module_from_spec(spec)
spec.loader.exec_module(gridness_curve)
nearest_error = gridness_curve.nearest_error


def test_a_snapshot_takes_the_validation_logged_one_step_before_it():
    errs = {999: 60.0, 1999: 50.0, 2999: 40.0}
    assert nearest_error(errs, 1000) == 60.0 and nearest_error(errs, 2000) == 50.0
    assert nearest_error({29_999: 38.4}, 30_000) == 38.4  # a single logged value


def test_no_value_is_lent_from_beyond_half_the_validation_interval():
    errs = {20_999: 47.2, 21_999: 45.0, 22_999: 44.0}  # the log of a run continued from step 20,000
    assert math.isnan(nearest_error(errs, 0)) and math.isnan(nearest_error(errs, 10_000))
    assert nearest_error(errs, 21_000) == 47.2
    assert math.isnan(nearest_error({}, 5))
