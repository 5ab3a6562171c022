"""A goal region that lies off the route lane's centre line (USA_US101-6_1: 1.73 m wide, from l = -1.85 to
-0.09 m): near it the route lane's streams aim into it, as far as the lane allows; a region that holds the centre
line, or one still far ahead, leaves the lane's centre as the target."""
from __future__ import annotations

import numpy as np
import pytest
from commonroad.common.util import Interval
from commonroad.geometry.shape import Circle, Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork
from commonroad.scenario.state import CustomState

from ffjax.interface import WorldView
from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.planner._scene import CREEP_SPEED, analyse_scene, stream_context
from ffjax.predict import Prediction
from ffjax.world import CartesianState, lane_geometry, load_scenario, project, scenario_route
from ffjax.world._routes import GOAL_CENTRE_MARGIN, _goal_lateral, goal_positions

LANE, LENGTH = 3.5, 400.0
CENTRE_Y = 0.5 * LANE
_T = np.arange(26) * 0.2


def _lane():
    x = np.linspace(0.0, LENGTH, 9)

    def edge(y):
        return np.stack([x, np.full_like(x, y)], 1)

    return lane_geometry(LaneletNetwork.create_from_lanelet_list([Lanelet(edge(LANE), edge(CENTRE_Y), edge(0.0), 1)]),
                         [1])


def _goal(shape) -> GoalRegion:
    return GoalRegion([CustomState(position=shape, time_step=Interval(0, 100))])


def _box(x: float, l_low: float, l_high: float) -> Rectangle:
    return Rectangle(2.3, l_high - l_low, np.array([x, CENTRE_Y + 0.5 * (l_low + l_high)]), 0.0)


def test_the_lateral_target_is_the_middle_of_a_region_off_the_centre_line():
    lanes = _lane()
    assert _goal_lateral(lanes, _goal(_box(200.0, -1.79, -0.06))) == pytest.approx(-0.925, abs=1e-6)
    assert _goal_lateral(lanes, _goal(_box(200.0, -0.05, 1.6))) == pytest.approx(0.775, abs=1e-6)
    # Holding the centre line GOAL_CENTRE_MARGIN m inside on both sides: the lane's centre will do.
    assert _goal_lateral(lanes, _goal(_box(200.0, -GOAL_CENTRE_MARGIN - 0.01, GOAL_CENTRE_MARGIN + 0.01))) is None
    assert _goal_lateral(lanes, _goal(Circle(0.4, np.array([200.0, CENTRE_Y - 1.0])))) == pytest.approx(-1.0, abs=1e-6)
    # A goal without a position has no lateral target.
    assert _goal_lateral(lanes, GoalRegion([CustomState(time_step=Interval(0, 100))])) is None


def _view(goal_s: float, goal_l: float | None, v: float = 20.0) -> WorldView:
    ego = CartesianState(50.0, CENTRE_Y, 0.0, v, 0.0, 0.0)
    return WorldView(time=0.0, ego=ego, lanes=_lane(), distance_to_intersection=np.inf, v_desired=20.0,
                     goal_s=goal_s, goal_l=goal_l)


def test_near_the_goal_the_route_lanes_target_moves_into_it_within_the_lanes_room():
    config = PlannerConfig()
    near = analyse_scene(_view(120.0, -0.925), Prediction.empty(_T), config)
    room = LANE / 2 - 0.5 * WorldView.__dataclass_fields__["ego_width"].default - config.lane_margin
    assert near.lateral_room == pytest.approx(room, abs=0.02)
    assert near.route_lane_l == pytest.approx(-min(0.925, room), abs=1e-6)
    assert near.lanes["init"] == 0.0                         # lane classification still by the lane's centre
    assert float(stream_context(near, 50.0, 20.0, 0.0, 0.0).lane_l) == pytest.approx(near.route_lane_l, abs=1e-6)
    # Creeping, the streams keep the start's offset (a sideways move at walking pace turns the ego on the spot).
    assert float(stream_context(near, 50.0, 0.5 * CREEP_SPEED, 0.1, 0.0).lane_l) == pytest.approx(0.1, abs=1e-6)
    # Far ahead (beyond the ROI and goal_lane_time at the ego's speed), or no lateral target: the lane's centre.
    far = analyse_scene(_view(50.0 + max(config.roi, config.goal_lane_time * 20.0) + 10.0, -0.925),
                        Prediction.empty(_T), config)
    assert far.route_lane_l == 0.0
    assert analyse_scene(_view(120.0, None), Prediction.empty(_T), config).route_lane_l == 0.0


def test_the_planner_drives_into_a_goal_region_beside_the_centre_line():
    planner = FFStreamsPlanner(PlannerConfig())
    view = _view(120.0, -0.925)
    planner.warmup(view, Prediction.empty(_T))
    plan = planner.plan(view, Prediction.empty(_T))
    _, l_end = project(view.lanes.path, float(plan.trajectory.x[-1]), float(plan.trajectory.y[-1]))
    assert -1.79 < float(l_end) < -0.06 - 0.5 * 0.3           # inside the region, clear of its edge


def test_a_real_goal_region_beside_the_centre_line_gets_its_middle(shared_scenario):
    loaded = load_scenario(shared_scenario("USA_US101-6_1_T-1.xml"))
    problem = loaded.planning_problem()
    route = scenario_route(loaded.scenario.lanelet_network, problem)
    # Independently: the region's lateral extent from its shapely outline, projected onto the route.
    region = goal_positions(problem.goal)[0].shapely_object
    path = route.lanes.path
    _, l_vertices = project(path, *np.asarray(region.exterior.coords).T)
    assert route.goal_l == pytest.approx(0.5 * (l_vertices.min() + l_vertices.max()), abs=1e-6)
    assert l_vertices.max() < GOAL_CENTRE_MARGIN and route.goal_l < -0.5
