"""Sharded, checksummed trajectory datasets (the format is specified in datasets/FORMAT.md)."""

from trajgen.dataset.generate import generate
from trajgen.dataset.manifest import finalize, load_manifest, validate
from trajgen.dataset.plan import plan_shards
from trajgen.dataset.schema import SCHEMA_VERSION, field_specs
from trajgen.dataset.shards import read_shard, write_shard

__all__ = [
    "SCHEMA_VERSION",
    "field_specs",
    "finalize",
    "generate",
    "load_manifest",
    "plan_shards",
    "read_shard",
    "validate",
    "write_shard",
]
