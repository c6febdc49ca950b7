"""A pose log as read from a source file, before resampling: stamps, planar positions and headings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trajgen.errors import SourceError


@dataclass(frozen=True)
class PoseLog:
    """Poses of one source, in the order of their stamps.

    Attributes
    ----------
    t : (n,) float64, seconds
        Stamps, strictly increasing once :meth:`checked` has run.
    pos : (n, 2) float64, metres
        Planar positions in the log's world frame after the ``--plane`` projection.
    hd : (n,) float64 radians, or None
        Headings (counter-clockwise from +x of the plane); None when the log has none (then the path tangent
        gives it after resampling).
    what : str
        The source for messages: a file name, a topic, a tf pair.
    extra : dict
        Facts for the manifest's ``source`` block (e.g. whether an Odometry topic carried a twist).
    """

    t: np.ndarray
    pos: np.ndarray
    hd: np.ndarray | None
    what: str
    extra: dict[str, Any] = field(default_factory=dict)

    def checked(self) -> PoseLog:
        """This log with finite values and strictly increasing stamps (exact repeats of a stamp dropped).

        Raises
        ------
        SourceError
            Stamps that go backwards, non-finite values, fewer than 2 poses.
        """
        t, pos, hd = self.t, self.pos, self.hd
        if len(t) < 2:
            raise SourceError(f"{self.what}: expected at least 2 poses, got {len(t)}")
        bad = ~np.isfinite(t) | ~np.isfinite(pos).all(axis=1)
        if hd is not None:
            bad |= ~np.isfinite(hd)
        if bad.any():
            i = int(np.argmax(bad))
            raise SourceError(f"{self.what}: expected finite stamps and poses, got a NaN or infinity at pose {i} "
                              f"(t = {t[i]!r}); remove that row")
        dt = np.diff(t)
        if (dt < 0).any():
            i = int(np.argmax(dt < 0))
            raise SourceError(f"{self.what}: expected stamps that never go backwards, got t = {t[i + 1]:.9f} s after "
                              f"{t[i]:.9f} s at pose {i + 1}; sort the log or fix its clock")
        keep = np.concatenate([[True], dt > 0])
        if keep.sum() < 2:
            raise SourceError(f"{self.what}: expected at least 2 distinct stamps, got all {len(t)} equal to {t[0]!r} s "
                              "(unset header stamps?); record with stamps or use a log that has them")
        if not keep.all():
            t, pos = t[keep], pos[keep]
            hd = None if hd is None else hd[keep]
        return PoseLog(t, pos, hd, self.what, {**self.extra, "repeated_stamps_dropped": int((~keep).sum())})


def yaw_of_quaternion(q: np.ndarray, plane: str) -> np.ndarray:
    """Heading (n,) rad of the body axis that points forward, projected on the ground plane.

    Parameters
    ----------
    q : (n, 4) float, (qx, qy, qz, qw)
        Orientations (normalised here).
    plane : str
        ``xy``: z up, forward is the body x axis, heading ``atan2(R10, R00)`` (the yaw of ROS and TUM).
        ``xz``: the camera frame (x right, y down, z forward): forward is the body z axis and the heading is
        ``atan2(R22, R02)`` in the (x, z) plane, counter-clockwise seen from above (from −y).
    """
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    if not (norm > 0).all():
        raise SourceError(f"expected unit quaternions, got a zero one at pose {int(np.argmin(norm[:, 0]))}")
    x, y, z, w = (q / norm).T
    if plane == "xy":
        return np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))
    return np.arctan2(1 - 2 * (x * x + y * y), 2 * (x * z + w * y))


def project(xyz: np.ndarray, plane: str) -> np.ndarray:
    """(n, 3) positions → (n, 2) on the ground plane: (x, y) for ``xy``, (x, z) for ``xz`` (m)."""
    return np.ascontiguousarray(xyz[:, [0, 1]] if plane == "xy" else xyz[:, [0, 2]], dtype=np.float64)
