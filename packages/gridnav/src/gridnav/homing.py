"""One homing trial: outbound exploration with the network online, then one closed-loop return per estimator.

A trial (the same for every network, noise level and estimator, given its seed):

1. A home pose is drawn over the free area; the environment, the network(s) and dead reckoning start there.
2. The robot explores for ``outbound_m`` of path (the :class:`~gridnav.drive.Explorer` drives on the true pose);
   after the first step every estimator stores its goal memory: the true position (the home), the decoded
   position and grid code g* of the network, the untrained network's decoded position and the dead-reckoned
   position. The fake-goal probe stores them at a later step, away from home, instead.
3. From the same outbound end (the environment replayed to it, the network states restored), each estimator
   homes: it steers toward its goal vector until that vector is shorter than ``arrive_radius_m``, or gives up
   after ``max_steps``.

Every network runs on the robot's odometry velocities, noisy when the condition's noise scale is above 0.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import gymnasium
import numpy as np

from gridnav.arena import Arena
from gridnav.drive import Exploration, Explorer, Homing, check_commands, steer
from gridnav.env import ego_velocity, observed_velocity
from gridnav.errors import EnvError, GridnavError
from gridnav.estimators import DeadReckoner, vector_error
from gridnav.online import OnlineNetwork
from gridnav.params import DeadReckoning
from gridnav.readout import Readout

__all__ = ["Kit", "Trial", "run_trial", "PROBES", "probe_estimators"]

#: Probe conditions: none, a goal memory taken elsewhere, and lesions of g (docs/gridnav.md, "Probes").
PROBES = ("none", "fake_goal", "lesion_top", "lesion_random")
SUCCESS_M = (0.5, 1.0)


#: What the network estimators steer by: ``network``, their decoded heading; ``odometry``, the dead-reckoned
#: heading (their goal vector still the network's); ``auto``, the odometry's for a network given its heading
#: (allocentric input, whose heading readout is not needed and may be untrained), the network's otherwise.
STEER_HEADINGS = ("auto", "network", "odometry")


def steering_by_odometry(steer_heading: str, velocity_input: str) -> bool:
    """Whether the network estimators steer by the odometry's heading (:data:`STEER_HEADINGS`)."""
    if steer_heading not in STEER_HEADINGS:
        raise GridnavError(f"expected a steering heading among {', '.join(STEER_HEADINGS)}, got {steer_heading!r}")
    return steer_heading == "odometry" or steer_heading == "auto" and velocity_input != "egocentric"


def probe_estimators(probe: str) -> tuple[str, ...]:
    """The estimators a probe condition runs: lesions touch only those that read g."""
    if probe == "none":
        return ("oracle", "odometry", "place", "readout", "untrained")
    if probe == "fake_goal":
        return ("oracle", "odometry", "place", "readout")
    return ("place", "readout")


@dataclass
class Kit:
    """Everything that homes with one network: the networks online, the readout, the lesion masks."""

    net: OnlineNetwork
    untrained: OnlineNetwork | None = None
    readout: Readout | None = None
    masks: dict[str, np.ndarray] = field(default_factory=dict)  # probe -> (U,) float32 of 0/1


@dataclass(frozen=True)
class Trial:
    """One trial's settings: which trial, how far out, which probe, and the rules of driving."""

    index: int
    seed: int
    outbound_m: float
    probe: str
    estimators: tuple[str, ...]
    speed_mps: float
    dt_s: float
    exploration: Exploration = Exploration()
    homing: Homing = Homing()
    copy_env: bool = False  # fork the outbound's end by copy.deepcopy (the kinematic backend) instead of a replay
    steer_heading: str = "auto"  # the network estimators' heading: "network", "odometry", or "auto" (see STEER_HEADINGS)


class _Memory:
    """An estimator's view at one moment: the quantities goal vectors are differences of."""

    def __init__(self, true_pos, true_hd, dr: DeadReckoner, est, est_u, mask, given_heading: bool):
        self.true_pos, self.true_hd = np.array(true_pos, dtype=np.float64), float(true_hd)
        self.dr_pos, self.dr_hd = dr.pos.copy(), dr.hd
        self.g = est.g if mask is None else est.g * mask
        # a network told its heading (allocentric input) steers by that heading, the odometry's
        self.dec_pos, self.dec_hd = est.position, dr.hd if given_heading else est.heading
        self.u_pos: np.ndarray | None = est_u.position if est_u is not None else None
        self.u_hd: float | None = (dr.hd if given_heading else est_u.heading) if est_u is not None else None


def _lesioned(kit: Kit, est, mask):
    if mask is None:
        return est
    pos, hd = kit.net.decode(est.g * mask)
    return type(est)(pos, hd, est.g)


def _vector(name: str, now: _Memory, goal: _Memory, kit: Kit) -> tuple[np.ndarray, float]:
    """Goal vector (2,) m and heading estimate (rad) of estimator ``name``."""
    if name == "oracle":
        return goal.true_pos - now.true_pos, now.true_hd
    if name == "odometry":
        return goal.dr_pos - now.dr_pos, now.dr_hd
    if name == "place":
        return goal.dec_pos - now.dec_pos, now.dec_hd
    if name == "readout":
        assert kit.readout is not None
        return kit.readout.vector(now.g, goal.g), now.dec_hd
    if name == "untrained":
        assert goal.u_pos is not None and now.u_pos is not None and now.u_hd is not None
        return goal.u_pos - now.u_pos, now.u_hd
    raise ValueError(name)


def _path_length(path: np.ndarray) -> float:
    """Length (m) of a polyline of positions (n, 2) m."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _pose(obs) -> tuple[np.ndarray, float]:
    return obs["position"].astype(np.float64), float(obs["heading"][0])


def _replay(env: gymnasium.Env, seed: int, position, heading: float, actions: list[int]) -> dict:
    obs, _ = env.reset(seed=seed, options={"position": position, "heading": heading})
    for a in actions:
        obs, *_ = env.step(a)
    return obs


def run_trial(trial: Trial, kit: Kit, arena: Arena, env: gymnasium.Env,
              home_env: gymnasium.Env) -> tuple[list[dict], dict]:
    """Run one trial; return one row per estimator and the paths (true positions) it drove.

    Parameters
    ----------
    trial : Trial
    kit : Kit
    arena : Arena
        The free area the explorer keeps to and homes are drawn in.
    env, home_env : gymnasium.Env
        Two environments of the same id and config: the outbound runs in ``env``; each estimator's return in
        ``home_env``, reset with the outbound's seed and replayed to its end (the environment is deterministic).

    Returns
    -------
    rows : list of dict
        One per estimator: the columns of docs/gridnav.md, "The table".
    paths : dict
        ``"outbound"`` (n_out + 1, 2) m and each estimator's return path (n, 2) m, true positions.
    """
    rng = np.random.default_rng(np.random.SeedSequence(trial.seed, spawn_key=(trial.index,)))
    start = arena.draw_point(rng, trial.exploration.home_clearance_m)
    hd0 = float(rng.uniform(-np.pi, np.pi))
    env_seed = int(rng.integers(2**31 - 1))
    explorer = Explorer(arena, trial.speed_mps, trial.dt_s, trial.exploration, rng)
    dr_params = DeadReckoning(trial.dt_s)
    mask = kit.masks.get(trial.probe)
    step_m = trial.speed_mps * trial.dt_s
    n_out = int(np.ceil(trial.outbound_m / step_m - 1e-9)) + 1  # step 1 is the home visit
    untrained = kit.untrained if "untrained" in trial.estimators else None  # run only when its estimator is
    given = steering_by_odometry(trial.steer_heading, kit.net.meta.velocity_input)
    # the fake goal: a step from the second half of the outbound (drawn now, so the draws do not depend on the path)
    fake_k = int(rng.integers(n_out // 2, max(n_out // 2 + 1, n_out - n_out // 8)))

    obs, _ = env.reset(seed=env_seed, options={"position": start, "heading": hd0})
    kit.net.reset(start, hd0)
    if untrained is not None:
        untrained.reset(start, hd0)
    dr = DeadReckoner(start, hd0, dr_params)
    actions: list[int] = []
    outbound = [start]
    home = fake = None
    est = est_u = None
    for k in range(n_out):
        a = explorer.act(*_pose(obs))
        obs, _, _, _, info = env.step(a)
        if k == 0:
            check_commands(a, info)
        actions.append(a)
        v, w = observed_velocity(obs, odometry=True)
        ego = ego_velocity(v, w, trial.dt_s)
        dr.step(v, w)  # first: dr.hd is then the heading over this step, what an allocentric network is given
        est = _lesioned(kit, kit.net.step(ego, heading=dr.hd), mask)
        est_u = untrained.step(ego, heading=dr.hd) if untrained is not None else None
        outbound.append(_pose(obs)[0])
        if k == 0:
            home = _Memory(*_pose(obs), dr, est, est_u, mask, given)
        if k == fake_k:
            fake = _Memory(*_pose(obs), dr, est, est_u, mask, given)
    assert home is not None and fake is not None and est is not None
    goal = fake if trial.probe == "fake_goal" else home
    end_obs = obs
    snap = kit.net.snapshot()
    snap_u = untrained.snapshot() if untrained is not None else None
    dr_end = dr.copy()
    out_path = np.asarray(outbound)
    base = {"trial": trial.index, "trial_seed": trial.seed, "probe": trial.probe, "outbound_m": trial.outbound_m,
            "outbound_path_m": _path_length(out_path),
            "home_x": float(home.true_pos[0]), "home_y": float(home.true_pos[1]),
            "goal_x": float(goal.true_pos[0]), "goal_y": float(goal.true_pos[1]),
            "start_x": float(end_obs["position"][0]), "start_y": float(end_obs["position"][1])}

    rows, paths = [], {"outbound": out_path}
    for name in trial.estimators:
        if name == "readout" and kit.readout is None or name == "untrained" and untrained is None:
            continue
        kit.net.restore(snap)
        if untrained is not None and snap_u is not None:
            untrained.restore(snap_u)
        dr_h = dr_end.copy()
        if trial.copy_env:
            home_env = copy.deepcopy(env)
            obs = end_obs
        else:
            obs = _replay(home_env, env_seed, start, hd0, actions)
            if not np.array_equal(obs["position"], end_obs["position"]):
                raise EnvError(f"expected {type(env.unwrapped).__name__} to replay the outbound exactly from its seed, "
                               f"got {obs['position']} against {end_obs['position']}; use a deterministic environment")
        e, eu = est, est_u
        now = _Memory(*_pose(obs), dr_h, e, eu, mask, given)
        vec0, _ = _vector(name, now, goal, kit)
        truth0 = goal.true_pos - now.true_pos
        dist, angle, length = vector_error(vec0, truth0)
        path = [now.true_pos]
        arrived = False
        steps = 0
        for steps in range(trial.homing.max_steps + 1):
            vec, hd_est = _vector(name, now, goal, kit)
            if np.hypot(*vec) < trial.homing.arrive_radius_m:
                arrived = True
                break
            if steps == trial.homing.max_steps:
                break
            obs, *_ = home_env.step(steer(vec, hd_est, trial.dt_s))
            v, w = observed_velocity(obs, odometry=True)
            dr_h.step(v, w)
            if name in ("place", "readout"):
                e = _lesioned(kit, kit.net.step(ego_velocity(v, w, trial.dt_s), heading=dr_h.hd), mask)
            elif name == "untrained" and untrained is not None:
                eu = untrained.step(ego_velocity(v, w, trial.dt_s), heading=dr_h.hd)
            now = _Memory(*_pose(obs), dr_h, e, eu, mask, given)
            path.append(now.true_pos)
        path_arr = np.asarray(path)
        driven = _path_length(path_arr)
        final = float(np.linalg.norm(goal.true_pos - now.true_pos))
        shortest = float(np.linalg.norm(truth0))
        success = final <= SUCCESS_M[1]
        rows.append({**base, "estimator": name,
                     "true_vector_m": shortest, "vector_error_m": float(dist), "angle_error_rad": float(angle),
                     "length_error_m": float(length), "final_distance_m": final,
                     "distance_to_home_m": float(np.linalg.norm(home.true_pos - now.true_pos)),
                     "success_0_5m": final <= SUCCESS_M[0], "success_1m": success,
                     "homing_path_m": driven, "spl": float(success * shortest / max(driven, shortest, 1e-12)),
                     "homing_steps": int(steps), "arrived": arrived})
        paths[name] = path_arr
    return rows, paths
