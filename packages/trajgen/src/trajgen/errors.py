"""Exceptions raised by trajgen. The CLI turns each into one line on stderr and a non-zero exit."""


class TrajgenError(Exception):
    """Base class of every error trajgen raises on purpose."""


class ConfigError(TrajgenError, ValueError):
    """A configuration value or key is invalid."""


class DatasetError(TrajgenError):
    """A dataset folder or shard is missing, corrupted or belongs to another dataset."""
