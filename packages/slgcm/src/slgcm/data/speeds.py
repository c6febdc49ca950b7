"""The speeds a network reads, summarised: recorded from the training split into the checkpoint, and compared with
the data an exported or evaluated network is run on (issue 17: speeds far outside the training distribution).

Speeds are taken from the velocity field the network reads (``ego_vel``, or ``data.velocity_field`` such as
``odom_ego_vel``), not from ``lin_vel`` / ``ang_vel``, so that any dataset the network can run on can be
compared: ``|v| = |ego_vel[..., 0]|`` (m/s) and ``|ω| = |atan2(ego_vel[..., 1], ego_vel[..., 2])| / dt`` (rad/s),
which equal ``|lin_vel|`` and ``|ang_vel|`` by the identities of ``datasets/FORMAT.md`` (while ``|ω|·dt < π``).
"""

from __future__ import annotations

import numpy as np

from slgcm.data.manifest import Manifest
from slgcm.data.shards import iter_shard_blocks

__all__ = ["SPEED_KEYS", "MAX_FRACTION_ABOVE", "ABOVE_MAX_FACTOR", "MEDIAN_FACTOR", "step_speeds", "summarise",
           "speed_profile", "speed_warning"]

#: The two speeds summarised: name in the record, unit, and what it is.
SPEED_KEYS = (("lin_vel_abs", "m/s", "|lin_vel|"), ("ang_vel_abs", "rad/s", "|ang_vel|"))
#: A warning when more than this fraction of the data's steps exceed ``ABOVE_MAX_FACTOR`` times the training max ...
MAX_FRACTION_ABOVE = 0.01
ABOVE_MAX_FACTOR = 1.2
#: ... or when the data's median speed is more than this factor above or below the training median.
MEDIAN_FACTOR = 2.0
#: Shards of the training split sampled at training time, and trajectories read at most from each.
PROFILE_SHARDS = 4
PROFILE_ROWS = 1000


def step_speeds(ego_vel: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Absolute forward speed and yaw rate of every step.

    Parameters
    ----------
    ego_vel : numpy.ndarray of shape (n, T, 3)
        ``[lin_vel, sin(ang_vel·dt), cos(ang_vel·dt)]`` (``datasets/FORMAT.md``).
    dt : float
        Step duration (s).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray), each of shape (n·T,) float64
        ``|v|`` (m/s) and ``|ω|`` (rad/s).
    """
    e = np.asarray(ego_vel, dtype=np.float64).reshape(-1, 3)
    return np.abs(e[:, 0]), np.abs(np.arctan2(e[:, 1], e[:, 2])) / float(dt)


def summarise(lin: np.ndarray, ang: np.ndarray) -> dict:
    """The record of a speed sample: for ``lin_vel_abs`` (m/s) and ``ang_vel_abs`` (rad/s) the 1st, 50th and 99th
    percentiles and the maximum, and ``n_steps``, the steps it was computed from. JSON-ready (floats)."""
    out: dict = {"n_steps": int(len(lin))}
    for (key, _, _), x in zip(SPEED_KEYS, (lin, ang), strict=True):
        p01, p50, p99 = np.percentile(x, [1, 50, 99]) if len(x) else (0.0, 0.0, 0.0)
        out[key] = {"p01": float(p01), "p50": float(p50), "p99": float(p99), "max": float(x.max()) if len(x) else 0.0}
    return out


def speed_profile(manifest: Manifest, split: str = "train", velocity_field: str = "ego_vel", *,
                  verify: bool = True) -> dict:
    """The speed record of a split, from a cheap sample: the first ``PROFILE_ROWS`` trajectories of up to
    ``PROFILE_SHARDS`` shards spread evenly over the split (the first and the last included).

    What ``slgcm-train`` stores in the checkpoint as ``config["dataset"]["speeds"]`` (:func:`summarise`, plus
    ``velocity_field`` and ``shards_sampled``). With ``verify`` (training's ``data.verify``) each sampled shard's
    sha256 is checked first, so a damaged shard is reported as such; its values are checked as always.
    """
    shards = manifest.split_shards(split)
    picks = sorted({round(i * (len(shards) - 1) / max(1, PROFILE_SHARDS - 1)) for i in range(PROFILE_SHARDS)})
    lin, ang = [], []
    for i in picks:
        for block in iter_shard_blocks(manifest, shards[i], (velocity_field,), PROFILE_ROWS, verify=verify):
            v, w = step_speeds(block[velocity_field], manifest.dt)
            lin.append(v)
            ang.append(w)
            break  # the first block of each shard is the sample
    record = summarise(np.concatenate(lin) if lin else np.zeros(0), np.concatenate(ang) if ang else np.zeros(0))
    record.update(velocity_field=velocity_field, shards_sampled=len(picks))
    return record


def speed_warning(record: dict | None, lin: np.ndarray, ang: np.ndarray) -> str | None:
    """A one-line warning when the data's speeds lie far outside the training record, else None.

    It fires when more than ``MAX_FRACTION_ABOVE`` (1 %) of the steps exceed ``ABOVE_MAX_FACTOR`` (1.2) times the
    training maximum, or when the median differs from the training median by more than ``MEDIAN_FACTOR`` (2×)
    either way, for ``|lin_vel|`` or ``|ang_vel|``. A checkpoint without the record (trained before it was kept)
    gives None.

    Parameters
    ----------
    record : dict or None
        :func:`summarise` of the training data (``config["dataset"]["speeds"]``).
    lin, ang : numpy.ndarray of shape (m,)
        The data's ``|v|`` (m/s) and ``|ω|`` (rad/s) per step (:func:`step_speeds`).
    """
    if not isinstance(record, dict) or not len(lin):
        return None
    notes = []
    for (key, unit, name), x in zip(SPEED_KEYS, (lin, ang), strict=True):
        trained = record.get(key)
        if not isinstance(trained, dict):
            continue
        top, med = float(trained.get("max", 0.0)), float(trained.get("p50", 0.0))
        above = float(np.mean(x > ABOVE_MAX_FACTOR * top))
        if top > 0 and above > MAX_FRACTION_ABOVE:
            notes.append(f"{100 * above:.1f} % of the steps exceed {ABOVE_MAX_FACTOR:g}× the training maximum "
                         f"{name} {top:.3g} {unit}")
        data_med = float(np.median(x))
        if med > 0 and not (1 / MEDIAN_FACTOR <= data_med / med <= MEDIAN_FACTOR):
            notes.append(f"the median {name} {data_med:.3g} {unit} is {data_med / med:.2f}× the training median "
                         f"{med:.3g} {unit}")
    if not notes:
        return None
    return ("speeds outside the training distribution: " + "; ".join(notes)
            + "; the network integrates what it was trained on, so expect larger decoding errors")
