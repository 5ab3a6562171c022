"""``most_obstacles_in_reach``: the obstacle count the scenario runner's warm-up compiles for.

It must count every obstacle the ego's sensor can see at some cycle (else that cycle compiles a new obstacle
bucket: a 23.6 s cycle on DEU_LocationALower36-1_36376) and leave out those the ego can never come near."""
from __future__ import annotations

import numpy as np

from ffjax.sim._scenario_world import most_obstacles_in_reach
from ffjax.world import ObstacleTrack, reference_path_from_polyline

PATH = reference_path_from_polyline(np.stack([np.linspace(0.0, 1000.0, 201), np.zeros(201)], 1))
TIMES = 0.2 * np.arange(0, 51)            # 10 s of cycles


def _parked(obstacle_id: int, x: float, y: float, t0: float = 0.0, t1: float = 10.0) -> ObstacleTrack:
    t = np.arange(t0, t1 + 1e-9, 0.1)
    n = len(t)
    return ObstacleTrack(obstacle_id, t, np.full(n, x), np.full(n, y), np.zeros(n), np.zeros(n), np.zeros(n),
                         length=4.5, width=1.8)


def test_counts_what_the_ego_can_reach_and_nothing_beyond():
    near_start = [_parked(i, 20.0 + 5.0 * i, 3.5) for i in range(3)]        # beside the start
    beside_road = [_parked(10 + i, 60.0, 40.0 + i) for i in range(2)]       # 40 m off the path, within 50 m
    far_side = [_parked(20, 100.0, 80.0)]                                    # never within 50 m of the path
    beyond = [_parked(30 + i, 900.0 + i, 0.0) for i in range(4)]            # beyond any 10 s reach
    tracks = near_start + beside_road + far_side + beyond
    assert most_obstacles_in_reach(tracks, PATH, 0.0, 10.0, TIMES, radius=50.0) == 5
    assert most_obstacles_in_reach(tracks, PATH, 0.0, 10.0, TIMES, radius=10.0) == 3


def test_obstacles_met_later_count_once_they_are_present_together():
    # Three cars appear 320 m down the road at 8 s: the ego at 25 m/s under full throttle can be within 50 m of
    # them by then (285 m at 8 s), from standstill it cannot (188 m at 8 s, 265 m at 10 s).
    late = [_parked(i, 320.0 + 6.0 * i, 0.0, t0=8.0) for i in range(3)]
    early = [_parked(10 + i, 10.0 + 6.0 * i, 0.0, t1=2.0) for i in range(2)]   # gone before the others come
    assert most_obstacles_in_reach(late + early, PATH, 0.0, 25.0, TIMES, radius=50.0) == 3
    # From standstill the ego cannot be near them by 10 s: only the early pair counts.
    assert most_obstacles_in_reach(late + early, PATH, 0.0, 0.0, TIMES, radius=50.0) == 2


def test_no_tracks_or_no_cycles_is_zero():
    assert most_obstacles_in_reach([], PATH, 0.0, 10.0, TIMES, radius=50.0) == 0
    assert most_obstacles_in_reach([_parked(1, 5.0, 0.0)], PATH, 0.0, 10.0, TIMES[:0], radius=50.0) == 0
