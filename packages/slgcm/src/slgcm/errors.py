"""Typed errors of slgcm.

Every message follows "expected X, got Y" and says what to do, so that the command-line tools can print it as one
line and exit non-zero without a traceback. ``exit_code`` is the status the tools exit with: 2 for invalid input
(a value, a dataset, a checkpoint: the user fixes the input), 1 for failures at run time (a full disk, a diverging
run: the same command can succeed once the cause is gone).
"""

from __future__ import annotations

__all__ = ["SlgcmError", "DatasetError", "ConfigError", "CheckpointError", "TrainingError", "StorageError",
           "DataWarning", "one_line"]


class SlgcmError(Exception):
    """Base class of every error raised on purpose by slgcm."""

    #: status of the command-line tools for this error (2: invalid input)
    exit_code = 2


class DatasetError(SlgcmError):
    """A dataset directory does not follow ``datasets/FORMAT.md`` (missing files, unknown schema, bad checksum)."""


class ConfigError(SlgcmError):
    """A configuration value is out of range or inconsistent with the data."""


class CheckpointError(SlgcmError):
    """A checkpoint cannot be read or was not written by slgcm."""


class TrainingError(SlgcmError):
    """Training went wrong in a way the configuration can fix (e.g. the loss became NaN or infinite)."""

    exit_code = 1


class StorageError(SlgcmError):
    """A file could not be written: the disk is full, or the folder is not writable."""

    exit_code = 1


class DataWarning(UserWarning):
    """Data a network runs on lie outside what it was trained on (positions allowed outside its arena, speeds far
    from its training speeds). The command-line tools print it as one line, ``PROG: warning: ...``, and go on."""


def one_line(message: object) -> str:
    """An error message on one line. An error raised in a DataLoader worker reaches the main process as "Caught
    X in DataLoader worker process N." plus the worker's whole traceback; its last line is the message."""
    text = str(message)
    if "Original Traceback" in text:
        last = [ln for ln in text.splitlines() if ln.strip()][-1]
        text = last.split(": ", 1)[1] if last.split(": ", 1)[0].rsplit(".", 1)[-1].endswith("Error") else last
    return " ".join(text.split())
