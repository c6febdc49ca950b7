"""Do a network's units keep their maps on a real path? Rate maps over one patch, from a log and from the training data.

    python scripts/real_transfer.py LOG_ACTS.h5 TRAIN_ACTS.h5 --patch 0,1,0,1 --bins 16 --sigma 1 [--from-step K]
        [--figure OUT.png]

Both files are exports of the same checkpoint (docs/activations.md). For every unit, its rate map over the patch
(metres; gridstats.ratemaps, NaN-aware smoothing by ``--sigma`` bins) is computed from the log's samples and from
the training data's samples inside the patch, and the two are correlated (Pearson, over bins visited in both). The
null is the same correlation between *different* units (unit u of the log against unit u + k of the training data,
for random k): a unit whose map follows the same places on the real path as in the arena beats it. Prints the
median matched and mismatched correlations and the share of units above the mismatched 95th percentile; with
``--figure``, both maps of the 4 best-matched units and 4 at the median. Reads h5py and gridstats only.
"""

from __future__ import annotations

import argparse

import h5py
import numpy as np

from gridstats import ratemaps


def load(path: str, start: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 2) m and activations (n, U) of steps ``start`` and later of every trajectory."""
    with h5py.File(path) as f:
        pos, act = f["positions"][:, start:], f["activations"][:, start:]
    return pos.reshape(-1, 2), act.reshape(-1, act.shape[-1])


def maps(pos: np.ndarray, act: np.ndarray, patch: np.ndarray, bins: int, sigma: float) -> tuple[np.ndarray, int]:
    inside = ((pos >= patch[:, 0]) & (pos <= patch[:, 1])).all(axis=1)
    return ratemaps(pos[inside], act[inside], bins=bins, extent=patch, sigma=sigma), int(inside.sum())


def corr(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 10:
        return float("nan")
    x, y = a[ok] - a[ok].mean(), b[ok] - b[ok].mean()
    den = np.sqrt((x * x).sum() * (y * y).sum())
    return float((x * y).sum() / den) if den > 0 else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("train")
    ap.add_argument("--patch", default="0,1,0,1")
    ap.add_argument("--bins", type=int, default=16)
    ap.add_argument("--sigma", type=float, default=1.0)
    ap.add_argument("--shifts", type=int, default=20)
    ap.add_argument("--from-step", type=int, default=0, help="use steps from this one on in every trajectory "
                    "(later steps depend more on path integration, less on the true starting pose)")
    ap.add_argument("--figure")
    a = ap.parse_args()
    patch = np.asarray([float(v) for v in a.patch.split(",")]).reshape(2, 2)
    lm, n_log = maps(*load(a.log, a.from_step), patch, a.bins, a.sigma)
    tm, n_train = maps(*load(a.train, a.from_step), patch, a.bins, a.sigma)
    U = len(lm)
    matched = np.array([corr(lm[u], tm[u]) for u in range(U)])
    rng = np.random.default_rng(0)
    shifts = rng.integers(1, U, size=a.shifts)
    mismatched = np.array([corr(lm[u], tm[(u + k) % U]) for k in shifts for u in range(U)])
    p95 = float(np.nanpercentile(mismatched, 95))
    print(f"samples in the patch {patch.tolist()} m: log {n_log:,}, training data {n_train:,}; {U} units, "
          f"{a.bins} bins, sigma {a.sigma:g} bins, steps {a.from_step} on")
    print(f"matched correlation: median {np.nanmedian(matched):.3f} (IQR {np.nanpercentile(matched, 25):.3f} to "
          f"{np.nanpercentile(matched, 75):.3f})")
    print(f"mismatched (unit u vs u + k, {a.shifts} shifts): median {np.nanmedian(mismatched):.3f}, 95th pct {p95:.3f}")
    print(f"units above the mismatched 95th percentile: {int((matched > p95).sum())} of {U} "
          f"({100 * np.mean(matched > p95):.1f} %)")
    if a.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        order = np.argsort(-np.nan_to_num(matched, nan=-2))
        mid = order[len(order) // 2 - 2: len(order) // 2 + 2]
        pick = list(order[:4]) + list(mid)
        fig, ax = plt.subplots(2, 8, figsize=(16, 4.6))
        ext = (patch[0, 0], patch[0, 1], patch[1, 0], patch[1, 1])
        for j, u in enumerate(pick):
            for i, (m, who) in enumerate(((lm[u], "rat path"), (tm[u], "training data"))):
                ax[i, j].imshow(m, origin="lower", extent=ext, cmap="viridis")
                ax[i, j].set_xticks([])
                ax[i, j].set_yticks([])
                ax[i, j].set_title(f"u{u} {who}" + (f"\nr = {matched[u]:.2f}" if i == 0 else ""), fontsize=8)
        fig.suptitle(f"the same units over the rat's 1 m box: along the real path (top) and in the training data "
                     f"(bottom); left 4 best matched, right 4 at the median (mismatched 95th pct {p95:.2f})",
                     fontsize=10)
        fig.tight_layout()
        fig.savefig(a.figure, dpi=100)
        print(a.figure)


if __name__ == "__main__":
    main()
