"""Training with Lightning under Hydra: the ``slgcm-train`` application (:func:`train`), the thin LightningModule
around the network, how a run is built from its config and rebuilt from a checkpoint, and the callbacks, logger and
checkpoint I/O that make runs resumable and their files whole."""

from slgcm.training.build import Loaded, build_module, build_parts, load_checkpoint
from slgcm.training.module import GridCellModule
from slgcm.training.train import config_dir, train

__all__ = ["GridCellModule", "Loaded", "build_module", "build_parts", "load_checkpoint", "config_dir", "train"]
