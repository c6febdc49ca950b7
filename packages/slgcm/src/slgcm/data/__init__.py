"""Trajectory datasets in, through the file contract of ``datasets/FORMAT.md`` only: the manifest and shards
(:func:`read_manifest`, verified as they load) and the Lightning data module that batches them."""

from slgcm.data.datamodule import TrajectoryDataModule
from slgcm.data.manifest import Manifest, read_manifest
from slgcm.data.shards import iter_shard_blocks, read_shard, verify_shard

__all__ = ["TrajectoryDataModule", "Manifest", "read_manifest", "read_shard", "iter_shard_blocks", "verify_shard"]
