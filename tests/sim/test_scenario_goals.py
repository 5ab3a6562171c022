"""The goals issue 19 names, on real shared files: a goal that needs a lane change, a goal time interval only
met by speeding up, a route across an intersection with recorded cross traffic. Files on which the planner
does not manage yet are strict xfails with the measured reason, so they flip when it does."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.predict import ConstantVelocityPredictor
from ffjax.sim import run_scenario
from ffjax.sim._scenario_world import goal_time_window, scenario_obstacles
from ffjax.world import goal_positions, load_scenario, project, scenario_route

# starts in 23, goal in 19 (one change right); the goal region 94.7 m ahead within 8 s from 9.9 m/s
LANE_CHANGE_RIGHT = "USA_US101-15_1_T-1.xml"
LANE_CHANGE_LEFT = "USA_US101-10_1_T-1.xml"    # starts in 14, goal in 42: one change left
CROSSING = "CHN_SIND-834_1203_T-1278.cr.xml"   # SinD: the route crosses another lanelet, a car crosses at ~2.8 s


class _Runs:
    """One closed-loop run per file for the whole module (each takes a while on a shared machine)."""

    def __init__(self, shared_scenario):
        self.find, self.planner, self.done = shared_scenario, None, {}

    def __call__(self, name):
        path = self.find(name)
        if name not in self.done:
            # The paper's scoring (comfort=None): the comfort scoring does not know a goal's time window, and
            # these recorded NGSIM goals close 8 s after the start (issue 16's note: a known regression).
            self.planner = self.planner or FFStreamsPlanner(PlannerConfig(comfort=None))
            loaded = load_scenario(path)
            self.done[name] = loaded, run_scenario(loaded, self.planner, ConstantVelocityPredictor())
        return self.done[name]


@pytest.fixture(scope="module")
def runs(shared_scenario):
    return _Runs(shared_scenario)


def _goal_lanelets(loaded, problem) -> set[int]:
    net = loaded.scenario.lanelet_network
    return {i for shape in goal_positions(problem.goal) for i in net.find_lanelet_by_shape(shape)}


def _lanelets_at(loaded, state) -> set[int]:
    return set(loaded.scenario.lanelet_network.find_lanelet_by_position([np.array([state["x"], state["y"]])])[0])


@pytest.mark.parametrize("name", [
    LANE_CHANGE_RIGHT,
    LANE_CHANGE_LEFT,
])
def test_a_goal_that_needs_a_lane_change_is_reached_in_the_goal_lanelet(runs, name):
    loaded, episode = runs(name)
    problem = loaded.planning_problem()
    route = scenario_route(loaded.scenario.lanelet_network, problem)
    goal_lanelets = _goal_lanelets(loaded, problem)
    start = _lanelets_at(loaded, episode.states[0])
    assert route.lane_changes != 0 and not start & goal_lanelets and not start & set(route.lanes.sequence)
    assert episode.outcome == "goal", episode.reason
    assert _lanelets_at(loaded, episode.states[-1]) & goal_lanelets, "ended outside the goal lanelets"
    # The lane change happened: the lateral offset from the goal lane went from about a lane width to ~0.
    _, l_start = project(route.lanes.path, episode.states[0]["x"], episode.states[0]["y"])
    _, l_end = project(route.lanes.path, episode.states[-1]["x"], episode.states[-1]["y"])
    assert abs(float(l_start)) > 0.6 * route.lanes.width and abs(float(l_end)) < 0.5 * route.lanes.width
    assert episode.solution_valid, episode.solution_check


def test_a_goal_time_interval_met_only_by_speeding_up_is_reached_inside_it(runs):
    loaded, episode = runs(LANE_CHANGE_RIGHT)
    problem = loaded.planning_problem()
    route = scenario_route(loaded.scenario.lanelet_network, problem)
    t0 = problem.initial_state.time_step * loaded.dt
    lo, hi = (t - t0 for t in goal_time_window(problem.goal, loaded.dt))
    v0 = float(problem.initial_state.velocity)
    s0, _ = project(route.lanes.path, *(float(c) for c in problem.initial_state.position))
    assert (route.goal_s - float(s0)) / v0 > hi + 1.0, "at its initial speed the ego would be too late anyway"
    assert episode.outcome == "goal", episode.reason
    assert lo - 1e-9 <= episode.goal_time <= hi + 1e-9
    assert max(s["v"] for s in episode.states) > v0 + 2.0
    assert episode.solution_valid, episode.solution_check


def _crossers(loaded, problem, route):
    """(obstacle id, time) of recorded obstacles inside the route's conflict zone crossing it at > 45°."""
    lo, hi = route.conflict_s
    out = []
    for track in scenario_obstacles(loaded.scenario, problem, 30.0).tracks:
        s, l = project(route.lanes.path, track.x, track.y)
        heading = route.lanes.path.interpolate(np.clip(s, 0.0, route.lanes.path.length))[2]
        angle = np.abs((track.yaw - heading + math.pi) % (2 * math.pi) - math.pi)
        inside = (np.abs(l) < route.lanes.width) & (s > lo) & (s < hi) & (angle > math.radians(45.0)) & \
            (angle < math.radians(135.0))
        out += [(track.obstacle_id, float(track.t[k])) for k in np.flatnonzero(inside)[:1]]
    return out


def test_the_conflict_zone_where_the_route_crosses_recorded_cross_traffic_is_identified(shared_scenario):
    path = shared_scenario(CROSSING)
    loaded = load_scenario(path)
    problem = loaded.planning_problem()
    route = scenario_route(loaded.scenario.lanelet_network, problem)
    s0, _ = project(route.lanes.path, *(float(c) for c in problem.initial_state.position))
    assert route.conflict_s is not None, "no conflict zone on the route"
    assert float(s0) < route.conflict_s[0] < route.goal_s, "the conflict zone is not between the start and the goal"
    crossers = _crossers(loaded, problem, route)
    assert crossers and min(t for _, t in crossers) < 10.0, "no recorded car crosses the conflict zone"


@pytest.mark.xfail(strict=True, reason=(
    "measured: rear-ended by recorded obstacle 10354 at t = 3.6 s, after the crossing car 10318 went through "
    "the conflict zone at 2.8-3.0 s; the goal is not reached"))
def test_a_route_across_an_intersection_with_recorded_cross_traffic_is_driven_without_collision(runs):
    loaded, episode = runs(CROSSING)
    assert episode.outcome not in ("collision", "rear_ended"), episode.reason
    assert episode.min_distance > 0.0
    assert episode.outcome == "goal", episode.reason
    assert episode.solution_valid, episode.solution_check
