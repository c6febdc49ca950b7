"""Synthetic cells with known ground truth, shared by the gridstats tests."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

L = 3.2  # half side of the model's arena, metres
EXTENT = ((-L, L), (-L, L))


def bin_centres(n, extent=EXTENT):
    (x0, x1), (y0, y1) = extent
    x = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
    y = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
    return np.meshgrid(x, y, indexing="xy")  # X[iy, ix], Y[iy, ix]


def hex_grid(x, y, spacing, orientation_deg=0.0, phase=(0.0, 0.0)):
    """Sum of three cosines: peaks on a hexagonal lattice of the given spacing, one lattice vector at orientation."""
    k = 4 * np.pi / (np.sqrt(3) * spacing)
    out = 0.0
    for j in range(3):
        a = np.radians(orientation_deg + 30 + 60 * j)
        out = out + np.cos(k * (np.cos(a) * (x - phase[0]) + np.sin(a) * (y - phase[1])))
    return out


def square_grid(x, y, spacing, orientation_deg=0.0):
    a = np.radians(orientation_deg)
    u = np.cos(a) * x + np.sin(a) * y
    v = -np.sin(a) * x + np.cos(a) * y
    return np.cos(2 * np.pi * u / spacing) + np.cos(2 * np.pi * v / spacing)


def random_walk(T, rng, *, speed=1.0, dt=0.02, L=L):
    """Smooth random walk reflected at the walls of [-L, L]^2: positions (T, 2) m and headings (T,) rad."""
    turn = rng.normal(0.0, 0.3, T)
    theta = np.cumsum(turn) + rng.uniform(0, 2 * np.pi)
    step = speed * dt * np.stack([np.cos(theta), np.sin(theta)], axis=1) * rng.rayleigh(1.0, (T, 1))
    p = np.cumsum(step, axis=0) + rng.uniform(-L, L, 2)
    # Fold into the box (reflection), which keeps the walk continuous.
    p = np.abs(np.mod(p + L, 4 * L) - 2 * L) - L
    return p, np.mod(theta, 2 * np.pi)


def smooth_field(rng, n_units, *, n=128, sigma=8.0):
    """Random smooth maps on an n x n lattice over the arena (unit variance)."""
    f = ndimage.gaussian_filter(rng.standard_normal((n_units, n, n)), (0, sigma, sigma), mode="wrap")
    return f / f.std(axis=(1, 2), keepdims=True)


def sample(field, positions, L=L):
    """Value of lattice maps (U, n, n) over [-L, L]^2 at positions (T, 2): (T, U)."""
    n = field.shape[-1]
    ix = np.clip(((positions[:, 0] + L) / (2 * L) * n).astype(int), 0, n - 1)
    iy = np.clip(((positions[:, 1] + L) / (2 * L) * n).astype(int), 0, n - 1)
    return field[:, iy, ix].T


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def synth():
    """The generators above, for test modules (``--import-mode=importlib`` cannot import conftest)."""
    import types

    return types.SimpleNamespace(
        L=L, EXTENT=EXTENT, bin_centres=bin_centres, hex_grid=hex_grid, square_grid=square_grid,
        random_walk=random_walk, smooth_field=smooth_field, sample=sample,
    )  # fmt: skip
