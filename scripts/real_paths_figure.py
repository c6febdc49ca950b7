"""The real paths of docs/real-data.md against the training arena, with the network's decoded positions.

    python scripts/real_paths_figure.py RAT_ACTS.h5 KITTI_ACTS.h5 OUT.png [--windows 6]

Reads two activation files of ``slgcm-export`` (docs/activations.md: ``positions``, ``decoded_positions``,
``init_positions``, the training ``config``) with h5py and draws: (a) the rat's whole path and the training arena,
(b) a few of its windows, true and decoded, (c) KITTI 00 and the training arena, to scale.
"""

from __future__ import annotations

import argparse
import json

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read(path: str) -> dict:
    with h5py.File(path) as f:
        out = {k: f[k][()] for k in ("positions", "decoded_positions", "init_positions")}
        cfg = json.loads(f["config"][()].decode())
    out["arena"] = np.asarray(cfg["dataset"]["extent"], dtype=np.float64)
    return out


def square(ax, extent, **kw) -> None:
    (x0, x1), (y0, y1) = extent
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], **kw)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rat")
    ap.add_argument("kitti")
    ap.add_argument("out")
    ap.add_argument("--windows", type=int, default=6)
    a = ap.parse_args()
    rat, kitti = read(a.rat), read(a.kitti)
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.4))
    p = rat["positions"].reshape(-1, 2)
    ax[0].plot(p[:, 0], p[:, 1], lw=0.4, color="tab:blue", label="rat (Sargolini et al. 2006)")
    square(ax[0], rat["arena"], color="k", lw=1.2, label="training arena (6.4 m)")
    ax[0].set(aspect="equal", title="(a) the rat's 600 s in the training arena", xlabel="x (m)", ylabel="y (m)")
    ax[0].legend(loc="lower left", fontsize=8)
    rng = np.random.default_rng(0)
    pick = rng.choice(len(rat["positions"]), size=min(a.windows, len(rat["positions"])), replace=False)
    for i, n in enumerate(pick):
        c = f"C{i}"
        true = np.concatenate([rat["init_positions"][n][None], rat["positions"][n]])
        ax[1].plot(true[:, 0], true[:, 1], color=c, lw=1.5)
        ax[1].plot(rat["decoded_positions"][n][:, 0], rat["decoded_positions"][n][:, 1], color=c, lw=0.8, ls="--",
                   marker=".", ms=3)
        ax[1].plot(*true[0], "o", color=c, ms=4)
    square(ax[1], [[0, 1], [0, 1]], color="0.6", lw=0.8)
    ax[1].set(aspect="equal", title=f"(b) {len(pick)} rat windows of 4 s: true (solid), decoded (dashed)",
              xlabel="x (m)", ylabel="y (m)")
    q = kitti["positions"].reshape(-1, 2)
    ax[2].plot(q[:, 0], q[:, 1], lw=0.6, color="tab:red", label="KITTI 00 ground truth (x, z)")
    square(ax[2], kitti["arena"], color="k", lw=2.0, label="training arena (6.4 m)")
    ax[2].set(aspect="equal", title="(c) KITTI 00 and the training arena, to scale", xlabel="x (m)",
              ylabel="z (m)")
    ax[2].legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(a.out)


if __name__ == "__main__":
    main()
