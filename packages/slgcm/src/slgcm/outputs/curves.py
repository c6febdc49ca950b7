"""Training curves of a run from its CSV log (``RUN/csv/metrics.csv``, written by Lightning's CSVLogger)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from slgcm.atomic import save_figure
from slgcm.errors import ConfigError

__all__ = ["read_metrics", "plot_training_curves", "metrics_beside"]

# (panel title, y label, [(metric, legend label)])
_PANELS = (
    ("loss", "cross-entropy (nats)", [("train/loss", "train"), ("val/loss", "eval")]),
    ("position decoding", "error (cm)", [("val/pos_err_cm", "eval")]),
    ("heading decoding", "error (deg)", [("val/hd_err_deg", "eval")]),
)


def metrics_beside(ckpt: str | Path) -> Path | None:
    """The CSV log of the run a checkpoint belongs to (``RUN/checkpoints/X.ckpt`` -> ``RUN/csv/metrics.csv``)."""
    path = Path(ckpt).resolve().parent.parent / "csv" / "metrics.csv"
    return path if path.is_file() else None


def read_metrics(path: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each logged metric as ``(steps, values)``, sorted by step; rows without the metric are skipped.

    A run resumed in its own directory keeps the rows logged before its checkpoint (:mod:`slgcm.training.loggers`);
    should a step still repeat, the last value logged for it wins.
    """
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise ConfigError(f"expected a readable metrics CSV at {path}, got {exc.strerror}") from None
    if not rows or "step" not in rows[0]:
        raise ConfigError(f"expected a Lightning metrics CSV with a 'step' column at {path}, got none")
    series: dict[str, dict[int, float]] = {}
    for r in rows:
        step = r.get("step")
        for k, v in r.items():
            if k in ("step", "epoch") or not v or not step:
                continue
            try:
                series.setdefault(k, {})[int(float(step))] = float(v)
            except ValueError:
                continue
    out = {}
    for k, d in series.items():
        s = np.array(sorted(d), dtype=np.int64)
        out[k] = (s, np.array([d[i] for i in s], dtype=np.float64))
    return out


def _smooth(v: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or v.size < n:
        return v
    c = np.cumsum(np.insert(v, 0, 0.0))
    head = c[1:n] / np.arange(1, n)
    return np.concatenate([head, (c[n:] - c[:-n]) / n])


def plot_training_curves(metrics: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> Path | None:
    """Loss, position and heading decoding error against optimiser step, as a PNG.

    Parameters
    ----------
    metrics : dict
        From :func:`read_metrics`.
    path : Path
        Output ``.png`` (written through a temporary name).

    Returns
    -------
    path : Path, or None when matplotlib is not installed or nothing was logged.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    panels = [p for p in _PANELS if any(k in metrics for k, _ in p[2])]
    if not panels:
        return None
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.2), squeeze=False)
    for ax, (title, ylabel, keys) in zip(axes[0], panels, strict=True):
        for key, label in keys:
            if key not in metrics:
                continue
            steps, v = metrics[key]
            if key.startswith("train/"):
                # per-batch losses are noisy: draw a running mean over ~2 % of the points
                v = _smooth(v, max(1, int(math.ceil(v.size / 50))))
            ax.plot(steps, v, label=label, marker="o" if key.startswith("val/") and steps.size < 40 else None, ms=3)
        ax.set(title=title, xlabel="optimiser step", ylabel=ylabel)
        ax.legend(fontsize=8)
    fig.suptitle("training curves")
    fig.tight_layout()
    save_figure(fig, path)
    return path
