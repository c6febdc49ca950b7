"""Typed errors of slgcm.

Every message follows "expected X, got Y" and says what to do, so that the command-line tools can print it as one
line and exit non-zero without a traceback.
"""

from __future__ import annotations

__all__ = ["SlgcmError", "DatasetError", "ConfigError", "CheckpointError", "TrainingError"]


class SlgcmError(Exception):
    """Base class of every error raised on purpose by slgcm."""


class DatasetError(SlgcmError):
    """A dataset directory does not follow ``datasets/FORMAT.md`` (missing files, unknown schema, bad checksum)."""


class ConfigError(SlgcmError):
    """A configuration value is out of range or inconsistent with the data."""


class CheckpointError(SlgcmError):
    """A checkpoint cannot be read or was not written by slgcm."""


class TrainingError(SlgcmError):
    """Training went wrong in a way the configuration can fix (e.g. the loss became NaN or infinite)."""
