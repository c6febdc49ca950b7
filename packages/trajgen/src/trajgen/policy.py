"""The motion policy: uniformly random steering with a minimal, last-moment wall override.

Random steering keeps the interior an unbiased walk. The override acts only when the next step would enter a
band of width ``margin_m`` along the walls, and then picks the action whose short kinematic look-ahead stays
farthest from the walls. Avoiding walls earlier (repulsion, long look-ahead) or slowing near them biases the
occupancy; measured coverage figures are in docs/trajgen.md.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from trajgen.config import N_ACTIONS, ArenaConfig, PolicyConfig, action_to_cmd_ang

_ACTIONS = np.arange(N_ACTIONS)
_CMDS = action_to_cmd_ang(_ACTIONS)  # (7,) rad/s


def wall_distance(x: np.ndarray, y: np.ndarray, half_m: float) -> np.ndarray:
    """Distance (m) from the point(s) (``x``, ``y``) to the nearest wall of the square [−half_m, half_m]²."""
    return half_m - np.maximum(np.abs(x), np.abs(y))


class WallAvoidingRandomPolicy:
    """Uniform random choice among the 7 steering actions, overridden near walls.

    Parameters
    ----------
    config : PolicyConfig
        Override margin (m), look-ahead length (steps) and the yaw gain assumed by the prediction.
    arena : ArenaConfig
        The arena the robot drives in. Distances to its walls come from the same polygons that the physics
        backend builds its bodies from (:mod:`trajgen.arena`), so both backends see one arena: exactly in the
        plain square, from a table of the exact values elsewhere.
    speed_mps : float
        Forward speed used by the prediction (m/s).
    dt_s : float
        Control period (s).

    Notes
    -----
    The policy is a pure function of the state and of the proposals it is given: the random draws are made by
    the caller (:meth:`propose`), one row per trajectory, so that every backend consumes identical randomness
    for the same seed. Vectorised over any number of robots.
    """

    def __init__(
        self,
        config: PolicyConfig,
        arena: ArenaConfig,
        *,
        speed_mps: float,
        dt_s: float,
    ):
        self.config = config
        self.arena = arena
        self.speed_mps = speed_mps
        self.dt_s = dt_s
        self._offset_cache: dict[int, np.ndarray] = {}
        if arena.is_plain_square:
            half = arena.half_m
            self._room: Callable[[np.ndarray], np.ndarray] = lambda z: wall_distance(z.real, z.imag, half)
            self._danger: Callable[[np.ndarray], np.ndarray] = lambda z: self._room(z) < config.margin_m
        else:
            from trajgen.arena import walls_of

            # the signed distance to the nearest wall face, walls and obstacles alike, read from a table of the
            # exact values (to about a centimetre; see ArenaGeometry.table_clearance)
            geometry = walls_of(arena)
            self._room = geometry.table_clearance
            self._danger = lambda z: geometry.table_clearance(z) < config.margin_m

    @staticmethod
    def propose(rng: np.random.Generator, n: int, n_steps: int) -> np.ndarray:
        """Uniform proposals (n, n_steps) int8 in {0 … 6}, drawn from ``rng``."""
        return rng.integers(0, N_ACTIONS, size=(n, n_steps), dtype=np.int8)

    def _offsets(self, steps: int) -> np.ndarray:
        """Displacements (7, steps) complex, metres, after 1 … ``steps`` steps of each action, heading 0.

        Holding action a for j steps from heading h moves the robot by e^{ih}·D[a, j−1] (arc chords at the
        mid-step headings), so the look-ahead needs no trigonometry per robot.
        """
        if steps not in self._offset_cache:
            turn = _CMDS * self.dt_s * self.config.yaw_gain  # (7,) rad per step
            i = np.arange(steps)
            chord = self.speed_mps * self.dt_s * np.sinc(turn / (2 * np.pi))  # exact arc chord, as the kinematic model
            chords = chord[:, None] * np.exp(1j * (i[None, :] + 0.5) * turn[:, None])
            self._offset_cache[steps] = np.cumsum(chords, axis=1)
        return self._offset_cache[steps]

    def _clearance(self, z: np.ndarray, u: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """Look-ahead score (…) of positions z + u·offsets (…, steps), z and u complex (x + iy, e^{ih})."""
        p = z[..., None] + u[..., None] * offsets
        d = self._room(p)
        # The worst point of the look-ahead decides; where it ties (a corner, a wall dead ahead), prefer the
        # action that ends farther out, which is what gets a robot out of a corner.
        return d.min(axis=-1) + 0.25 * d[..., -1]

    def choose(
        self, z: np.ndarray, u: np.ndarray, proposal: np.ndarray, queued: Iterable[np.ndarray] = ()
    ) -> np.ndarray:
        """Actions (n,) int8 for robots at z = x + iy (n,) complex, m, with unit headings u = e^{ih} (n,).

        ``queued`` lists the (n,) actions that actuation latency will still apply before the one chosen now
        takes effect; the override decides from the pose predicted after them, or it would act too late.
        """
        queued = tuple(queued)
        if queued:
            step = self._offsets(1)[:, 0]
            rotate = np.exp(1j * _CMDS * self.dt_s * self.config.yaw_gain)
            for a in queued:
                z = z + u * step[a]
                u = u * rotate[a]
        nxt = z + u * self._offsets(1)[proposal, 0]
        danger = self._danger(nxt)
        if not danger.any():
            return proposal
        idx = np.flatnonzero(danger)
        # (k, 7): score of every action for the robots in danger
        score = self._clearance(z[idx, None], u[idx, None], self._offsets(self.config.lookahead_steps)[None])
        out = proposal.copy()
        out[idx] = np.argmax(score, axis=1).astype(np.int8)
        return out

    def __call__(
        self, pos: np.ndarray, hd: np.ndarray, proposal: np.ndarray, queued: Iterable[np.ndarray] = ()
    ) -> np.ndarray:
        """Actions (n,) int8 for robots at ``pos`` (n, 2) m with heading ``hd`` (n,) rad, given proposals (n,)."""
        pos = np.asarray(pos, dtype=np.float64)
        z, u = pos[:, 0] + 1j * pos[:, 1], np.exp(1j * np.asarray(hd))
        return self.choose(z, u, np.asarray(proposal, np.int8), queued)
