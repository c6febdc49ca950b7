"""ResumableCSVLogger: a resumed run keeps the CSV rows logged before its checkpoint (Lightning's deletes them)."""

import csv

from slgcm.loggers import ResumableCSVLogger

OLD = "epoch,step,train/loss\n0,0,3.0\n0,1,2.5\n0,2,2.0\n0,3,1.5\n"


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _logger(tmp_path, keep):
    (tmp_path / "csv").mkdir(exist_ok=True)
    (tmp_path / "csv" / "metrics.csv").write_text(OLD)
    lg = ResumableCSVLogger(save_dir=str(tmp_path), name="csv", version="")
    lg.keep_steps_before = keep
    return lg


def test_rows_before_the_resumed_step_are_kept_and_later_ones_replaced(tmp_path):
    lg = _logger(tmp_path, keep=2)
    lg.log_metrics({"train/loss": 9.0}, step=2)
    lg.save()
    rows = _read(tmp_path / "csv" / "metrics.csv")
    assert [(r["step"], r["train/loss"]) for r in rows] == [("0", "3.0"), ("1", "2.5"), ("2", "9.0")]


def test_a_new_column_rewrites_the_header_and_keeps_the_old_rows(tmp_path):
    lg = _logger(tmp_path, keep=3)
    lg.log_metrics({"val/loss": 7.0}, step=3)
    lg.save()
    rows = _read(tmp_path / "csv" / "metrics.csv")
    assert list(rows[0]) == ["epoch", "step", "train/loss", "val/loss"]
    assert [(r["step"], r["train/loss"], r["val/loss"]) for r in rows] == [
        ("0", "3.0", ""), ("1", "2.5", ""), ("2", "2.0", ""), ("3", "", "7.0")]


def test_a_run_that_does_not_resume_starts_the_file_afresh(tmp_path):
    lg = _logger(tmp_path, keep=0)
    lg.log_metrics({"train/loss": 4.0}, step=0)
    lg.save()
    rows = _read(tmp_path / "csv" / "metrics.csv")
    assert [(r["step"], r["train/loss"]) for r in rows] == [("0", "4.0")]
    assert not (tmp_path / "csv" / "metrics.csv.tmp").exists()
