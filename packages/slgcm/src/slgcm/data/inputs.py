"""What the network reads: training windows cut from whole trajectories, and the velocity-input transform.

Both act on the arrays a shard reader returns (``datasets/FORMAT.md``) and need no regenerated dataset.

Windows (``data.window_steps=K``)
    A window of K steps starting at step s of a T-step trajectory has the initial pose of the step before it
    (``init_pos = target_pos[s - 1]``, ``init_hd = target_hd[s - 1]``; the trajectory's own ``init_pos`` and
    ``init_hd`` when s = 0), the velocities ``ego_vel[s : s + K]`` and the targets ``target_pos[s : s + K]`` and
    ``target_hd[s : s + K]``. The starts are drawn uniformly from 0..T-K by :func:`window_starts`.

Velocity input (``data.velocity_input``)
    ``egocentric`` (default): the dataset's ``[v, sin(ω dt), cos(ω dt)]`` as stored, unchanged (3 inputs).
    ``allocentric``: ``[v cos θ, v sin θ]`` (2 inputs), m/s, with θ the recorded heading *over* step t, which is
    ``target_hd[t]`` (rad): the heading after the turn of step t, the direction the displacement of step t is taken
    in (FORMAT.md), as a compass or IMU gives it. A departure from Banino et al. 2018, whose network only gets
    self-motion (egocentric) input.
    ``egocentric+heading``: the egocentric 3-vector followed by ``[cos θ, sin θ]`` of the same θ (5 inputs).
    The result replaces ``ego_vel`` under the same key, so the training module and export read it as before.
"""

from __future__ import annotations

import numpy as np
import torch

from slgcm.errors import ConfigError

__all__ = ["VELOCITY_INPUTS", "check_velocity_input", "input_size", "velocity_inputs", "apply_velocity_input",
           "check_window_steps", "window_starts", "cut_windows", "tile_windows", "to_batch"]

#: Velocity-input modes and the network input size each gives.
VELOCITY_INPUTS = {"egocentric": 3, "allocentric": 2, "egocentric+heading": 5}

#: Fields a window is cut from (per trajectory: (2,), (), (T, 3), (T, 2), (T,)).
WINDOW_FIELDS = ("init_pos", "init_hd", "ego_vel", "target_pos", "target_hd")


def check_velocity_input(name) -> str:
    """``name`` if it is a known velocity-input mode.

    Raises
    ------
    ConfigError
        For anything else (one line).
    """
    if not isinstance(name, str) or name not in VELOCITY_INPUTS:
        raise ConfigError(f"expected data.velocity_input in {'/'.join(VELOCITY_INPUTS)}, got {name!r}; "
                          "set data.velocity_input=egocentric (the default) or another of these")
    return name


def input_size(name: str) -> int:
    """Network input size of a velocity-input mode: 3 (egocentric), 2 (allocentric) or 5 (egocentric+heading)."""
    return VELOCITY_INPUTS[check_velocity_input(name)]


def velocity_inputs(ego_vel: np.ndarray, heading: np.ndarray, name: str) -> np.ndarray:
    """The network input of each step.

    Parameters
    ----------
    ego_vel : numpy.ndarray of shape (..., T, 3)
        ``[v, sin(ω dt), cos(ω dt)]``: speed v (m/s) and the sine and cosine of the turn of the step.
    heading : numpy.ndarray of shape (..., T)
        θ, the heading over each step (rad): ``target_hd`` of that step.
    name : {"egocentric", "allocentric", "egocentric+heading"}

    Returns
    -------
    numpy.ndarray of shape (..., T, D) float32
        D = 3: ``ego_vel`` itself (the same object, untouched); D = 2: ``[v cos θ, v sin θ]`` (m/s);
        D = 5: ``[v, sin(ω dt), cos(ω dt), cos θ, sin θ]``.
    """
    check_velocity_input(name)
    if name == "egocentric":
        return ego_vel
    theta = np.asarray(heading, dtype=np.float64)[..., None]
    cs = np.concatenate([np.cos(theta), np.sin(theta)], axis=-1)
    if name == "allocentric":
        return (np.asarray(ego_vel[..., :1], dtype=np.float64) * cs).astype(np.float32)
    return np.concatenate([np.asarray(ego_vel, dtype=np.float32), cs.astype(np.float32)], axis=-1)


def apply_velocity_input(arrays: dict[str, np.ndarray], name: str) -> dict[str, np.ndarray]:
    """``arrays`` with ``ego_vel`` (n, T, 3) replaced by :func:`velocity_inputs` of it and ``target_hd`` (n, T).

    The same dict is returned unchanged for ``egocentric``; otherwise a new dict.
    """
    if check_velocity_input(name) == "egocentric":
        return arrays
    return {**arrays, "ego_vel": velocity_inputs(arrays["ego_vel"], arrays["target_hd"], name)}


def check_window_steps(window_steps, T: int, key: str = "data.window_steps") -> int | None:
    """``window_steps`` as an int in 1..T, or None (whole trajectories).

    Raises
    ------
    ConfigError
        For a non-integer, K < 1 or K > T (one line).
    """
    if window_steps is None:
        return None
    if isinstance(window_steps, bool) or not isinstance(window_steps, (int, np.integer)) \
            or not 1 <= int(window_steps) <= T:
        raise ConfigError(f"expected {key} to be a whole number of steps in 1..{T} (the dataset's T) or null, "
                          f"got {window_steps!r}; set {key}=K with 1 <= K <= {T}, or null for whole trajectories")
    return int(window_steps)


def window_starts(rng: np.random.Generator, n: int, T: int, window_steps: int) -> np.ndarray:
    """First steps of n windows, uniform on 0..T-K (K = ``window_steps``); (n,) int64."""
    return rng.integers(0, T - window_steps + 1, size=n, dtype=np.int64)


def cut_windows(arrays: dict[str, np.ndarray], starts: np.ndarray, window_steps: int) -> dict[str, np.ndarray]:
    """Cut one window of ``window_steps`` (K) steps from each trajectory.

    Parameters
    ----------
    arrays : dict of str to numpy.ndarray
        n trajectories of T steps: ``init_pos`` (n, 2) m, ``init_hd`` (n,) rad, ``ego_vel`` (n, T, 3) (or whatever
        per-step field sits under that key), ``target_pos`` (n, T, 2) m, ``target_hd`` (n, T) rad. Other keys with a
        leading T axis after n are cut too; keys of one value per trajectory are kept.
    starts : numpy.ndarray of shape (n,) int
        First step s of each window, in 0..T-K.
    window_steps : int
        K.

    Returns
    -------
    dict of str to numpy.ndarray
        The same keys: per-step fields (n, K, ...) = field[s : s + K]; ``init_pos`` and ``init_hd`` the pose after
        step s - 1 (``target_pos[s - 1]``, ``target_hd[s - 1]``), or the trajectory's own where s = 0.
    """
    starts = np.asarray(starts, dtype=np.int64)
    rows = np.arange(len(starts))
    steps = starts[:, None] + np.arange(window_steps)[None, :]
    T = arrays["target_hd"].shape[1]
    out: dict[str, np.ndarray] = {}
    for k, v in arrays.items():
        out[k] = v[rows[:, None], steps] if v.ndim >= 2 and v.shape[1] == T and k != "init_pos" else v
    prev = np.maximum(starts - 1, 0)
    first = starts == 0
    out["init_pos"] = np.where(first[:, None], arrays["init_pos"], arrays["target_pos"][rows, prev])
    out["init_hd"] = np.where(first, arrays["init_hd"], arrays["target_hd"][rows, prev])
    return out


def tile_windows(arrays: dict[str, np.ndarray], window_steps: int) -> dict[str, np.ndarray]:
    """Cut every trajectory into its consecutive windows of K steps: what ``slgcm-export --window-steps K`` scores.

    Parameters
    ----------
    arrays : dict of str to numpy.ndarray
        n trajectories of T steps, as for :func:`cut_windows`; ``traj_id`` (n,) is repeated per window.
    window_steps : int
        K, in 1..T (:func:`check_window_steps`); the last T mod K steps of each trajectory are dropped.

    Returns
    -------
    dict of str to numpy.ndarray
        n·(T // K) windows of K steps, trajectory by trajectory and in order along each (window j of trajectory i
        is row i·(T // K) + j and starts at step j·K), each with the initial pose of the step before it.
    """
    T = arrays["target_hd"].shape[1]
    per = T // window_steps
    n = len(arrays["target_hd"])
    starts = np.tile(np.arange(per, dtype=np.int64) * window_steps, n)
    repeated = {k: np.repeat(v, per, axis=0) for k, v in arrays.items()}
    return cut_windows(repeated, starts, window_steps)


def to_batch(arrays: dict[str, np.ndarray], velocity_field: str, velocity_input: str = "egocentric",
             starts: np.ndarray | None = None, window_steps: int | None = None) -> dict[str, torch.Tensor]:
    """Tensors of a batch: ``velocity_field`` served as ``ego_vel``, then cut into windows (when ``starts`` is
    given) and turned into the network input of ``velocity_input`` (:mod:`slgcm.data.inputs`)."""
    if velocity_field != "ego_vel":
        arrays = dict(arrays)
        arrays["ego_vel"] = arrays.pop(velocity_field)
    if starts is not None and window_steps is not None:
        arrays = cut_windows(arrays, starts, window_steps)
    arrays = apply_velocity_input(arrays, velocity_input)
    return {k: torch.from_numpy(np.ascontiguousarray(v, dtype=np.float32)) for k, v in arrays.items()}
