"""Training with Lightning under Hydra: the ``slgcm-train`` application (:func:`train`), the thin LightningModule
around the network, how a run is built from its config and rebuilt from a checkpoint, and the callbacks, logger and
checkpoint I/O that make runs resumable and their files whole."""

from typing import TYPE_CHECKING

from slgcm._lazy import attach

if TYPE_CHECKING:
    from slgcm.training.build import Loaded, build_module, build_parts, load_checkpoint
    from slgcm.training.module import GridCellModule
    from slgcm.training.train import config_dir, train

# loaded on first use: the export and eval tools never import Lightning (slgcm._lazy)
__getattr__, __dir__ = attach(__name__, {
    "Loaded": "slgcm.training.build",
    "build_module": "slgcm.training.build",
    "build_parts": "slgcm.training.build",
    "load_checkpoint": "slgcm.training.build",
    "GridCellModule": "slgcm.training.module",
    "config_dir": "slgcm.training.train",
    "train": "slgcm.training.train",
})

__all__ = ["GridCellModule", "Loaded", "build_module", "build_parts", "load_checkpoint", "config_dir", "train"]
