"""Fixtures for the gridnav tests: a smoke network trained by slgcm and exported as a step function.

The tests may import slgcm and trajgen (to train, to compare with the offline forward pass); the gridnav package
itself imports neither. The dataset writer and the smoke training are the slgcm tests' own (tests/slgcm/conftest.py),
loaded here by path.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BIN = Path(sys.executable).parent
DT = 0.1  # the fixture dataset's step (s), and the environment's control period in these tests


def _slgcm_fixtures():
    path = Path(__file__).resolve().parents[1] / "slgcm" / "conftest.py"
    spec = importlib.util.spec_from_file_location("gridnav_tests_slgcm_fixtures", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def slgcm_fixtures():
    """tests/slgcm/conftest.py as a module: ``write_dataset``, ``make_trajectories``, ``_train_smoke``."""
    return _slgcm_fixtures()


@pytest.fixture(scope="session")
def dataset(tmp_path_factory, slgcm_fixtures):
    """A dataset of 20-step trajectories on a 2 m square at dt = 0.1 s (slgcm's test writer)."""
    return slgcm_fixtures.write_dataset(tmp_path_factory.mktemp("gridnav-ds") / "ds", dt=DT)


@pytest.fixture(scope="session")
def checkpoint(tmp_path_factory, slgcm_fixtures, dataset):
    """A smoke network trained for 20 steps (seed 7) on :func:`dataset`: its last.ckpt."""
    return slgcm_fixtures._train_smoke(dataset, tmp_path_factory.mktemp("gridnav-run"), seed=7)


#: The fixture network's arena for trajgen's environment: the 2 m square of :func:`dataset`.
ARENA_2M = {"arena": {"side_m": 2.0}, "start_half_width_m": 0.4}


@pytest.fixture(scope="session")
def step_file(tmp_path_factory, checkpoint):
    """The step function of :func:`checkpoint`, written by ``slgcm-export --step-function``."""
    out = tmp_path_factory.mktemp("gridnav-step") / "step.pt"
    p = subprocess.run([str(BIN / "slgcm-export"), str(checkpoint), "--step-function", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == str(out) and out.is_file()
    assert not [f for f in out.parent.iterdir() if f != out]  # no temporary left beside it
    return out


@pytest.fixture(scope="session")
def rollout():
    """40 steps of ``trajgen/HuskySquare-v0``'s kinematic robot at dt = 0.1 s, noise on with every std 0.

    Returns a dict of numpy arrays: ``init_pos`` (2,), ``init_hd`` (), per step ``position`` (T, 2),
    ``heading`` (T,), ``lin_vel``, ``yaw_rate``, ``odom_lin_vel``, ``odom_yaw_rate`` (T,), ``odom_position`` (T, 2).
    """
    from gridnav import make_env

    noise = {"enabled": True, "lin_vel_rel_std": 0.0, "lin_vel_std_mps": 0.0, "ang_vel_rel_std": 0.0,
             "ang_vel_std_radps": 0.0}
    env = make_env(config={"backend": "kinematic", "dt_s": DT, "n_steps": 1000, "noise": noise})
    try:
        obs, _ = env.reset(seed=3, options={"position": [0.3, -0.2], "heading": 0.4})
        rng = np.random.default_rng(5)
        out: dict[str, list] = {k: [] for k in ("position", "heading", "lin_vel", "yaw_rate", "odom_lin_vel",
                                                "odom_yaw_rate", "odom_position")}
        init_pos, init_hd = obs["position"].astype(np.float64), float(obs["heading"][0])
        for _ in range(40):
            obs, *_ = env.step(int(rng.integers(0, 7)))
            for k in out:
                out[k].append(np.asarray(obs[k], dtype=np.float64).reshape(-1))
    finally:
        env.close()
    stacked = {k: np.stack(v) for k, v in out.items()}  # (T, 1) or (T, 2)
    arrays = {k: a[:, 0] if a.shape[1] == 1 else a for k, a in stacked.items()}
    return {"init_pos": init_pos, "init_hd": np.float64(init_hd), **arrays}
