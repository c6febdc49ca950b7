"""A CSV logger whose log survives a resumed run (``ckpt_path=...`` into the same run directory).

Lightning's ``CSVLogger`` deletes an existing ``metrics.csv`` when its writer starts, so a run resumed in its own
directory (what scripts/experiment.sh does, and what copying a run directory to continue it does) lost every row
logged before the checkpoint. :class:`ResumableCSVLogger` keeps the rows of the steps before the step it resumes
from (and the evaluation logged after the earlier fit, at that step) and drops the later ones, which the resumed
run logs again; a run that does not resume starts the file afresh, as Lightning's does. Every rewrite of the file
goes through a temporary name.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import cast

from lightning.pytorch.core.saving import save_hparams_to_yaml
from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter
from lightning.pytorch.loggers.logger import rank_zero_experiment

from slgcm.atomic import atomic_path

__all__ = ["ResumableCSVLogger", "read_complete_rows", "logged_row"]


def _step(row: dict[str, str]) -> float:
    try:
        return float(row.get("step") or "nan")
    except ValueError:
        return float("nan")


def read_complete_rows(path: str | Path) -> tuple[list[str], list[dict[str, str]]]:
    """Header and rows of a metrics CSV, without a last line that a kill cut short.

    Lightning appends rows; a process killed in the middle of an append leaves a last line without its newline
    (or with fewer fields than the header), whose numbers may be cut mid-digit. Such a line is dropped.
    """
    with open(path, newline="") as f:
        text = f.read()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text, newline=""))
    header = [k for k in reader.fieldnames or [] if k]
    rows = [r for r in reader if None not in r and None not in r.values()]
    return header, rows


def logged_row(path: str | Path, step: int, prefix: str) -> dict[str, str] | None:
    """The last row of a metrics CSV at ``step`` holding a value whose column starts with ``prefix``, or None."""
    if not os.path.isfile(path):
        return None
    _, rows = read_complete_rows(path)
    hits = [r for r in rows if _step(r) == step and any(v for k, v in r.items() if k.startswith(prefix))]
    return hits[-1] if hits else None


def _keep(row: dict[str, str], before: int) -> bool:
    """Whether a row of the earlier run stays: steps before the resumed one, and at that step the evaluation that
    ran after the earlier fit (``validate_after_fit`` logs at the checkpoint's own step; rows logged during fit sit
    at the step before the weights they saw), which the resumed run does not repeat. Other rows at that step
    (the learning rate, logged as its batch starts) are logged again by the resumed run."""
    step = _step(row)  # (NaN compares False: rows without a step go)
    if step < before:
        return True
    return step == before and any(v for k, v in row.items() if k and k.startswith("val/"))


class _KeepingWriter(ExperimentWriter):
    """Lightning's CSV writer, keeping the rows of steps before ``keep_steps_before`` of an existing file."""

    def __init__(self, log_dir: str, keep_steps_before: int = 0):
        self._keep_steps_before = int(keep_steps_before)
        super().__init__(log_dir)

    def _write_atomically(self, fieldnames: list[str], rows: list[dict[str, str]]) -> None:
        with atomic_path(self.metrics_file_path) as tmp, open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fieldnames, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)

    def _check_log_dir_exists(self) -> None:
        # Called by the base __init__ in place of Lightning's deletion of metrics.csv.
        path = self.metrics_file_path
        if not self._fs.isfile(path):
            return
        header, rows = read_complete_rows(path)
        kept = [r for r in rows if _keep(r, self._keep_steps_before)]
        if not kept or "step" not in header:
            self._fs.rm_file(path)
            return
        # Lightning appends in sorted column order (it sorts metrics_keys on every save), so the kept rows are
        # rewritten under a sorted header whatever order the file had.
        self.metrics_keys = sorted(header)
        self._write_atomically(self.metrics_keys, kept)

    def log_hparams(self, params: dict) -> None:
        self.hparams.update(params)
        with atomic_path(os.path.join(self.log_dir, self.NAME_HPARAMS_FILE)) as tmp:
            save_hparams_to_yaml(tmp, self.hparams)

    def _rewrite_with_new_header(self, fieldnames: list[str]) -> None:
        # Lightning rewrites the file in place when a new column appears; a crash then would lose the kept rows,
        # which the resumed run does not log again.
        _, rows = read_complete_rows(self.metrics_file_path)
        self._write_atomically(fieldnames, rows)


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
    def metrics_path(self) -> Path:
        """``log_dir/metrics.csv``, the file this logger writes (it need not exist yet)."""
        return Path(self.log_dir) / ExperimentWriter.NAME_METRICS_FILE

    @property
    @rank_zero_experiment
    def experiment(self) -> _KeepingWriter:
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = _KeepingWriter(self.log_dir, keep_steps_before=self.keep_steps_before)
        return cast(_KeepingWriter, self._experiment)  # the base class types it as Lightning's own writer
