"""The dataset fields of imported windows, by the identities of datasets/FORMAT.md.

Clean fields come from the pose source, ``odom_*`` fields from the odometry source. ``action`` and ``cmd_ang``
(the simulator's steering commands) have no counterpart in a log: they are absent, listed in the manifest's
``absent_fields``.
"""

from __future__ import annotations

import numpy as np

from trajgen.dataset.schema import CORE_FIELDS, NOISE_FIELDS
from trajgen.odometry import pose_fields, wrap_angle

#: Fields a log cannot give.
ABSENT_FIELDS = ("action", "cmd_ang")


def field_specs(*, odom: bool) -> dict[str, dict]:
    """Field name → ``{"dtype", "shape"}`` of an imported dataset (the manifest's ``fields``)."""
    fields = [f for f in CORE_FIELDS if f[0] not in ABSENT_FIELDS] + (list(NOISE_FIELDS) if odom else [])
    return {name: {"dtype": dtype, "shape": list(shape)} for name, dtype, shape in fields}


def align_odometry(pos: np.ndarray, hd: np.ndarray, opos: np.ndarray, ohd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The odometry poses of each window moved rigidly so that its first pose is the pose source's first pose.

    Odometry lives in its own frame (``odom``), which drifts from the world; as in the simulated datasets, the
    ``odom_*`` trajectory of a window starts at ``init_pos``/``init_hd`` and dead-reckons from there.

    Parameters
    ----------
    pos, hd : (n, T+1, 2) and (n, T+1), m and rad: the pose source's windows
    opos, ohd : the odometry's windows, same shapes

    Returns
    -------
    (n, T+1, 2) and (n, T+1): the odometry in the world frame of each window's start
    """
    turn = hd[:, :1] - ohd[:, :1]  # (n, 1)
    c, s = np.cos(turn), np.sin(turn)
    d = opos - opos[:, :1]
    moved = np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], axis=-1)
    return pos[:, :1] + moved, wrap_angle(ohd + turn)


def window_fields(pos: np.ndarray, hd: np.ndarray, dt: float, *, first_id: int = 0,
                  odom_pos: np.ndarray | None = None, odom_hd: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The fields (FORMAT.md) of windows of poses ``pos`` (n, T+1, 2) m and ``hd`` (n, T+1) rad.

    ``lin_vel`` is the step length over ``dt``, negative when the step points backwards from the mean heading of
    the step; ``ang_vel = wrap(Δhd)/dt``; ``ego_vel = [lin_vel, sin(ang_vel·dt), cos(ang_vel·dt)]``; the same for
    the ``odom_*`` fields from ``odom_pos``/``odom_hd`` (aligned first, :func:`align_odometry`).
    """
    out: dict[str, np.ndarray] = {"traj_id": np.arange(first_id, first_id + len(pos), dtype=np.int64)}
    out.update(pose_fields(pos, hd, dt))
    if odom_pos is not None and odom_hd is not None:
        odom = pose_fields(*align_odometry(pos, hd, odom_pos, odom_hd), dt)
        out.update({f"odom_{k}": odom[v] for k, v in (("pos", "target_pos"), ("hd", "target_hd"),
                                                       ("lin_vel", "lin_vel"), ("ang_vel", "ang_vel"),
                                                       ("ego_vel", "ego_vel"))})
    return out
