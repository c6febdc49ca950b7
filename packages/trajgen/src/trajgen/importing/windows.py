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


@dataclass(frozen=True)
class WindowIndex:
    """The windows of an import, in dataset order (train first), as (stretch, first pose) pairs: the poses of a
    range of windows are gathered only when its shard is written, so memory stays that of the resampled log.

    Attributes
    ----------
    stretches : list of Stretch
    starts : (n, 2) int64
        Stretch index and index of the init pose of each window.
    n_steps : int
        T.
    n_train : int
        The first ``n_train`` windows are train, the rest eval.
    """

    stretches: list[Stretch]
    starts: np.ndarray
    n_steps: int
    n_train: int

    def __len__(self) -> int:
        return len(self.starts)

    @property
    def has_odometry(self) -> bool:
        return any(s.odom_pos is not None for s in self.stretches)

    def poses(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Poses of windows ``a`` … ``b − 1``: pos (k, T+1, 2) m, hd (k, T+1) rad, and the odometry's, or None."""
        k = b - a
        pos, hd = np.empty((k, self.n_steps + 1, 2)), np.empty((k, self.n_steps + 1))
        odom = self.has_odometry
        opos, ohd = (np.empty_like(pos), np.empty_like(hd)) if odom else (None, None)
        sel = self.starts[a:b]
        offsets = np.arange(self.n_steps + 1)
        for s in np.unique(sel[:, 0]):
            rows = np.flatnonzero(sel[:, 0] == s)
            st = self.stretches[int(s)]
            idx = sel[rows, 1][:, None] + offsets
            pos[rows], hd[rows] = st.pos[idx], st.hd[idx]
            if opos is not None and ohd is not None and st.odom_pos is not None and st.odom_hd is not None:
                opos[rows], ohd[rows] = st.odom_pos[idx], st.odom_hd[idx]
        return pos, hd, opos, ohd


def window_index(stretches: list[Stretch], blocks: list[Block], splits: list[str], *, n_steps: int) -> WindowIndex:
    """The windows of ``blocks``, those of the train blocks first, each split in time order."""
    ordered = [b for b, s in zip(blocks, splits, strict=True) if s == "train"]
    n_train = sum(len(b.window_starts) for b in ordered)
    ordered += [b for b, s in zip(blocks, splits, strict=True) if s != "train"]
    starts = [(b.stretch, w) for b in ordered for w in b.window_starts]
    return WindowIndex(stretches, np.array(starts, dtype=np.int64).reshape(-1, 2), n_steps, n_train)
