import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from trajgen.config import EnvConfig, GenerationConfig


def _register_import_helpers() -> None:
    """Make ``import _import_helpers`` work in the import tests (tests/trajgen is not a package, and the suite runs
    with --import-mode=importlib, so the folder is not on sys.path)."""
    spec = importlib.util.spec_from_file_location("_import_helpers", Path(__file__).with_name("_import_helpers.py"))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["_import_helpers"] = module
    spec.loader.exec_module(module)


_register_import_helpers()


@pytest.fixture
def kin_cfg() -> EnvConfig:
    return EnvConfig(backend="kinematic")


@pytest.fixture
def small_gen():
    """A small generation config factory: 5 shards (3 train / 2 eval at the default fraction)."""

    def make(**kw):
        env = kw.pop("env", EnvConfig(backend="kinematic", n_steps=20))
        return GenerationConfig(env=env, n_shards=kw.pop("n_shards", 5), per_shard=kw.pop("per_shard", 8), **kw)

    return make


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
