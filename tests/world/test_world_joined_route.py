"""A route whose start lanes turn into the lane *beside* the route lane (USA_Peach-3_1: a right turn into
43203, the goal in 43201 on its left, which begins where the turn ends): the route lane's own path starts ahead
of the ego and 90° off its heading, so the route's path is joined instead: the start lanes' centre line, a
connector across, then the route lane (``ffjax.world._routes._joined_lane``). A start that does not turn away
(USA_US101-17_1, a lane change onto a lane that begins ahead) keeps the route lane's own path."""
from __future__ import annotations

import numpy as np
from shapely.geometry import Point

from ffjax.world import load_scenario, project, scenario_route
from ffjax.world._routes import JOIN_TURN, goal_positions

TURNING = "USA_Peach-3_1_T-1.xml"
STRAIGHT = "USA_US101-17_1_T-1.xml"


def _route(shared_scenario, name):
    path = shared_scenario(name)
    loaded = load_scenario(path)
    problem = loaded.planning_problem()
    return loaded.scenario.lanelet_network, problem, scenario_route(loaded.scenario.lanelet_network, problem)


def _heading_error(path, s, yaw) -> float:
    _, _, theta, _, _ = path.interpolate(s)
    return abs((float(theta) - yaw + np.pi) % (2 * np.pi) - np.pi)


def test_a_start_turning_into_the_lane_beside_the_route_lane_gets_a_joined_path(shared_scenario):
    network, problem, route = _route(shared_scenario, TURNING)
    init = problem.initial_state
    x, y, yaw = float(init.position[0]), float(init.position[1]), float(init.orientation)
    path, lanes = route.lanes.path, route.lanes
    s, l = (float(v) for v in project(path, x, y))
    # The ego starts on the path, along it (the route lane's own path had it at s = -9.5, l = -7.4, 1.55 rad off).
    assert 0.0 < s < path.length and abs(l) < 0.5
    assert _heading_error(path, s, yaw) < 0.3      # the recorded yaw (0.0) lags the lanelet, already turning
    start_lanelet = network.find_lanelet_by_position([np.array([x, y])])[0]
    assert lanes.sequence[0] in start_lanelet and 43201 in lanes.sequence and 43203 not in lanes.sequence
    assert route.lane_changes == 0                 # the connector is the lane change
    # A drivable line: no kink (the turn's own radius is about 7 m) and no gap between neighbouring points.
    assert np.abs(path.kappa).max() < 0.25
    assert np.allclose(np.hypot(np.diff(path.x), np.diff(path.y)), path.ds, rtol=0.05)
    # It runs through the goal region, which lies at the start of 43201 (independently: shapely containment).
    goal = [shape.shapely_object for shape in goal_positions(problem.goal)]
    inside = [i for i in range(len(path.s)) if any(g.contains(Point(path.x[i], path.y[i])) for g in goal)]
    assert inside and route.goal_s <= path.s[inside[0]] + 0.5 and path.s[inside[-1]] - 0.5 <= route.goal_s_end
    # The lane's edges hold the ego's footprint at its start and stay on either side of the path along it.
    k = int(round(s / path.ds))
    assert lanes.left_edge[k] > l + 0.9 and lanes.right_edge[k] < l - 0.9
    assert np.all(lanes.left_edge[: int(60 / path.ds)] > 0.5) and np.all(lanes.right_edge[: int(60 / path.ds)] < -0.5)
    # The lane the start turns into is the right neighbour the planner may use.
    assert lanes.right_sequence and lanes.right_sequence[0] == 43203


def test_a_start_that_does_not_turn_away_keeps_the_route_lanes_own_path(shared_scenario):
    network, problem, route = _route(shared_scenario, STRAIGHT)
    init = problem.initial_state
    s, _ = (float(v) for v in project(route.lanes.path, float(init.position[0]), float(init.position[1])))
    assert s < 0.0                                 # the route lane begins ahead of the ego ...
    assert _heading_error(route.lanes.path, 0.0, float(init.orientation)) < JOIN_TURN   # ... along its heading
    assert route.lane_changes == -1 and route.lanes.approach_right is not None
    assert route.lanes.sequence[0] != route.route[0]       # the start lanelet is the lane change's, not the path's
