"""A CSV logger whose log survives a resumed run (``ckpt_path=...`` into the same run directory).

Lightning's ``CSVLogger`` deletes an existing ``metrics.csv`` when its writer starts, so a run resumed in its own
directory (what scripts/experiment.sh does, and what copying a run directory to continue it does) lost every row
logged before the checkpoint. :class:`ResumableCSVLogger` keeps the rows of the steps before the step it resumes
from and drops the later ones, which the resumed run logs again; a run that does not resume starts the file afresh,
as Lightning's does.
"""

from __future__ import annotations

import csv

from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter
from lightning.pytorch.loggers.logger import rank_zero_experiment

__all__ = ["ResumableCSVLogger"]


def _step(row: dict[str, str]) -> float:
    try:
        return float(row.get("step") or "nan")
    except ValueError:
        return float("nan")


class _KeepingWriter(ExperimentWriter):
    """Lightning's CSV writer, keeping the rows of steps before ``keep_steps_before`` of an existing file."""

    def __init__(self, log_dir: str, keep_steps_before: int = 0):
        self._keep_steps_before = int(keep_steps_before)
        super().__init__(log_dir)

    def _check_log_dir_exists(self) -> None:
        # Called by the base __init__ in place of Lightning's deletion of metrics.csv.
        path = self.metrics_file_path
        if not self._fs.isfile(path):
            return
        with self._fs.open(path, "r", newline="") as f:
            reader = csv.DictReader(f)
            header = list(reader.fieldnames or [])
            # (a NaN step compares False, so rows without a step go too)
            kept = [r for r in reader if _step(r) < self._keep_steps_before]
        if not kept or "step" not in header:
            self._fs.rm_file(path)
            return
        tmp = path + ".tmp"
        with self._fs.open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=header)
            writer.writeheader()
            writer.writerows(kept)
        self._fs.mv(tmp, path)
        # the file's header (written sorted by Lightning) is the column order that new rows are appended in
        self.metrics_keys = header


class ResumableCSVLogger(CSVLogger):
    """``lightning.pytorch.loggers.CSVLogger`` (same arguments) that keeps a resumed run's earlier rows.

    Attributes
    ----------
    keep_steps_before : int
        Rows of an existing ``metrics.csv`` whose ``step`` is below this are kept; later rows are dropped.
        ``slgcm-train`` sets it to the checkpoint's ``global_step`` when it resumes (0 otherwise: a fresh file).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.keep_steps_before = 0

    @property
    @rank_zero_experiment
    def experiment(self) -> ExperimentWriter:
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = _KeepingWriter(self.log_dir, keep_steps_before=self.keep_steps_before)
        return self._experiment
