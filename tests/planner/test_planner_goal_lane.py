"""A route whose goal lane lies left of the ego's lane (CommonRoad scenarios; the paper's lanes never need it):
the planner changes left onto it (``left_return``), also behind a slower car when the goal is near, and still
passes a car that stands in the way."""
from __future__ import annotations

import dataclasses

import numpy as np
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork
from scenes import straight_prediction

from ffjax.interface import Decision, WorldView
from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.planner._scene import analyse_scene
from ffjax.predict import Prediction
from ffjax.world import CartesianState, lane_geometry, project

LANE = 3.5
LENGTH = 400.0
_T = np.arange(61) * 0.2


def _two_lanes() -> LaneletNetwork:
    """Lanelet 1 (y in [0, 3.5]) and, on its left, lanelet 2 (y in [3.5, 7]), both along +x."""
    x = np.linspace(0.0, LENGTH, 9)

    def edge(y):
        return np.stack([x, np.full_like(x, y)], 1)

    right = Lanelet(edge(LANE), edge(0.5 * LANE), edge(0.0), 1, adjacent_left=2, adjacent_left_same_direction=True)
    left = Lanelet(edge(2 * LANE), edge(1.5 * LANE), edge(LANE), 2, adjacent_right=1,
                   adjacent_right_same_direction=True)
    return LaneletNetwork.create_from_lanelet_list([right, left])


def _view(goal_s: float, speed: float = 15.0) -> WorldView:
    lanes = lane_geometry(_two_lanes(), [2])            # the route (goal) lane is the left one
    assert lanes.right_sequence == [1] and lanes.left is None
    ego = CartesianState(50.0, 0.5 * LANE, 0.0, speed, 0.0, 0.0)
    return WorldView(time=0.0, ego=ego, lanes=lanes, distance_to_intersection=np.inf, v_desired=15.0,
                     goal_s=goal_s)


def _end_l(view: WorldView, plan) -> float:
    return float(project(view.lanes.path, plan.trajectory.x[-1], plan.trajectory.y[-1])[1])


def test_the_ego_changes_left_onto_the_goal_lane():
    view = _view(goal_s=150.0)
    plan = FFStreamsPlanner().plan(view, Prediction.empty(_T))
    assert plan.decision is Decision.LEFT_CHANGE, plan.diagnostics
    assert plan.actions[0].name == "left_return"
    assert abs(_end_l(view, plan)) < 0.5


def test_near_the_goal_a_slower_car_in_the_goal_lane_is_followed_not_passed():
    car = straight_prediction([(90.0, 1.5 * LANE, 0.0)], [10.0])      # 40 m ahead in the goal lane, 10 m/s
    near = _view(goal_s=150.0)
    scene = analyse_scene(near, car, PlannerConfig())
    assert scene.current == "right" and not scene.there_is_front_obs
    plan = FFStreamsPlanner().plan(near, car)
    assert plan.decision is Decision.LEFT_CHANGE, plan.diagnostics
    # Far from the goal (none here) the same car is a front obstacle: it keeps the ego out of its lane.
    far = dataclasses.replace(near, goal_s=float("inf"))
    assert analyse_scene(far, car, PlannerConfig()).there_is_front_obs
    assert FFStreamsPlanner().plan(far, car).decision is not Decision.LEFT_CHANGE


def test_a_car_standing_in_the_goal_lane_still_counts_near_the_goal():
    parked = straight_prediction([(90.0, 1.5 * LANE, 0.0)], [0.0])
    assert analyse_scene(_view(goal_s=150.0), parked, PlannerConfig()).there_is_front_obs
