"""Supervised grid-cell model: an LSTM path integrator trained on trajectory datasets with Lightning under Hydra.

Public names are re-exported here; the command-line tools are ``slgcm-train`` (Hydra), ``slgcm-export`` and
``slgcm-eval``. Datasets are read through ``datasets/FORMAT.md`` only.
"""

from slgcm.errors import CheckpointError, ConfigError, DatasetError, SlgcmError

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "SlgcmError",
    "DatasetError",
    "ConfigError",
    "CheckpointError",
]
