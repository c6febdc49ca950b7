"""Ground-truth cell ensembles: the place-cell and head-direction codes used as targets and initial inputs.

The preferred positions and directions are ``torch`` buffers, so they travel inside every checkpoint; they are
drawn once from a recorded seed (``numpy.random.SeedSequence(seed, spawn_key=(k,))``, k = 0 for place cells and
k = 1 for head-direction cells, so the two draws are independent even with the same seed).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from slgcm.errors import ConfigError
from slgcm.model.geometry import Geometry, GeometryError, geometry_from_json, parse_geometry
from slgcm.model.softmax import softmax

__all__ = ["PlaceCells", "HeadDirectionCells", "TARGET_TYPES"]

TARGET_TYPES = ("softmax", "dos", "onehot")


def _rng(seed: int, key: int) -> np.random.Generator:
    if seed is None:
        raise ConfigError("expected an integer cells seed, got None; set seed=... (0 is fine)")
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(key,)))


class PlaceCells(nn.Module):
    """Place-cell ensemble with centres uniform over the arena (its free area, when it has a geometry).

    Parameters
    ----------
    n_cells : int
        Number of place cells N.
    sigma_m : float
        Field width σ (m): the standard deviation of the isotropic Gaussian.
    extent : array-like of shape (2, 2)
        Arena bounds ``[[xmin, xmax], [ymin, ymax]]`` (m); normally taken from the dataset manifest.
    seed : int
        Seed of the centres.
    targets : {"softmax", "dos", "onehot"}
        ``softmax``: the Gaussian-mixture posterior of Banino et al. 2018, Eq. 1,
        ``softmax_i(-||x - c_i||² / 2σ²)``. ``dos``: difference of softmaxes (Sorscher et al. 2023; the surround
        has variance ``surround_scale · σ²``), shifted to be non-negative and renormalised as in
        ``ganguli-lab/grid-pattern-formation`` ``place_cells.py``. ``onehot``: the nearest centre (DeepMind's
        ``voronoi`` targets).
    surround_scale : float
        Ratio of surround to centre variance for ``dos``.
    sigma_ref_side_m : float or None
        When set, σ is given for an arena of this side and is scaled by ``side / sigma_ref_side_m`` (e.g. the
        DeepMind σ = 0.01 m for a 2.2 m box).
    geometry : str, dict or None
        The dataset manifest's ``geometry`` block (its JSON string, as it travels through the config and the
        checkpoint): the centres are then uniform over the free area, inside the boundary and outside every hole,
        drawn by rejection from ``extent`` (:meth:`slgcm.model.geometry.Geometry.sample`). None: uniform over the
        ``extent`` rectangle, the draw of every run before geometries (bit for bit).

    Notes
    -----
    The LSTM's initial state is computed from the same code at the starting position.
    """

    centres: torch.Tensor  # (N, 2) float32, metres (a buffer)
    extent: torch.Tensor  # (2, 2) float32, metres: [[xmin, xmax], [ymin, ymax]] (a buffer)

    def __init__(self, n_cells: int, sigma_m: float, extent, seed: int, targets: str = "softmax",
                 surround_scale: float = 2.0, sigma_ref_side_m: float | None = None,
                 geometry: str | dict | Geometry | None = None):
        super().__init__()
        rng = _rng(seed, 0)
        if targets not in TARGET_TYPES:
            raise ConfigError(f"expected cells.place.targets in {TARGET_TYPES}, got {targets!r}")
        if n_cells < 1 or sigma_m <= 0:
            raise ConfigError(f"expected n_cells >= 1 and sigma_m > 0, got {n_cells} and {sigma_m}")
        extent = np.asarray(extent, dtype=np.float64).reshape(2, 2)
        side = float(max(extent[:, 1] - extent[:, 0]))
        self.sigma_m = float(sigma_m) * (side / sigma_ref_side_m if sigma_ref_side_m else 1.0)
        self.n_cells, self.targets, self.surround_scale, self.seed = n_cells, targets, surround_scale, int(seed)
        self.geometry: Geometry | None = None
        if geometry is None:
            # the draw checkpoints and golden losses depend on: keep it exactly as it is
            u = rng.uniform(size=(n_cells, 2))
            centres = extent[:, 0] + u * (extent[:, 1] - extent[:, 0])
        else:
            try:
                if isinstance(geometry, str):
                    geometry = geometry_from_json(geometry, extent)
                self.geometry = geometry if isinstance(geometry, Geometry) else parse_geometry(geometry, extent)
                # proposals over the same box and from the same stream as above: a square arena's geometry gives
                # the centres it gave without one
                centres = self.geometry.sample(n_cells, rng, box=extent)
            except GeometryError as exc:
                raise ConfigError(f"expected {exc}; the place cells' arena geometry comes from the dataset "
                                  "manifest (or the checkpoint)") from None
        self.register_buffer("centres", torch.as_tensor(centres, dtype=torch.float32))
        self.register_buffer("extent", torch.as_tensor(extent, dtype=torch.float32))
        if targets == "dos":
            self._check_dos(side)

    def _check_dos(self, side: float) -> None:
        # Narrower than the centre spacing, the centre and surround softmaxes are both nearly the nearest cell:
        # their difference carries almost no mass (exactly 0 in float32, so 0/0, at the fast preset's 0.029 m),
        # and renormalising it would train on rounding noise. Required: 1 % of the mass at every probe point.
        g = torch.linspace(0.0, 1.0, 24)
        lo, hi = self.extent[:, 0], self.extent[:, 1]
        probe = torch.stack(torch.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2) * (hi - lo) + lo
        if self.geometry is not None:
            # only where the robot can be: the corners outside a circle are far from every centre, where the
            # difference of softmaxes vanishes although no target is ever computed there
            free = torch.as_tensor(self.geometry.contains(probe.double().numpy()))
            probe = probe[free] if bool(free.any()) else probe
        mass = self._centre_minus_surround(self._log_gauss(probe)).sum(-1).min()
        if not mass >= 0.01:
            wide = 0.5 * side / np.sqrt(self.n_cells)  # half the centre spacing
            raise ConfigError(
                f"expected difference-of-softmaxes targets with a centre-surround profile, got sigma_m = "
                f"{self.sigma_m:.3g} m, too narrow for {self.n_cells} cells in a {side:g} m arena (centre and "
                f"surround are both about the nearest cell, leaving {float(mass):.2g} of the mass to renormalise); "
                f"use a wider field, at least about {wide:.2f} m (cells.place.sigma_m={wide:.2f} "
                f"cells.place.sigma_ref_side_m=null), more cells (cells.place.n_cells), or cells.place.targets=softmax"
            )

    def _log_gauss(self, pos: torch.Tensor) -> torch.Tensor:
        """``−‖x − c_i‖² / 2σ²`` shifted so that each position's maximum is 0, shape (..., N), for positions
        (..., 2) in metres.

        On a CPU the constant ``−‖x‖² / 2σ²`` is dropped before the shift (every use is a softmax or an argmax
        over the cells), which leaves one (…, 3) × (3, N) matrix product ``(x·c_i − ‖c_i‖²/2) / σ²``, coordinates taken from the
        arena's centre. Its rounding, about 1e-7 · (‖x‖·‖c‖ + ‖c‖²/2) / σ² in the exponent, moves the fast
        preset's targets (σ = 0.029 m) by up to 5e-4 in probability (7e-6 for a direct difference). Elsewhere
        (a GPU, where float32 products may run in TF32 with 10-bit mantissas) the difference is taken directly.
        """
        mid = self.extent.mean(-1)
        c = self.centres - mid
        x = pos.reshape(-1, 2) - mid
        inv = 1.0 / self.sigma_m**2
        if pos.device.type != "cpu":
            a = (x[:, None, :] - c).square_().sum(-1).mul_(-0.5 * inv)
        else:
            # [x, 1] @ [c / σ²; −‖c‖² / 2σ²]: a product with K = 3 is about twice as fast as addmm's bias copy
            rhs = torch.cat([c.T * inv, (c * c).sum(-1, keepdim=True).T * (-0.5 * inv)])
            a = torch.mm(torch.cat([x, torch.ones_like(x[:, :1])], 1), rhs)
        return a.sub_(a.amax(-1, keepdim=True)).view(*pos.shape[:-1], self.n_cells)

    def _centre_minus_surround(self, a: torch.Tensor) -> torch.Tensor:
        """Difference of softmaxes of the shifted exponents ``a`` (..., N), raised to be non-negative (not
        renormalised). The surround's exponent is the centre's divided by surround_scale (the dropped constant
        too); each is floored at −60 after the division (see :meth:`code`)."""
        raw = torch.softmax(a.clamp_min(-60.0), -1) - torch.softmax((a / self.surround_scale).clamp_min_(-60.0), -1)
        return raw - raw.min(-1, keepdim=True).values

    @torch.no_grad()
    def code(self, pos: torch.Tensor) -> torch.Tensor:
        """Target distribution over the N cells, shape (..., N) float32, for positions (..., 2) in metres.

        Always computed in float32, also inside ``torch.autocast`` (under bf16 autocast the matrix product
        would otherwise run in bfloat16, whose 3 significant digits move the targets by up to 1.0).
        """
        with torch.autocast(pos.device.type, enabled=False):
            a = self._log_gauss(pos.float())
            if self.targets == "onehot":
                return nn.functional.one_hot(a.argmax(-1), self.n_cells).to(torch.float32)
            # exp() of arguments below about −87 takes a slow path on x86 (10-40 times slower: the target softmax
            # took 3 times as long), and entries near e^−87 times a gradient of 1e-5 are float32 subnormals, slow
            # again downstream (slgcm.training.runtime). Exponents more than 60 below their row's maximum are raised to
            # −60: at most N · e^−60 ≈ N · 9e-27 of the probability mass moves.
            if self.targets == "dos":
                raw = self._centre_minus_surround(a)
                mass = raw.sum(-1, keepdim=True)
                # Far outside the centres (hundreds of σ: a log run with --allow-outside) centre and surround both
                # put all their mass on the nearest cell and the difference vanishes; the code is then the centre's
                # softmax, that nearest cell, instead of 0/0. Elsewhere the quotient, bit for bit.
                return torch.where(mass > 0, raw / mass, torch.softmax(a.clamp_min(-60.0), -1))
            return torch.softmax(a.clamp_min_(-60.0), dim=-1)

    def decode(self, probs: torch.Tensor, k: int = 3) -> torch.Tensor:
        """Position (..., 2) in metres: the mean of the centres of the k most probable cells."""
        idx = probs.topk(k, dim=-1).indices
        return self.centres[idx].mean(-2)


class HeadDirectionCells(nn.Module):
    """Head-direction ensemble with preferred directions uniform on (−π, π).

    Parameters
    ----------
    n_cells : int
        Number of cells M.
    kappa : float
        Von Mises concentration κ (dimensionless).
    seed : int
        Seed of the preferred directions.

    Notes
    -----
    Targets are the von Mises-mixture posterior of Banino et al. 2018, Eq. 2,
    ``softmax_j(κ cos(φ − μ_j))``.
    """

    directions: torch.Tensor  # (N,) float32, radians (a buffer)

    def __init__(self, n_cells: int, kappa: float, seed: int):
        super().__init__()
        rng = _rng(seed, 1)
        if n_cells < 1 or kappa <= 0:
            raise ConfigError(f"expected n_cells >= 1 and kappa > 0, got {n_cells} and {kappa}")
        self.n_cells, self.kappa, self.seed = n_cells, float(kappa), int(seed)
        mu = rng.uniform(-math.pi, math.pi, size=n_cells)
        self.register_buffer("directions", torch.as_tensor(mu, dtype=torch.float32))

    @torch.no_grad()
    def code(self, hd: torch.Tensor) -> torch.Tensor:
        """Target distribution (..., M) for headings (...) in radians."""
        with torch.autocast(hd.device.type, enabled=False):
            return softmax(self.kappa * torch.cos(hd.float().unsqueeze(-1) - self.directions))

    def decode(self, probs: torch.Tensor) -> torch.Tensor:
        """Heading (...) in radians: the probability-weighted circular mean of the preferred directions."""
        s = (probs * torch.sin(self.directions)).sum(-1)
        c = (probs * torch.cos(self.directions)).sum(-1)
        return torch.atan2(s, c)
