"""The one line and exit status that a command-line tool ends with, for any error.

Kept apart from :mod:`slgcm.errors` because naming the disk of a full-disk error needs :mod:`slgcm.atomic`, which
itself raises those errors.
"""

from __future__ import annotations

from pathlib import Path

from slgcm.atomic import FULL, storage_error
from slgcm.errors import SlgcmError, one_line

__all__ = ["error_line"]


def error_line(exc: BaseException, out: str | Path | None = None) -> tuple[str, int]:
    """The one-line message and exit status of an error: ``exc.exit_code`` for slgcm's, 1 for an OSError.

    ``out``, the command's output (a file or the run's folder), names the disk of a full-disk error that does not
    name its file (fsspec's and torch's writes do not).
    """
    if isinstance(exc, SlgcmError):
        return one_line(exc), exc.exit_code
    if isinstance(exc, OSError) and exc.errno in FULL:
        return str(storage_error(exc.filename or out or ".")), 1
    if isinstance(exc, OSError):
        return f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), 1
    return one_line(f"{type(exc).__name__}: {exc}"), 1
