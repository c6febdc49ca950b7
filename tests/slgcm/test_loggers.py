"""ResumableCSVLogger: a resumed run keeps the CSV rows logged before its checkpoint (Lightning's deletes them)."""

import csv

from slgcm.training.loggers import ResumableCSVLogger

OLD = "epoch,step,train/loss\n0,0,3.0\n0,1,2.5\n0,2,2.0\n0,3,1.5\n"


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _logger(tmp_path, keep, old=OLD):
    (tmp_path / "csv").mkdir(exist_ok=True)
    (tmp_path / "csv" / "metrics.csv").write_text(old)
    lg = ResumableCSVLogger(save_dir=str(tmp_path), name="csv", version="")
    lg.keep_steps_before = keep
    return lg


def test_rows_before_the_resumed_step_are_kept_and_later_ones_replaced(tmp_path):
    lg = _logger(tmp_path, keep=2)
    lg.log_metrics({"train/loss": 9.0}, step=2)
    lg.save()
    rows = _read(tmp_path / "csv" / "metrics.csv")
    assert [(r["step"], r["train/loss"]) for r in rows] == [("0", "3.0"), ("1", "2.5"), ("2", "9.0")]
    assert not (tmp_path / "csv" / "metrics.csv.tmp").exists()


def test_a_new_column_rewrites_the_header_and_keeps_the_old_rows(tmp_path):
    lg = _logger(tmp_path, keep=3)
    lg.log_metrics({"val/loss": 7.0}, step=3)
    lg.save()
    rows = _read(tmp_path / "csv" / "metrics.csv")
    assert list(rows[0]) == ["epoch", "step", "train/loss", "val/loss"]
    assert [(r["step"], r["train/loss"], r["val/loss"]) for r in rows] == [
        ("0", "3.0", ""), ("1", "2.5", ""), ("2", "2.0", ""), ("3", "", "7.0")]
    assert not (tmp_path / "csv" / "metrics.csv.tmp").exists()


def test_the_evaluation_after_the_earlier_fit_is_kept(tmp_path):
    """validate_after_fit logs at the checkpoint's own step G (rows during fit sit at G - 1): resumed from G, that
    row stays, and a training row at G (logged by a run that went on past the checkpoint) goes."""
    old = "epoch,step,train/loss,val/loss\n0,1,2.5,\n0,1,,4.0\n1,2,,3.9\n1,2,2.1,\n"
    lg = _logger(tmp_path, keep=2, old=old)
    lg.log_metrics({"train/loss": 1.0}, step=2)
    lg.save()
    rows = _read(tmp_path / "csv" / "metrics.csv")
    assert [(r["step"], r["train/loss"], r["val/loss"]) for r in rows] == [
        ("1", "2.5", ""), ("1", "", "4.0"), ("2", "", "3.9"), ("2", "1.0", "")]


def test_an_unsorted_header_is_rewritten_in_the_order_new_rows_are_appended_in(tmp_path):
    lg = _logger(tmp_path, keep=2, old="train/loss,step,epoch\n3.0,0,0\n2.5,1,0\n2.0,2,0\n")
    lg.log_metrics({"train/loss": 9.0, "epoch": 1}, step=2)
    lg.save()
    rows = _read(tmp_path / "csv" / "metrics.csv")
    assert [(r["epoch"], r["step"], r["train/loss"]) for r in rows] == [("0", "0", "3.0"), ("0", "1", "2.5"),
                                                                         ("1", "2", "9.0")]


def test_a_run_that_does_not_resume_starts_the_file_afresh(tmp_path):
    lg = _logger(tmp_path, keep=0)
    lg.log_metrics({"train/loss": 4.0}, step=0)
    lg.save()
    rows = _read(tmp_path / "csv" / "metrics.csv")
    assert [(r["step"], r["train/loss"]) for r in rows] == [("0", "4.0")]
