"""The ``readout`` estimator: a goal vector read from the grid code now and at the goal, [g_t, g*] -> (2,) m.

Trained on pairs of samples of an activations file (docs/activations.md) of the same network: the linear layer's
activity at one step and at another, and the true displacement between their positions. A small MLP (two hidden
ReLU layers), trained with Adam on mean squared error; its inputs are g standardised per unit.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from gridnav.errors import GridnavError
from gridnav.stepfile import StepMeta

__all__ = ["ReadoutTraining", "Readout", "train_readout", "load_acts"]

READOUT_FORMAT = "gridnav-readout"
READOUT_VERSION = 1


@dataclass(frozen=True)
class ReadoutTraining:
    """How the readout is trained.

    Attributes
    ----------
    steps : int
        Adam steps.
    batch : int
        Pairs per step.
    hidden : int
        Units of each of the two hidden layers.
    lr : float
        Adam's learning rate.
    holdout_fraction : float
        Fraction of the file's trajectories kept out of training, on which the error is reported.
    max_samples : int
        At most this many (trajectory, step) samples are read from the file.
    seed : int
        Seeds the pairs, the split and the initial weights.
    """

    steps: int = 3000
    batch: int = 512
    hidden: int = 256
    lr: float = 1e-3
    holdout_fraction: float = 0.2
    max_samples: int = 200_000
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.steps >= 1 and self.batch >= 1 and self.hidden >= 1 and self.lr > 0
                and 0 < self.holdout_fraction < 1 and self.max_samples >= 2):
            raise GridnavError(f"expected positive steps, batch, hidden, lr, max_samples >= 2 and holdout_fraction in "
                               f"(0, 1), got {asdict(self)}")


def load_acts(path: str | Path, meta: StepMeta, max_samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples of an activations file of the network ``meta`` describes.

    Returns
    -------
    g : numpy.ndarray of shape (n, U) float32
    positions : numpy.ndarray of shape (n, 2) float32, metres
    trajectory : numpy.ndarray of shape (n,) int64
        Which dataset trajectory each sample is from (its ``traj_id``, numbered by first appearance), so that the
        held-out split keeps whole trajectories out, windows of one trajectory included.
    """
    import h5py

    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            acts, pos = f["activations"], f["positions"]
            n, t, u = acts.shape
            take = max(1, min(n, max_samples // max(t, 1)))
            g = np.asarray(acts[:take], dtype=np.float32).reshape(-1, u)
            p = np.asarray(pos[:take], dtype=np.float32).reshape(-1, 2)
            centres = np.asarray(f["place_cell_centres"][()], dtype=np.float64)
            seed = int(f["seed"][()]) if "seed" in f else -1
            ids = np.asarray(f["traj_id"][:take], dtype=np.int64) if "traj_id" in f else np.full(take, -1)
    except (OSError, KeyError) as exc:
        raise GridnavError(f"expected an activations file (slgcm-export CKPT --data DIR --out acts.h5), got {path} "
                           f"({type(exc).__name__}: {exc})") from None
    if u != meta.bottleneck_size or centres.shape != meta.place_cell_centres.shape or \
            not np.allclose(centres, meta.place_cell_centres, atol=1e-6) or seed != meta.seed:
        raise GridnavError(f"expected activations of the step function's network (U={meta.bottleneck_size}, seed "
                           f"{meta.seed}, its place cells), got U={u}, seed {seed} and other place cells in {path}; "
                           "export both from the same checkpoint")
    return g, p, np.repeat(_trajectory_groups(ids), t)


def _trajectory_groups(ids: np.ndarray) -> np.ndarray:
    """Group index of each row, (rows,): rows of the same dataset trajectory (the windows of a windowed export)
    share one, numbered by first appearance; rows without an id (−1) are a trajectory each."""
    rows = np.arange(len(ids))
    if np.all(ids >= 0):
        _, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
        rank = np.empty(len(first), dtype=np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(len(first))
        return rank[inverse.reshape(-1)]
    return rows


def _mlp(u: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(2 * u, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 2))


class Readout:
    """A trained goal-vector readout: ``vector(g_now, g_goal)`` -> (..., 2) m, world frame."""

    def __init__(self, net: nn.Sequential, mean: np.ndarray, std: np.ndarray, info: dict):
        self.net = net.eval()
        self.mean = torch.as_tensor(mean, dtype=torch.float32)
        self.std = torch.as_tensor(std, dtype=torch.float32)
        self.info = info

    @torch.no_grad()
    def vector(self, g_now, g_goal) -> np.ndarray:
        """Goal vectors (..., 2) m from g now and at the goal, each (..., U)."""
        a = (torch.as_tensor(np.array(g_now, dtype=np.float32)) - self.mean) / self.std
        b = (torch.as_tensor(np.array(g_goal, dtype=np.float32)) - self.mean) / self.std
        return self.net(torch.cat([a, b], -1)).numpy().astype(np.float64)

    def save(self, path: str | Path) -> None:
        """Write under a temporary name, then rename (``torch.load(weights_only=True)`` reads it)."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp")
        torch.save({"format": READOUT_FORMAT, "version": READOUT_VERSION, "info": json.dumps(self.info),
                    "mean": self.mean, "std": self.std, "state": self.net.state_dict()}, tmp)
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> Readout:
        try:
            d = torch.load(str(path), map_location="cpu", weights_only=True)
        except Exception as exc:  # noqa: BLE001 - any failure: not a readout file
            raise GridnavError(f"expected a gridnav readout file, got one torch cannot load at {path} ({exc}); "
                               "delete it and run again") from None
        if not isinstance(d, dict) or d.get("format") != READOUT_FORMAT or d.get("version") != READOUT_VERSION:
            raise GridnavError(f"expected {READOUT_FORMAT} version {READOUT_VERSION} at {path}; delete it and run again")
        info = json.loads(d["info"])
        net = _mlp(int(info["units"]), int(info["training"]["hidden"]))
        net.load_state_dict(d["state"])
        return cls(net, d["mean"].numpy(), d["std"].numpy(), info)


def train_readout(acts_path: str | Path, meta: StepMeta, params: ReadoutTraining = ReadoutTraining()) -> Readout:
    """Train the readout on pairs of samples of ``acts_path``; its ``info`` records the held-out error.

    Pairs are drawn uniformly from the training trajectories' samples (any two steps, of any trajectories): the
    input is [g_a, g_b], the target ``position_b − position_a`` (m). ``info["holdout_median_error_m"]`` is the
    median distance between predicted and true vectors over 20,000 pairs of held-out trajectories.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small matrices: more threads only spin against each other on a shared host
    try:
        return _train(acts_path, meta, params)
    finally:
        torch.set_num_threads(threads)


def _train(acts_path: str | Path, meta: StepMeta, params: ReadoutTraining) -> Readout:
    g, pos, traj = load_acts(acts_path, meta, params.max_samples)
    rng = np.random.default_rng(params.seed)
    n_traj = int(traj.max()) + 1
    held = rng.permutation(n_traj)[: max(1, int(round(params.holdout_fraction * n_traj)))]
    is_held = np.isin(traj, held)
    train_idx, test_idx = np.flatnonzero(~is_held), np.flatnonzero(is_held)
    if len(train_idx) < 2 or len(test_idx) < 2:
        raise GridnavError(f"expected an activations file with at least 2 trajectories, got {n_traj} in {acts_path}")
    mean, std = g[train_idx].mean(0), g[train_idx].std(0) + 1e-3
    gt, pt = torch.as_tensor((g - mean) / std), torch.as_tensor(pos)
    torch.manual_seed(params.seed)
    net = _mlp(g.shape[1], params.hidden)
    opt = torch.optim.Adam(net.parameters(), lr=params.lr)

    def pairs(idx: np.ndarray, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        a = torch.as_tensor(rng.choice(idx, n))
        b = torch.as_tensor(rng.choice(idx, n))
        return torch.cat([gt[a], gt[b]], -1), pt[b] - pt[a]

    for _ in range(params.steps):
        x, y = pairs(train_idx, params.batch)
        loss = ((net(x) - y) ** 2).sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        x, y = pairs(test_idx, 20_000)
        err = torch.linalg.norm(net(x) - y, dim=-1).numpy()
        length = torch.linalg.norm(y, dim=-1).numpy()
    info = {"units": int(g.shape[1]), "training": asdict(params), "acts": str(acts_path), "samples": int(len(g)),
            "holdout_median_error_m": float(np.median(err)), "holdout_median_length_m": float(np.median(length)),
            "network_seed": meta.seed, "network_step": meta.global_step}
    return Readout(net, mean, std, info)
