"""Randomized episodes of the paper's set-ups, drawn with an explicit seed.

``make_episode(setup, seed)`` draws the ego's initial speed and every obstacle's
random start (position on its lane, speed; either may be relative to the ego's) and turns the speed profiles into
true obstacle tracks along the obstacles' lanelet routes, on a 0.1 s grid from
``HISTORY`` seconds before the start (so predictors have a past) to well past
the time limit (so a ground-truth predictor has a future).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ffjax.world import LaneGeometry, ObstacleTrack, PaperSetup, lane_geometry, path_crossing, project, reference_path

__all__ = ["Episode", "make_episode", "HISTORY", "HISTORY_DT", "V_DESIRED"]

#: The obstacle history every predictor gets each cycle: 2 s at 0.1 s (21 states, the QCNet model's
#: ``hist_steps``); the tracks start that long before t = 0.
HISTORY = 2.0          # s
HISTORY_DT = 0.1       # s
TRACK_DT = 0.1
V_DESIRED = {"left_turn": 10.0, "straight": 11.0, "overtake": 15.0,   # m/s cruise targets (choice, see README)
             "overtake_wait": 15.0}                                   # as overtake, whose variant it is


@dataclass(frozen=True, eq=False)
class Episode:
    """One randomized episode: where everything starts and how the obstacles will move."""

    setup: PaperSetup
    seed: int
    ego_speed: float
    lanes: LaneGeometry
    tracks: list[ObstacleTrack]
    names: list[str]
    conflict_s: tuple[float, float] | None
    v_desired: float
    drawn: dict = field(default_factory=dict)

    @property
    def time_limit(self) -> float:
        return self.setup.time_limit


def _track(spec, path, s_start: float, v0: float | None, t: np.ndarray, obstacle_id: int) -> ObstacleTrack:
    prof = spec.profile
    t_pos = np.maximum(t, 0.0)
    if v0 is None:
        speed = prof.speed(t_pos)
        dist = prof.distance(t_pos)
    else:  # drawn initial speed plus the profile's speed changes
        speed = np.maximum(v0 + prof.speed(t_pos) - prof.v[0], 0.0)
        dist = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t_pos))])
    dist = np.where(t < 0, speed[np.searchsorted(t, 0.0)] * t, dist)   # constant speed before the start
    s = s_start + dist
    x, y, theta, _, _ = path.interpolate(s)
    a = np.gradient(speed, t)
    return ObstacleTrack(obstacle_id, t, x, y, theta, speed, a, spec.length, spec.width)


def _conflict_zone(lanes: LaneGeometry, setup: PaperSetup, half: float = 4.0):
    net = setup.loaded.scenario.lanelet_network
    for spec in setup.obstacles:
        crossing = path_crossing(lanes.path, reference_path(net, spec.route))
        if crossing is not None:
            return (crossing[0] - half, crossing[0] + half)
    return None


def make_episode(setup: PaperSetup, seed: int) -> Episode:
    """Draw episode ``seed`` of ``setup`` (same seed -> same episode)."""
    rng = np.random.default_rng(seed)
    net = setup.loaded.scenario.lanelet_network
    lanes = lane_geometry(net, setup.route)
    ego_speed = setup.draw_ego_speed(rng)
    s_ego, _ = project(lanes.path, setup.ego_start[0], setup.ego_start[1])
    t = np.arange(-HISTORY, setup.time_limit + 15.0 + 1e-9, TRACK_DT)
    t = np.round(t, 6)
    tracks, names, drawn = [], [], {"ego_speed": ego_speed}
    for k, spec in enumerate(setup.obstacles):
        path = reference_path(net, spec.route)
        lo, hi = spec.start_s_range
        offset = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        if spec.relative_to_ego:
            x, y, _, _, _ = lanes.path.interpolate(float(s_ego) + offset)
            s_start = float(project(path, x, y)[0])
        else:
            s_start = offset
        v0 = float(rng.uniform(*spec.speed_range)) if spec.speed_range else None
        if v0 is not None and spec.speed_relative_to_ego:
            v0 += ego_speed
        drawn[f"{spec.name}_start"] = offset
        if v0 is not None:
            drawn[f"{spec.name}_speed"] = v0
        tracks.append(_track(spec, path, s_start, v0, t, obstacle_id=k + 1))
        names.append(spec.name)
    return Episode(setup=setup, seed=seed, ego_speed=ego_speed, lanes=lanes, tracks=tracks, names=names,
                   conflict_s=_conflict_zone(lanes, setup), v_desired=V_DESIRED[setup.name], drawn=drawn)
