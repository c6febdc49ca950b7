"""The trained network online: its state carried from step to step, with no reset, on one robot's velocities."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from gridnav.errors import GridnavError
from gridnav.stepfile import load_step_function

__all__ = ["Estimate", "OnlineNetwork", "network_input"]


@dataclass(frozen=True)
class Estimate:
    """What the network says after one step.

    Attributes
    ----------
    position : numpy.ndarray of shape (2,), metres
        Decoded position: the mean of the centres of the k most active place cells.
    heading : float
        Decoded heading (rad), in (−π, π].
    g : numpy.ndarray of shape (U,)
        The linear layer's activity g_t (the grid code), float32.
    """

    position: np.ndarray
    heading: float
    g: np.ndarray


def network_input(ego_vel: np.ndarray, velocity_input: str, heading: float | None = None) -> np.ndarray:
    """One step's network input from the egocentric velocity ``[v (m/s), sin ω·dt, cos ω·dt]``.

    Parameters
    ----------
    ego_vel : numpy.ndarray of shape (3,)
    velocity_input : {"egocentric", "allocentric", "egocentric+heading"}
    heading : float or None
        θ, the heading over the step (rad), as a compass gives it: needed by the two other inputs.

    Returns
    -------
    numpy.ndarray of shape (D,) float32
        D = 3: ``ego_vel``; 2: ``[v cos θ, v sin θ]``; 5: ``[*ego_vel, cos θ, sin θ]``.
    """
    ego = np.asarray(ego_vel, dtype=np.float32).reshape(-1)
    if ego.shape != (3,):
        raise GridnavError(f"expected an egocentric velocity of 3 values [v, sin w*dt, cos w*dt], got shape "
                           f"{np.shape(ego_vel)}")
    if velocity_input == "egocentric":
        return ego
    if heading is None:
        raise GridnavError(f"expected a heading for a network with velocity input {velocity_input!r}, got none; "
                           "pass step(ego_vel, heading=...)")
    cs = np.array([np.cos(heading), np.sin(heading)])
    if velocity_input == "allocentric":
        return (float(ego[0]) * cs).astype(np.float32)
    return np.concatenate([ego, cs.astype(np.float32)])


class OnlineNetwork:
    """A step-function file run one step at a time; the LSTM state is held between calls.

    Parameters
    ----------
    path : path
        The file ``slgcm-export CKPT --step-function OUT.pt`` wrote.

    Examples
    --------
    >>> net = OnlineNetwork("step.pt")                       # doctest: +SKIP
    >>> net.reset([0.0, 0.0], 0.0)                           # doctest: +SKIP
    >>> est = net.step([0.5, 0.0, 1.0])                      # doctest: +SKIP
    """

    def __init__(self, path: str | Path):
        self.module, self.meta = load_step_function(path)
        self._state: tuple[torch.Tensor, torch.Tensor] | None = None
        self.steps = 0  # since the last reset
        self.total_steps = 0  # since loading (what a benchmark counts)

    @torch.no_grad()
    def reset(self, position, heading: float) -> None:
        """Start from a known pose: ``position`` (2,) m and ``heading`` rad (the network's t = 0 codes)."""
        pos = torch.as_tensor(np.asarray(position, dtype=np.float32).reshape(1, 2))
        hd = torch.as_tensor(np.asarray([heading], dtype=np.float32))
        self._state = self.module.initial_state(pos, hd)
        self.steps = 0

    @torch.no_grad()
    def step(self, ego_vel, heading: float | None = None) -> Estimate:
        """Advance one step on the egocentric velocity ``[v (m/s), sin ω·dt, cos ω·dt]`` (3,).

        ``heading`` (rad) is needed only by networks trained with another velocity input (:func:`network_input`).
        """
        if self._state is None:
            raise GridnavError("expected reset(position, heading) before step(), got a step with no start pose")
        x = torch.as_tensor(network_input(np.asarray(ego_vel), self.meta.velocity_input, heading)).reshape(1, -1)
        h, c, g, pos, hd = self.module.step(self._state[0], self._state[1], x)
        self._state = (h, c)
        self.steps += 1
        self.total_steps += 1
        return Estimate(pos[0].numpy().astype(np.float64), float(hd[0]), g[0].numpy().copy())

    def snapshot(self) -> tuple[torch.Tensor, torch.Tensor, int]:
        """The state to come back to with :meth:`restore` (each homing run starts from the same outbound end)."""
        if self._state is None:
            raise GridnavError("expected reset(position, heading) first, got no state")
        return self._state[0].clone(), self._state[1].clone(), self.steps

    def restore(self, snapshot: tuple[torch.Tensor, torch.Tensor, int]) -> None:
        """Go back to a :meth:`snapshot`."""
        self._state = (snapshot[0].clone(), snapshot[1].clone())
        self.steps = snapshot[2]

    @torch.no_grad()
    def decode(self, g) -> tuple[np.ndarray, float]:
        """Position (2,) m and heading (rad) the network reads from a (possibly lesioned) grid code g (U,)."""
        pos, hd = self.module.decode(torch.as_tensor(np.asarray(g, dtype=np.float32)).reshape(1, -1))
        return pos[0].numpy().astype(np.float64), float(hd[0])

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The LSTM state ``(h, c)``, each (hidden,), after the last step."""
        if self._state is None:
            raise GridnavError("expected reset(position, heading) first, got no state")
        return self._state[0][0].numpy().copy(), self._state[1][0].numpy().copy()
