"""Hand-made planner inputs on the built-in maps (shared by the planner tests)."""
from __future__ import annotations

import numpy as np

from ffjax.interface import WorldView
from ffjax.predict import Prediction
from ffjax.sim import Episode, make_episode
from ffjax.world import CartesianState, paper_setup, project

DT, STEPS = 0.2, 61


def straight_prediction(poses, speeds, sizes=None, ids=None) -> Prediction:
    """Constant-velocity, one-mode prediction of obstacles at ``poses`` [(x, y, yaw)] with ``speeds``."""
    t = DT * np.arange(STEPS)
    poses = np.asarray(poses, float).reshape(-1, 3)
    v = np.asarray(speeds, float)
    m = len(poses)
    xy = np.stack([poses[:, :1] + v[:, None] * np.cos(poses[:, 2:3]) * t,
                   poses[:, 1:2] + v[:, None] * np.sin(poses[:, 2:3]) * t], -1)[:, None]
    yaw = np.broadcast_to(poses[:, None, 2:3], (m, 1, STEPS))
    sizes = np.asarray(sizes if sizes is not None else [(4.5, 1.9)] * m, float).reshape(m, 2)
    return Prediction(t, xy, yaw, np.ones((m, 1)), sizes[:, 0], sizes[:, 1],
                      np.arange(m) if ids is None else np.asarray(ids))


def view_of(name: str, speed: float, *, s_offset: float = 0.0) -> tuple[WorldView, Episode]:
    """The ego at the paper's start (moved ``s_offset`` m along the route) of set-up ``name``."""
    setup = paper_setup(name)
    episode = make_episode(setup, 0)
    lanes = episode.lanes
    s0, _ = project(lanes.path, *setup.ego_start[:2])
    x, y, theta, kappa, _ = lanes.path.interpolate(float(s0) + s_offset)
    ego = CartesianState(float(x), float(y), float(theta), speed, 0.0, float(kappa))
    view = WorldView(time=0.0, ego=ego, lanes=lanes, conflict_s=episode.conflict_s, v_desired=episode.v_desired,
                     distance_to_intersection=_distance(episode, float(s0) + s_offset), goal=setup.goal,
                     scenario=setup.loaded)
    return view, episode


def _distance(episode, s):
    from ffjax.world import distance_to_intersection
    return distance_to_intersection(episode.setup.loaded.scenario.lanelet_network, episode.lanes.path, s)


def lane_pose(lanes, s: float, lane: str = "init"):
    """(x, y, yaw) at arclength ``s`` of the route lane or of its left neighbour."""
    path = lanes.path if lane == "init" else lanes.left
    if lane != "init":
        x0, y0, _, _, _ = lanes.path.interpolate(s)
        s = float(project(path, x0, y0)[0])
    x, y, theta, _, _ = path.interpolate(s)
    return float(x), float(y), float(theta)
