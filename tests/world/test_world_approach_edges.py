"""A route that starts with a lane change, where the route lane begins ahead of the ego (USA_US101-17_1: the
ego's lanelet has no right neighbour, an on-ramp beyond a gore on its right merges into the route lane):
the road edges of the start lane bound the corridor until the route lane exists beside the ego."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork

from ffjax.interface import WorldView
from ffjax.planner import FFStreamsPlanner
from ffjax.predict import ConstantVelocityPredictor, Prediction
from ffjax.world import CartesianState, approach_edges, lane_geometry, load_scenario, project, scenario_route

W = 3.5              # lane width, m
START = -80.0        # x where the start lane (12) and the ramp (9) begin; the route lane (8) begins at x = 0
_T = np.arange(26) * 0.2


def _lanelet(i, x, left_y, right_y, **links) -> Lanelet:
    left = np.stack([x, left_y], 1)
    right = np.stack([x, right_y], 1)
    return Lanelet(left, 0.5 * (left + right), right, i, **links)


def _merge_network() -> LaneletNetwork:
    """8 (route lane, y in [0, W], x from 0) with 11 on its left; 12 (y in [W, 2W], x < 0) leads into 11 and
    has no right neighbour; the ramp 9 leads into 8, its left edge rising from 0.5 m to W (the gore)."""
    before, after = np.array([START, 0.0]), np.array([0.0, 150.0])
    return LaneletNetwork.create_from_lanelet_list([
        _lanelet(8, after, [W, W], [0.0, 0.0], predecessor=[9], adjacent_left=11,
                 adjacent_left_same_direction=True),
        _lanelet(11, after, [2 * W, 2 * W], [W, W], predecessor=[12], adjacent_right=8,
                 adjacent_right_same_direction=True),
        _lanelet(12, before, [2 * W, 2 * W], [W, W], successor=[11]),
        _lanelet(9, before, [0.5, W], [-3.0, 0.0], successor=[8]),
    ])


def _route_geometry(net):
    geometry = lane_geometry(net, [8])
    left, right = approach_edges(net, [12, 11], geometry.path)
    return geometry, dataclasses.replace(geometry, approach_left=left, approach_right=right)


def test_approach_edges_are_the_start_lanes_sides_without_a_neighbour():
    net = _merge_network()
    geometry, _ = _route_geometry(net)
    left, right = approach_edges(net, [12, 11], geometry.path)
    # 12 has no neighbour on either side; 11 has 8 on its right (its left side is a road edge too).
    assert right.shape[1] == 2 and len(right) > 50
    assert right[:, 0].max() <= 0.5 and right[:, 0].min() == pytest.approx(START, abs=0.5)   # 12's right only
    np.testing.assert_allclose(right[:, 1], W - 0.5 * W, atol=1e-6)                         # y = W is l = W/2
    np.testing.assert_allclose(left[:, 1], 1.5 * W, atol=1e-6)
    assert left[:, 0].min() == pytest.approx(START, abs=0.5) and left[:, 0].max() == pytest.approx(150.0, abs=0.5)
    # A start lanelet with a same-direction neighbour on the route lane's side adds nothing there.
    none_right = approach_edges(net, [11], geometry.path)[1]
    assert none_right.shape == (0, 2)


def test_corridor_keeps_the_ego_in_its_start_lane_until_the_route_lane_begins():
    _, geometry = _route_geometry(_merge_network())
    keep = 1.05
    lo, hi = geometry.corridor(-32.0, 60.0, keep)
    assert lo == pytest.approx(0.5 * W + keep, abs=1e-6)         # right of 12: the gore
    assert hi == pytest.approx(1.5 * W - keep, abs=1e-6)         # 12 / 11's left: the road edge
    lo_after, _ = geometry.corridor(2.0, 100.0, keep)
    assert lo_after == pytest.approx(-0.5 * W + keep, abs=0.02)   # past it: the route lane's own right edge


def _view(geometry, x: float, y: float, yaw: float, v: float) -> WorldView:
    return WorldView(time=0.0, ego=CartesianState(x, y, yaw, v, 0.0, 0.0), lanes=geometry,
                     distance_to_intersection=np.inf, v_desired=v)


def test_the_lane_change_waits_for_the_route_lane():
    """US101-17_1's start: 32 m before the route lane begins, 14 m/s, the centre 1.19 m left of the start lane's
    right edge, heading 2.3° towards it. The plan (a change right onto the route lane) keeps the ego's footprint
    left of that edge while x < 0; the same start planned without the approach edges cuts into the gore (which
    is off the road)."""
    net = _merge_network()
    bare, geometry = _route_geometry(net)
    planner = FFStreamsPlanner()
    keep = 0.5 * WorldView.__dataclass_fields__["ego_width"].default + planner.config.lane_margin

    def lowest_l_before_the_route_lane(lanes) -> float:
        plan = planner.plan(_view(lanes, -32.0, W + 1.19, np.radians(-2.3), 14.0), Prediction.empty(_T))
        assert not plan.is_fallback
        s, l = project(geometry.path, plan.trajectory.x, plan.trajectory.y)
        return float(np.min(l[np.asarray(plan.trajectory.x) < 0.0]))

    assert lowest_l_before_the_route_lane(geometry) >= 0.5 * W + keep - 1e-3
    assert lowest_l_before_the_route_lane(bare) < 0.5 * W + keep - 0.3


def test_a_real_route_that_starts_beside_a_gore_stays_on_the_road(shared_scenario):
    """USA_US101-17_1 (one change right, the route lane begins 32 m ahead, an on-ramp beyond a gore on the
    start lane's right): off-road at 1.1 s before; now it stays on the road (the goal, 131 m ahead within 8 s,
    is still missed: the comfort-limited acceleration, see the closing notes)."""
    path = shared_scenario("USA_US101-17_1_T-1.xml")
    from ffjax.sim import run_scenario
    loaded = load_scenario(path)
    route = scenario_route(loaded.scenario.lanelet_network, loaded.planning_problem())
    assert route.lane_changes == -1 and route.lanes.approach_right is not None and len(route.lanes.approach_right)
    episode = run_scenario(loaded, FFStreamsPlanner(), ConstantVelocityPredictor(), check=False)
    assert episode.outcome not in ("offroad", "collision", "error"), episode.reason
