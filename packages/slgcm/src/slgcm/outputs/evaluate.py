"""Path-integration accuracy of a trained network: decoding error versus time step, streamed over a split."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slgcm.atomic import atomic_path, save_figure
from slgcm.data.manifest import read_manifest
from slgcm.errors import ConfigError
from slgcm.outputs.export import check_data, iter_split, run_network
from slgcm.training.build import Loaded, load_checkpoint

__all__ = ["EvalResult", "evaluate", "write_table", "plot_errors"]


@dataclass
class EvalResult:
    """Per-step decoding errors over n trajectories.

    Attributes
    ----------
    pos_err_cm, pos_rmse_cm : numpy.ndarray of shape (T,)
        Mean and root-mean-square distance (cm) between decoded and true position after each step.
    hd_err_deg : numpy.ndarray of shape (T,)
        Mean absolute heading error (degrees).
    n : int
        Trajectories evaluated.
    trained_T : int or None
        Sequence length the network was trained on: ``data.window_steps`` when it was trained on windows, else the
        dataset's T (steps beyond it test generalisation to longer paths).
    """

    pos_err_cm: np.ndarray
    pos_rmse_cm: np.ndarray
    hd_err_deg: np.ndarray
    n: int
    trained_T: int | None

    def summary(self) -> dict[str, float]:
        """Mean errors within the trained length and, when the data are longer, beyond it."""
        cut = self.trained_T or len(self.pos_err_cm)
        out = {"pos_err_cm": float(self.pos_err_cm[:cut].mean()), "hd_err_deg": float(self.hd_err_deg[:cut].mean())}
        if cut < len(self.pos_err_cm):
            out["pos_err_cm_beyond"] = float(self.pos_err_cm[cut:].mean())
            out["hd_err_deg_beyond"] = float(self.hd_err_deg[cut:].mean())
        return out


def evaluate(ckpt: str | Path | Loaded, data: str | Path, split: str = "eval", batch_size: int = 500,
             max_trajectories: int | None = None, verify: bool = True, allow_outside: bool = False) -> EvalResult:
    """Decode position (mean of the top-k place-cell centres) and heading after every step of every trajectory.

    ``verify`` checks each shard's sha256 against the manifest before reading it. The data are first checked
    against the training data (:func:`slgcm.outputs.export.check_data`): the same ``dt``; positions inside the
    training arena unless ``allow_outside`` (then a :class:`slgcm.errors.DataWarning` gives the fraction outside,
    where the decoding error measures only how far the positions lie from the arena); speeds near the training
    speeds, else a warning.
    """
    loaded = ckpt if isinstance(ckpt, Loaded) else load_checkpoint(ckpt)
    manifest = read_manifest(data)
    if batch_size < 1:
        raise ConfigError(f"expected batch_size >= 1, got {batch_size}")
    if max_trajectories is not None and max_trajectories < 1:
        raise ConfigError(f"expected max_trajectories >= 1, got {max_trajectories}")
    velocity_field = loaded.config.get("data", {}).get("velocity_field", "ego_vel")
    check_data(loaded, manifest, split, max_trajectories=max_trajectories, velocity_field=velocity_field,
               verify=verify, allow_outside=allow_outside)
    T = manifest.T
    s_pos, s_pos2, s_hd, n = np.zeros(T), np.zeros(T), np.zeros(T), 0
    for block in iter_split(manifest, split, block_rows=batch_size, max_trajectories=max_trajectories,
                            velocity_field=velocity_field, verify=verify):
        out = run_network(loaded.net, loaded.place, loaded.hd, block, loaded.decode_k)
        d = np.linalg.norm(out["decoded_positions"] - out["positions"], axis=-1) * 100.0
        dh = np.abs((out["decoded_headings"] - out["headings"] + math.pi) % (2 * math.pi) - math.pi)
        s_pos += d.sum(0)
        s_pos2 += (d**2).sum(0)
        s_hd += np.degrees(dh).sum(0)
        n += len(d)
    if n == 0:
        raise ConfigError(f"expected trajectories in split {split!r} of {data}, got none")
    # a network trained on K-step windows was trained on K steps: the steps after them test generalisation
    trained_T = (loaded.config.get("data") or {}).get("window_steps") or (loaded.config.get("dataset") or {}).get("T")
    return EvalResult(s_pos / n, np.sqrt(s_pos2 / n), s_hd / n, n, trained_T)


def write_table(result: EvalResult, path: Path) -> Path:
    """CSV with one row per step: ``step, pos_err_cm, pos_rmse_cm, hd_err_deg, beyond_training``."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "pos_err_cm", "pos_rmse_cm", "hd_err_deg", "beyond_training"])
        for t in range(len(result.pos_err_cm)):
            beyond = result.trained_T is not None and t >= result.trained_T
            w.writerow([t, f"{result.pos_err_cm[t]:.4f}", f"{result.pos_rmse_cm[t]:.4f}",
                        f"{result.hd_err_deg[t]:.4f}", int(beyond)])
    return path


def plot_errors(result: EvalResult, path: Path) -> Path | None:
    """Decoding error versus step as a PNG; ``None`` when matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    steps = np.arange(len(result.pos_err_cm))
    ax[0].plot(steps, result.pos_err_cm, label="mean")
    ax[0].plot(steps, result.pos_rmse_cm, label="RMS", alpha=0.7)
    ax[0].set(xlabel="time step", ylabel="position error (cm)")
    ax[0].legend()
    ax[1].plot(steps, result.hd_err_deg)
    ax[1].set(xlabel="time step", ylabel="heading error (deg)")
    if result.trained_T is not None and result.trained_T < len(steps):
        for a in ax:
            a.axvline(result.trained_T, color="k", ls="--", lw=0.8)
    fig.suptitle(f"path integration over {result.n} trajectories")
    fig.tight_layout()
    save_figure(fig, path)
    return path
