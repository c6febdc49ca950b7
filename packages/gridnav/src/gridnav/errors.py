"""gridnav's errors: each one line, ``expected X, got Y; do Z``, with the exit status a command ends with."""

from __future__ import annotations

__all__ = ["GridnavError", "StepFileError", "EnvError"]


class GridnavError(Exception):
    """Bad input to gridnav (exit status 2)."""

    exit_code = 2


class StepFileError(GridnavError):
    """A step-function file that is missing, not TorchScript, or of another format or version."""


class EnvError(GridnavError):
    """An environment id that is not registered, or an environment without the observations gridnav needs."""
