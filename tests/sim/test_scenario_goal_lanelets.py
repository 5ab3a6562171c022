"""A goal given as lanelets (``<position><lanelet ref=.../></position>``, no shape): commonroad-io 2024.3 reads it
as the lanelets' polygons, so the runner's goal test (``GoalRegion.is_reached``) and the route's goal arclength
see a position like any other goal."""
from __future__ import annotations

import numpy as np
import pytest
from commonroad.scenario.state import KSState

from ffjax.world import goal_positions, load_scenario, project, scenario_route

FILE = "ZAM_Intersection-1_1_T-1.xml"     # goal: lanelet 7 within time steps 0-200, nothing else


@pytest.fixture(scope="module")
def loaded(shared_scenario):
    path = shared_scenario(FILE)
    return load_scenario(path)


def _state(step, xy):
    return KSState(time_step=step, position=np.asarray(xy, float), velocity=5.0, orientation=np.pi / 2,
                   steering_angle=0.0)


def test_a_lanelet_goal_is_reached_inside_the_lanelet_within_the_window_and_nowhere_else(loaded):
    problem = loaded.planning_problem()
    goal = problem.goal
    assert dict(goal.lanelets_of_goal_position) == {0: [7]}
    lanelet = loaded.scenario.lanelet_network.find_lanelet_by_id(7)
    inside = lanelet.center_vertices[len(lanelet.center_vertices) // 2]
    assert goal.is_reached(_state(10, inside))
    assert not goal.is_reached(_state(201, inside))                   # after the window
    assert not goal.is_reached(_state(10, problem.initial_state.position))   # the start is not on lanelet 7


def test_the_route_ends_in_the_goal_lanelet_and_its_goal_arclength_is_where_the_lanelet_begins(loaded):
    problem = loaded.planning_problem()
    net = loaded.scenario.lanelet_network
    route = scenario_route(net, problem)
    assert 7 in route.lanes.sequence and goal_positions(problem.goal)
    start = net.find_lanelet_by_id(7).center_vertices[0]
    s_start, _ = project(route.lanes.path, float(start[0]), float(start[1]))
    assert route.goal_s == pytest.approx(float(s_start), abs=0.5)
    s0, _ = project(route.lanes.path, *(float(c) for c in problem.initial_state.position))
    assert 0.0 < route.goal_s - float(s0) < 100.0
