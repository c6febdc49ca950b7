"""Supervised grid-cell model: an LSTM path integrator trained on trajectory datasets with Lightning under Hydra.

The package has four floors, each importing only those below it:

- :mod:`slgcm.model`: the network (:class:`GridCellNet`), the cell ensembles that give its targets
  (:class:`PlaceCells`, :class:`HeadDirectionCells`), losses and optimisers; plain torch.
- :mod:`slgcm.data`: datasets read through ``datasets/FORMAT.md`` (:func:`read_manifest`,
  :class:`TrajectoryDataModule`).
- :mod:`slgcm.training`: the LightningModule (:class:`GridCellModule`), the ``slgcm-train`` Hydra application
  (:func:`train`) and checkpoint loading (:func:`load_checkpoint`).
- :mod:`slgcm.outputs`: activation files for gridstats (:func:`export_activations`), evaluation
  (:func:`evaluate`) and the ``slgcm-export`` / ``slgcm-eval`` tools.

Underneath all four: :mod:`slgcm.errors` (typed errors with exit statuses) and :mod:`slgcm.atomic` (files written
whole or not at all). Datasets are read through ``datasets/FORMAT.md`` only; trajgen is never imported.
"""

from typing import TYPE_CHECKING

from slgcm._lazy import attach
from slgcm.errors import CheckpointError, ConfigError, DatasetError, SlgcmError, StorageError, TrainingError

if TYPE_CHECKING:
    from slgcm.data import Manifest, TrajectoryDataModule, read_manifest
    from slgcm.model import GridCellNet, HeadDirectionCells, PlaceCells
    from slgcm.outputs import EvalResult, evaluate, export_activations
    from slgcm.training import GridCellModule, Loaded, load_checkpoint, train

# loaded on first use: the export and eval tools never import Lightning (slgcm._lazy)
__getattr__, __dir__ = attach(__name__, {
    "Manifest": "slgcm.data.manifest",
    "TrajectoryDataModule": "slgcm.data.datamodule",
    "read_manifest": "slgcm.data.manifest",
    "GridCellNet": "slgcm.model.network",
    "HeadDirectionCells": "slgcm.model.cells",
    "PlaceCells": "slgcm.model.cells",
    "EvalResult": "slgcm.outputs.evaluate",
    "evaluate": "slgcm.outputs.evaluate",
    "export_activations": "slgcm.outputs.export",
    "GridCellModule": "slgcm.training.module",
    "Loaded": "slgcm.training.build",
    "load_checkpoint": "slgcm.training.build",
    "train": "slgcm.training.train",
})

__version__ = "0.1.0"

__all__ = [
    "__version__",
    # the model and its cells
    "GridCellNet",
    "PlaceCells",
    "HeadDirectionCells",
    # data and training
    "read_manifest",
    "Manifest",
    "TrajectoryDataModule",
    "GridCellModule",
    "train",
    # checkpoints and what they give out
    "load_checkpoint",
    "Loaded",
    "export_activations",
    "evaluate",
    "EvalResult",
    # errors
    "SlgcmError",
    "DatasetError",
    "ConfigError",
    "CheckpointError",
    "TrainingError",
    "StorageError",
]
