"""Shared by the script tests: a tiny kinematic dataset made by the trajgen command."""

import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


@pytest.fixture(scope="session")
def tiny_dataset():
    """``make(out, steps=, seed=)``: ``trajgen generate`` of 4 shards x 6 kinematic trajectories into ``out``."""
    return _tiny_dataset


def _tiny_dataset(out: Path, *, steps: int, seed: int) -> Path:
    p = subprocess.run([str(BIN / "trajgen"), "generate", "--out", str(out), "--backend", "kinematic", "--shards", "4",
                        "--per-shard", "6", "--steps", str(steps), "--seed", str(seed), "-q"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return out
