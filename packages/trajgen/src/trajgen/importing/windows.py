"""Cut resampled stretches into blocks, blocks into windows of T steps, and blocks into train and eval.

The split is by stretch of path, so that train and eval never share one:

1. Each gap-free stretch is cut, from its start, into **blocks** of ``block`` steps (``block + 1`` poses);
   consecutive blocks share no pose (the one step between them belongs to neither). A shorter remainder at the
   end of a stretch is a block too if one window fits in it.
2. Windows of T steps (T + 1 poses: the init pose and T targets) start every ``stride`` steps inside a block and
   never cross its end.
3. Blocks are taken in time order; each goes to eval when that brings the eval share of the windows assigned so
   far nearer ``1 − train_fraction`` than putting it in train would (a tie goes to train), otherwise to train.
   So the first block is train and, with 10 equal blocks, blocks 1, 4 and 7 (counting from 0) are eval: the two
   splits interleave along the path, 70/30 in windows up to one block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajgen.importing.resample import Stretch


@dataclass(frozen=True)
class Block:
    """Poses ``start`` … ``stop − 1`` of stretch ``stretch``, and the start index of each of its windows."""

    stretch: int
    start: int
    stop: int
    window_starts: tuple[int, ...]


def blocks_of(stretches: list[Stretch], *, n_steps: int, stride: int, block: int) -> list[Block]:
    """Every block (with at least one window) of every stretch, in time order."""
    out = []
    for s, st in enumerate(stretches):
        m = len(st.t)
        for a in range(0, m, block + 1):
            b = min(m, a + block + 1)
            if b - a >= n_steps + 1:
                out.append(Block(s, a, b, tuple(range(a, b - n_steps, stride))))
    return out


def assign(blocks: list[Block], train_fraction: float) -> list[str]:
    """``"train"`` or ``"eval"`` for each block (the greedy rule of the module's docstring)."""
    target = 1.0 - train_fraction
    splits, n_eval, n_all = [], 0, 0
    for b in blocks:
        k = len(b.window_starts)
        as_eval = abs((n_eval + k) / (n_all + k) - target)
        as_train = abs(n_eval / (n_all + k) - target)
        split = "eval" if as_eval < as_train else "train"
        n_eval += k if split == "eval" else 0
        n_all += k
        splits.append(split)
    return splits


def window_poses(stretches: list[Stretch], blocks: list[Block], *, n_steps: int,
                 odom: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray]:
    """The poses of every window of ``blocks``, in order.

    Returns
    -------
    pos : (n, T+1, 2) float64, m
    hd : (n, T+1) float64, rad
    odom_pos, odom_hd : (n, T+1, 2) and (n, T+1) float64, or None
    t0 : (n,) float64, s, the stamp of each window's init pose
    """
    offsets = np.arange(n_steps + 1)
    pos, hd, opos, ohd, t0 = [], [], [], [], []
    for b in blocks:
        st = stretches[b.stretch]
        idx = np.asarray(b.window_starts)[:, None] + offsets
        pos.append(st.pos[idx])
        hd.append(st.hd[idx])
        t0.append(st.t[idx[:, 0]])
        if odom and st.odom_pos is not None and st.odom_hd is not None:
            opos.append(st.odom_pos[idx])
            ohd.append(st.odom_hd[idx])
    if not pos:
        return (np.zeros((0, n_steps + 1, 2)), np.zeros((0, n_steps + 1)), None, None, np.zeros(0))
    return (np.concatenate(pos), np.concatenate(hd), np.concatenate(opos) if opos else None,
            np.concatenate(ohd) if ohd else None, np.concatenate(t0))
