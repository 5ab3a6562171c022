"""Followers keep their own distance (``PlannerConfig.followers_yield``): a vehicle behind the ego in its lane
neither blocks the plans that keep to that lane nor drives the fallback, but it still counts against a lane
change, and a vehicle behind in another lane is not a follower."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scenes import lane_pose, straight_prediction, view_of

from ffjax.interface import Decision
from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.planner._scene import analyse_scene
from ffjax.planner._stats import CycleStats
from ffjax.world import project


def _highway(v0: float):
    view, episode = view_of("overtake", v0)
    return view, episode.lanes, float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])


def _turned(pose, angle):
    return pose[0], pose[1], pose[2] + angle


def test_only_vehicles_wholly_behind_in_the_ego_lane_moving_along_it_are_followers():
    view, lanes, s0 = _highway(8.0)
    poses = [lane_pose(lanes, s0 - 10.0),                       # behind, same lane, same direction: follower
             lane_pose(lanes, s0 + 10.0),                       # ahead
             lane_pose(lanes, s0 - 10.0, "left"),               # behind in the neighbour lane
             _turned(lane_pose(lanes, s0 - 10.0), np.pi / 2),   # behind, crossing the lane
             _turned(lane_pose(lanes, s0 - 10.0), np.pi),       # behind, driving away (against the lane)
             lane_pose(lanes, s0 - 4.0),                        # overlapping the ego's rear (4 m < 2.25 + 2.25)
             lane_pose(lanes, s0 - 30.0)]                       # far behind, standing
    pred = straight_prediction(poses, [10.0, 10.0, 10.0, 5.0, 5.0, 10.0, 0.0])
    scene = analyse_scene(view, pred, PlannerConfig())
    assert scene.followers.tolist() == [True, False, False, False, False, False, False]


def _boxed_in(config=None):
    """Ego at 6 m/s behind a leader 15 m ahead at 3 m/s, a car alongside in the left lane (closes it) and a
    follower 11 m behind at 8 m/s: under constant velocity every plan in the lane that does not hit the leader
    is hit by the follower."""
    view, lanes, s0 = _highway(6.0)
    pred = straight_prediction([lane_pose(lanes, s0 + 15.0), lane_pose(lanes, s0, "left"),
                                lane_pose(lanes, s0 - 11.0)], [3.0, 6.0, 8.0])
    planner = FFStreamsPlanner(config)
    return planner, view, pred, planner.plan(view, pred)


def test_a_follower_does_not_make_the_ego_fall_back_behind_a_slow_leader():
    planner, view, pred, plan = _boxed_in()
    assert not plan.is_fallback and plan.decision in (Decision.FOLLOW, Decision.YIELD)
    assert np.abs(np.asarray(plan.trajectory.l)).max() < 0.5           # it stays in its lane
    # ... and it slows for the leader, gently (the follower is no reason for a hard stop)
    assert np.asarray(plan.trajectory.a).min() >= -planner.config.sampling.a_max - 1e-3


def test_with_followers_blocking_the_same_scene_falls_back():
    # The rule is what changes the decision: counted like any obstacle, the follower blocks every plan.
    _, _, _, plan = _boxed_in(dataclasses.replace(PlannerConfig(), followers_yield=False))
    assert plan.is_fallback


def test_a_lane_change_still_keeps_clear_of_the_follower(monkeypatch):
    # With the left lane open, the plans that leave the lane are checked against the follower (12 m/s, 6 m
    # behind): only the candidates that keep to the lane are relieved of its collisions.
    import ffjax.planner._planner as module
    planner = FFStreamsPlanner()
    view, lanes, s0 = _highway(6.0)
    pred = straight_prediction([lane_pose(lanes, s0 + 15.0), lane_pose(lanes, s0 - 6.0)], [3.0, 12.0])
    assert analyse_scene(view, pred, planner.config).followers.tolist() == [False, True]
    calls, original = [], module._followers_yield

    def spy(out, scene, lane_l, none):
        relieved, hit = original(out, scene, lane_l, none)
        calls.append((out, relieved, hit, none))
        return relieved, hit

    monkeypatch.setattr(module, "_followers_yield", spy)
    planner.plan(view, pred)
    assert calls
    relieved_any = kept_any = False
    for before, after, hit, none in calls:
        changed = before.first[:, 1] != after.first[:, 1]
        assert np.all(before.in_lane[changed]) and np.all(hit[changed]) and np.all(after.first[changed, 1] == none)
        assert np.array_equal(before.first[:, 0], after.first[:, 0])             # the leader counts for all
        leaving = ~before.in_lane & (before.first[:, 1] < none)
        assert np.array_equal(before.first[leaving], after.first[leaving])
        relieved_any |= bool(changed.any())
        kept_any |= bool(leaving.any())
    assert relieved_any and kept_any


@pytest.mark.parametrize("followers_yield, motion", [(True, "hard"), (False, "gentle")])
def test_the_fallback_brakes_for_the_car_ahead_not_for_the_follower(followers_yield, motion):
    # A car standing 17 m ahead: the stepped stop ("hard") clears it, the ramps ("brake", "gentle") do not
    # (test_fallback). A follower 9 m behind at 12 m/s (constant velocity) hits every stop, the harder ones
    # sooner: counted, it makes the fallback take the gentlest ramp, which runs into the standing car.
    config = dataclasses.replace(PlannerConfig(), followers_yield=followers_yield)
    view, lanes, s0 = _highway(10.0)
    pred = straight_prediction([lane_pose(lanes, s0 + 17.0), lane_pose(lanes, s0 - 9.0)], [0.0, 12.0])
    planner = FFStreamsPlanner(config)
    scene = analyse_scene(view, pred, planner.config)
    plan = planner._fallback(view, scene, 3, CycleStats(tuple(s.name for s in planner.config.registry)), pred)
    assert plan.diagnostics["fallback_motion"] == motion
    travelled = float(plan.trajectory.s[-1] - plan.trajectory.s[0])
    gap = 17.0 - 2.25 - 2.254                    # from the ego's front to the standing car's rear, m
    assert (travelled < gap) == followers_yield


def test_a_faster_follower_closing_in_sets_the_pace_up_to_the_views_limit():
    # A driver keeps up with faster traffic closing from behind rather than be run into (recorded followers do
    # not react): the cruise target rises to the follower's speed, but only up to WorldView.v_limit.
    from ffjax.planner._scene import PACE_TIME
    config = PlannerConfig()
    view, lanes, s0 = _highway(10.0)
    cruise = analyse_scene(view, straight_prediction([lane_pose(lanes, s0 + 80.0)], [10.0]), config).v_desired
    fast = cruise + 5.0
    gap = 0.5 * PACE_TIME * 5.0                                  # closes within PACE_TIME at +5 m/s
    behind = lane_pose(lanes, s0 - 4.5 - gap)                    # 4.5 m: the two half lengths

    def target(pose, speed, v_limit):
        return analyse_scene(dataclasses.replace(view, v_limit=v_limit), straight_prediction([pose], [speed]),
                             config).v_desired

    assert target(behind, fast, None) == pytest.approx(cruise, abs=1e-3)           # no limit given: no raise
    assert target(behind, fast, cruise + 10.0) == pytest.approx(fast, abs=1e-3)    # raised to the follower's speed
    assert target(behind, fast, cruise + 2.0) == pytest.approx(cruise + 2.0, abs=1e-3)   # ... at most to the limit
    far = lane_pose(lanes, s0 - 4.5 - 2.5 * PACE_TIME * 5.0)             # would take 2.5 x PACE_TIME to close
    assert target(far, fast, cruise + 10.0) == pytest.approx(cruise, abs=1e-3)
    left = lane_pose(lanes, s0 - 4.5 - gap, "left")                     # not a follower: another lane
    assert target(left, fast, cruise + 10.0) == pytest.approx(cruise, abs=1e-3)
    assert target(behind, cruise - 1.0, cruise + 10.0) == pytest.approx(cruise, abs=1e-3)   # slower: no raise
