"""Trajectory datasets in, through the file contract of ``datasets/FORMAT.md`` only: the manifest and shards
(:func:`read_manifest`, verified as they load) and the Lightning data module that batches them."""

from typing import TYPE_CHECKING

from slgcm._lazy import attach

if TYPE_CHECKING:
    from slgcm.data.datamodule import TrajectoryDataModule
    from slgcm.data.manifest import Manifest, read_manifest
    from slgcm.data.shards import iter_shard_blocks, read_shard, verify_shard

# loaded on first use: the export and eval tools never import Lightning (slgcm._lazy)
__getattr__, __dir__ = attach(__name__, {
    "TrajectoryDataModule": "slgcm.data.datamodule",
    "Manifest": "slgcm.data.manifest",
    "read_manifest": "slgcm.data.manifest",
    "iter_shard_blocks": "slgcm.data.shards",
    "read_shard": "slgcm.data.shards",
    "verify_shard": "slgcm.data.shards",
})

__all__ = ["TrajectoryDataModule", "Manifest", "read_manifest", "read_shard", "iter_shard_blocks", "verify_shard"]
