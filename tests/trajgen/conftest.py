import numpy as np
import pytest

from trajgen.config import EnvConfig, GenerationConfig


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
