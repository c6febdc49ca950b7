"""Exceptions raised by trajgen. The CLI turns each into one line on stderr and the exit status of its class.

Exit status of the ``trajgen`` commands: 0 ok; 1 a runtime failure (:class:`RuntimeFailure`: the folder is locked
by another writer, the disk is full, a worker process died, an I/O error); 2 invalid input
(:class:`InputError`: a bad option value or config, a folder that holds something else, a malformed or
corrupted manifest, receipt or config file); 130 / 143 interrupted by SIGINT / SIGTERM (:class:`Interrupted`).
"""

from __future__ import annotations


class TrajgenError(Exception):
    """Base class of every error trajgen raises on purpose.

    Subclasses are built from one message string only, so that they survive pickling from a worker process.
    """

    exit_code = 1


class InputError(TrajgenError):
    """What the user gave (an option, a config, a folder, a file in it) is invalid; fixing it is up to them."""

    exit_code = 2


class ConfigError(InputError, ValueError):
    """A configuration value or key is invalid."""


class DatasetError(InputError):
    """A dataset folder or shard is missing, corrupted, malformed or belongs to another dataset."""


class SourceError(InputError):
    """A log given to ``trajgen import`` is unreadable, malformed (stamps going backwards, a missing topic or
    column, an unsupported message type) or too short for one window."""


class RuntimeFailure(TrajgenError):
    """The input was fine but the run could not complete; rerunning the same command resumes it."""

    exit_code = 1


class LockHeldError(RuntimeFailure):
    """Another trajgen process is writing to the same dataset folder."""


class NoSpaceError(RuntimeFailure):
    """The file system of the dataset folder is full (or over quota)."""


class WorkerError(RuntimeFailure):
    """A worker process died (killed, out of memory, crashed) while making a shard."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived; raised in the main thread so that every ``finally`` cleans up.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` on the way swallows it.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum
