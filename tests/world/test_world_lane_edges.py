"""Lane edges along a route: a tapering lane, its room for lateral targets and its corridor; the planner's
lateral targets and candidates stay inside them."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork

from ffjax.interface import WorldView
from ffjax.planner import PlannerConfig
from ffjax.planner._scene import START_RETURN_ACC, START_SLACK, analyse_scene
from ffjax.planner._streams import StreamContext, lateral_targets
from ffjax.predict import Prediction
from ffjax.world import CartesianState, lane_edges, lane_geometry, project

LENGTH = 120.0
WIDE, NARROW = 5.7, 3.5     # the lane tapers linearly from WIDE to NARROW (as DEU_A9-1_2's start lanelet does)
_T = np.arange(26) * 0.2


def _tapered_network(*, with_left: bool) -> LaneletNetwork:
    """Lanelet 1 along +x, its right edge at y = 0, its left edge from WIDE to NARROW; optionally a lanelet 2
    (3.5 m, same direction) on its left. Two vertices per boundary: the taper is invisible between them."""
    x = np.array([0.0, LENGTH])
    right = np.stack([x, [0.0, 0.0]], 1)
    left = np.stack([x, [WIDE, NARROW]], 1)
    lanelets = [Lanelet(left, 0.5 * (left + right), right, 1, adjacent_left=2 if with_left else None,
                        adjacent_left_same_direction=True if with_left else None)]
    if with_left:
        far = left + [0.0, 3.5]
        lanelets.append(Lanelet(far, 0.5 * (far + left), left, 2, adjacent_right=1, adjacent_right_same_direction=True))
    return LaneletNetwork.create_from_lanelet_list(lanelets)


def _expected_half(s) -> np.ndarray:
    return 0.5 * (WIDE + (NARROW - WIDE) * np.asarray(s) / LENGTH)


def test_edges_follow_the_taper_between_sparse_vertices():
    net = _tapered_network(with_left=False)
    geometry = lane_geometry(net, [1])
    left, right = lane_edges(net, [1], geometry.path)
    inner = (geometry.path.s > 1.0) & (geometry.path.s < LENGTH - 1.0)
    # The centre line is the mid-line, so the edges are ± half the local width (the slope tilts them by < 1 %).
    np.testing.assert_allclose(left[inner], _expected_half(geometry.path.s[inner]), rtol=0.01)
    np.testing.assert_allclose(right[inner], -_expected_half(geometry.path.s[inner]), rtol=0.01)
    # The single median width hides the taper; the room uses the narrowest point of the stretch.
    assert geometry.width == pytest.approx(0.5 * (WIDE + NARROW), abs=0.05)
    assert geometry.room(0.0, 20.0, 0.8) == pytest.approx(_expected_half(20.0) - 0.8, abs=0.03)
    assert geometry.room(0.0, LENGTH, 0.8) == pytest.approx(NARROW / 2 - 0.8, abs=0.03)
    assert geometry.room(0.0, LENGTH, 3.0) == 0.0        # wider than the lane: no room, never negative


def test_corridor_is_open_towards_a_lane_to_change_into():
    alone = lane_geometry(_tapered_network(with_left=False), [1])
    lo, hi = alone.corridor(0.0, LENGTH, 0.8)
    assert lo == pytest.approx(-NARROW / 2 + 0.8, abs=0.03) and hi == pytest.approx(NARROW / 2 - 0.8, abs=0.03)
    beside = lane_geometry(_tapered_network(with_left=True), [1])
    assert beside.left_sequence == [2]
    lo, hi = beside.corridor(0.0, LENGTH, 0.8)
    assert lo == pytest.approx(-NARROW / 2 + 0.8, abs=0.03) and hi == np.inf


def test_lateral_targets_shrink_to_the_room():
    level = PlannerConfig().levels[2]                   # spread ±0.9 m
    wide = StreamContext.create(lane_l=0.0)
    narrow = StreamContext.create(lane_l=1.0, lateral_room=0.4)
    np.testing.assert_allclose(lateral_targets(wide, 0.0, level), np.linspace(-0.9, 0.9, level.n_lateral), atol=1e-6)
    np.testing.assert_allclose(lateral_targets(narrow, 1.0, level), 1.0 + np.linspace(-0.4, 0.4, level.n_lateral),
                               atol=1e-6)
    none = StreamContext.create(lateral_room=0.0)
    np.testing.assert_allclose(lateral_targets(none, 0.0, level), 0.0, atol=1e-7)


def _view(geometry, s: float, l_offset: float) -> WorldView:
    path = geometry.path
    i = int(np.argmin(abs(path.s - s)))
    th = path.theta[i]
    ego = CartesianState(path.x[i] - l_offset * np.sin(th), path.y[i] + l_offset * np.cos(th), th, 20.0, 0.0, 0.0)
    return WorldView(time=0.0, ego=ego, lanes=geometry, distance_to_intersection=np.inf, v_desired=20.0)


def test_scene_room_and_corridor_come_from_the_narrowest_point_ahead():
    geometry = lane_geometry(_tapered_network(with_left=False), [1])
    config = PlannerConfig()
    keep = 0.5 * WorldView.__dataclass_fields__["ego_width"].default + config.lane_margin
    scene = analyse_scene(_view(geometry, 10.0, -0.3), Prediction.empty(_T), config)
    # 20 m/s over two 5 s segments reaches past the lane's end: its narrowest point counts.
    assert scene.lateral_room == pytest.approx(NARROW / 2 - keep, abs=0.03)
    assert scene.corridor[0] == pytest.approx(-NARROW / 2 + keep, abs=0.03)
    # A start outside the corridor widens it to include itself (every candidate would fail at t = 0), with
    # START_SLACK and room for the drift of its lateral speed (none here: it heads along the lane).
    outside = analyse_scene(_view(geometry, 10.0, -1.2), Prediction.empty(_T), config)
    assert float(outside.start.l) == pytest.approx(-1.2, abs=0.01)
    drift = START_SLACK + min(float(outside.start.dl), 0.0) ** 2 / (2 * START_RETURN_ACC)
    assert outside.corridor[0] == pytest.approx(float(outside.start.l) - drift, abs=1e-6)
    no_margin = dataclasses.replace(config, lane_margin=0.0)
    wider = analyse_scene(_view(geometry, 10.0, 0.0), Prediction.empty(_T), no_margin)
    assert wider.lateral_room == pytest.approx(scene.lateral_room + config.lane_margin, abs=1e-6)


def _drifting_view(geometry, yaw_offset: float) -> WorldView:
    view = _view(geometry, 10.0, -0.36)
    ego = dataclasses.replace(view.ego, yaw=view.ego.yaw + yaw_offset)
    return dataclasses.replace(view, ego=ego)


def test_a_start_drifting_to_the_road_edge_is_planned_back_inside_the_lane():
    """DEU_A9-1_2's start: 20 m/s, 0.36 m right of the centre, heading 2.2° to the right, a lane tapering to
    3.5 m with the road edge on the right. Every sampled point of the plan keeps the footprint inside; with the
    edges unknown the same start is planned over the edge (the drift is stopped too gently)."""
    from ffjax.planner import FFStreamsPlanner
    geometry = lane_geometry(_tapered_network(with_left=False), [1])
    planner = FFStreamsPlanner()
    view = _drifting_view(geometry, np.radians(-2.2))
    keep = 0.5 * view.ego_width + planner.config.lane_margin

    def lowest_l(lanes) -> float:
        plan = planner.plan(dataclasses.replace(view, lanes=lanes), Prediction.empty(_T))
        assert not plan.diagnostics.get("fallback")
        return float(project(geometry.path, plan.trajectory.x, plan.trajectory.y)[1].min())

    right_edge = geometry.right_edge.max()
    assert lowest_l(geometry) >= right_edge + keep - 1e-3
    assert lowest_l(dataclasses.replace(geometry, left_edge=None, right_edge=None)) < right_edge + keep - 0.05
