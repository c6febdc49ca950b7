"""From a log of irregular stamps to stretches of poses every ``dt`` seconds.

- The log is split where consecutive stamps are more than ``gap`` seconds apart; each stretch without a gap gets
  its own grid ``t0 + k·dt`` from its first stamp.
- Positions are interpolated linearly; headings along the shortest arc (the log's headings are unwrapped, so
  consecutive samples differ by less than π, interpolated, then wrapped to [−π, π)).
- With an odometry log beside the pose source, a grid point counts only where the odometry has no gap either;
  the stretches end where one of the two has one.
- A log without headings gets them from the tangent of the resampled path (central differences); where the
  speed is below ``min_speed`` the last heading is held (and before the first moving point, the first one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajgen.errors import SourceError
from trajgen.importing.log import PoseLog
from trajgen.odometry import wrap_angle


@dataclass(frozen=True)
class Stretch:
    """Poses every ``dt`` seconds without a gap.

    Attributes
    ----------
    t : (m,) float64, s
    pos : (m, 2) float64, m
    hd : (m,) float64, rad in [−π, π)
    odom_pos, odom_hd : (m, 2) and (m,) float64, or None
        The odometry's poses at the same stamps, in the odometry's own frame.
    """

    t: np.ndarray
    pos: np.ndarray
    hd: np.ndarray
    odom_pos: np.ndarray | None = None
    odom_hd: np.ndarray | None = None


def auto_gap(t: np.ndarray, dt: float) -> float:
    """The default gap threshold: the larger of 2·dt and 5 × the median interval of the stamps ``t`` (s)."""
    return float(max(2 * dt, 5 * np.median(np.diff(t))))


def _segment_id(log: PoseLog, grid: np.ndarray, gap: float) -> np.ndarray:
    """For each grid stamp, the index of the gap-free stretch of ``log`` that holds it, or −1."""
    breaks = np.flatnonzero(np.diff(log.t) > gap)
    starts = log.t[np.concatenate([[0], breaks + 1])]
    ends = log.t[np.concatenate([breaks, [len(log.t) - 1]])]
    k = np.searchsorted(starts, grid, side="right") - 1
    ok = (k >= 0) & (grid <= ends[np.clip(k, 0, None)] + 1e-9)
    return np.where(ok, k, -1)


def _grid(log: PoseLog, dt: float, gap: float) -> np.ndarray:
    """The stamps ``t0 + k·dt`` of every gap-free stretch of ``log``, each from its first stamp."""
    breaks = np.flatnonzero(np.diff(log.t) > gap)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(log.t) - 1]])
    parts = []
    for a, b in zip(starts, ends, strict=True):
        ta, tb = log.t[a], log.t[b]
        n = int(np.floor((tb - ta) / dt + 1e-9)) + 1
        parts.append(ta + dt * np.arange(n))
    return np.concatenate(parts)


def _interp_pose(log: PoseLog, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    # the grid points lie inside gap-free stretches, so each is bracketed by two samples of its own stretch
    t = np.clip(grid, log.t[0], log.t[-1])
    pos = np.stack([np.interp(t, log.t, log.pos[:, 0]), np.interp(t, log.t, log.pos[:, 1])], axis=1)
    hd = None if log.hd is None else wrap_angle(np.interp(t, log.t, np.unwrap(log.hd)))
    return pos, hd


def tangent_heading(pos: np.ndarray, dt: float, min_speed: float, start: float | None = None) -> np.ndarray:
    """Headings (m,) rad of the path ``pos`` (m, 2) m sampled every ``dt`` s, from its tangent.

    Central differences inside, one-sided at the ends; where the speed is below ``min_speed`` (m/s) the previous
    heading is held, and before the first point that moves, that point's heading (or ``start`` if none moves).
    """
    if len(pos) < 2:
        return np.full(len(pos), 0.0 if start is None else start)
    v = np.gradient(pos, dt, axis=0)
    hd = np.arctan2(v[:, 1], v[:, 0])
    moving = np.hypot(v[:, 0], v[:, 1]) >= min_speed
    if not moving.any():
        return np.full(len(pos), 0.0 if start is None else start)
    idx = np.where(moving, np.arange(len(pos)), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(moving))
    out = hd[np.where(idx < 0, first, idx)]
    if start is not None:
        out[:first] = start
    return out


def resample(log: PoseLog, dt: float, gap: float, *, min_speed: float = 0.05,
             odom: PoseLog | None = None) -> list[Stretch]:
    """The gap-free stretches of ``log`` (and ``odom``, if given) resampled every ``dt`` seconds.

    Parameters
    ----------
    log : PoseLog
        The pose source (checked: stamps increasing).
    dt : float
        The resampling period (s).
    gap : float
        Stamps more than this far apart (s) split a stretch, in either log.
    min_speed : float
        The tangent rule's threshold (m/s), for a log without headings.
    odom : PoseLog, optional
        The odometry source; its headings are required.

    Returns
    -------
    list of Stretch, in time order; single poses (no step) are dropped.
    """
    grid = _grid(log, dt, gap)
    if len(grid) == 0:
        return []
    seg = _segment_id(log, grid, gap)
    if odom is not None:
        if odom.hd is None:
            raise SourceError(f"{odom.what}: expected headings in the odometry source, got none")
        oseg = _segment_id(odom, grid, gap)
        seg = np.where(oseg < 0, -1, seg * (int(oseg.max()) + 2) + oseg)  # a new id where either log changes stretch
    # a stretch also ends where the grid jumps (the next stretch of the log starts on its own grid)
    jump = np.concatenate([[True], np.abs(np.diff(grid) - dt) > 1e-6 * dt, [True]])
    change = jump.copy()
    change[1:-1] |= seg[1:] != seg[:-1]
    bounds = np.flatnonzero(change)
    pos, hd = _interp_pose(log, grid)
    opos, ohd = _interp_pose(odom, grid) if odom is not None else (None, None)
    out: list[Stretch] = []
    last_hd: float | None = None
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if seg[a] < 0 or b - a < 2:
            continue
        p = pos[a:b]
        h = hd[a:b] if hd is not None else wrap_angle(tangent_heading(p, dt, min_speed, last_hd))
        last_hd = float(h[-1])
        out.append(Stretch(grid[a:b], p, h, None if opos is None else opos[a:b],
                           None if ohd is None else ohd[a:b]))
    return out
