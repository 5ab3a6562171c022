"""Reference paths: uniform ds, curvature of turns, no spikes at lanelet joints, routes, distances."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.world import (
    HIGHWAY_RADIUS,
    TURN_RADIUS,
    builtin_highway,
    builtin_intersection,
    distance_to_intersection,
    lane_geometry,
    load_scenario,
    paper_setup,
    path_crossing,
    reference_path,
    reference_path_from_polyline,
    route_to,
)


def _circle_radius(xy: np.ndarray) -> float:
    """Least-squares circle fit (Kasa): an independent estimate of a turn's radius."""
    a = np.column_stack([2 * xy[:, 0], 2 * xy[:, 1], np.ones(len(xy))])
    b = (xy ** 2).sum(1)
    cx, cy, c = np.linalg.lstsq(a, b, rcond=None)[0]
    return float(np.sqrt(c + cx ** 2 + cy ** 2))


def _turn_kappa(path, lanelet_id: int) -> float:
    lid, start, end = next(seg for seg in path.segments if seg[0] == lanelet_id)
    mid = (path.s > start + 0.3 * (end - start)) & (path.s < end - 0.3 * (end - start))
    return float(np.median(path.kappa[mid]))


def test_uniform_ds_and_resampling_step():
    ref = reference_path_from_polyline([[0, 0], [10, 0], [10, 0], [20, 0]], ds=0.5)
    assert np.allclose(np.diff(ref.s), 0.5)
    assert ref.ds == pytest.approx(0.5)
    np.testing.assert_allclose(ref.kappa, 0.0, atol=1e-9)


def test_builtin_left_turn_curvature_matches_radius():
    net = builtin_intersection().scenario.lanelet_network
    path = reference_path(net, route_to(net, 475, [459]))
    assert [seg[0] for seg in path.segments] == [475, 1802, 459]
    assert _turn_kappa(path, 1802) == pytest.approx(1.0 / TURN_RADIUS, rel=0.10)


def test_real_left_turn_curvature_matches_turn_radius(scenarios_dir):
    """The recorded turn is not a circle (its curvature peaks mid-turn), so its radius is the
    effective one, arc length / heading change of the raw lanelet vertices; the path's mean
    curvature over the turn lanelet must match 1/R within 10 %."""
    net = load_scenario(scenarios_dir / "DEU_Nuremberg-39_5_T-1.xml").scenario.lanelet_network
    path = reference_path(net, route_to(net, 475, [459]))
    vertices = net.find_lanelet_by_id(1802).center_vertices
    d = np.diff(vertices, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    radius = np.linalg.norm(d, axis=1).sum() / (heading[-1] - heading[0])
    _, start, end = next(seg for seg in path.segments if seg[0] == 1802)
    inside = (path.s >= start) & (path.s <= end)
    assert path.kappa[inside].mean() == pytest.approx(1.0 / radius, rel=0.10)


def test_straight_route_through_intersection_has_no_turn():
    net = builtin_intersection().scenario.lanelet_network
    path = reference_path(net, route_to(net, 475, [472]))
    assert [seg[0] for seg in path.segments] == [475, 1803, 472]
    assert np.abs(path.kappa).max() < 1e-6


def test_no_curvature_spikes_at_lanelet_joints():
    """The built-in highway is one circle split into lanelets: curvature must stay at -1/R across joints."""
    net = builtin_highway().scenario.lanelet_network
    geometry = lane_geometry(net, [200, 201, 202, 203])
    inner = geometry.path.kappa[20:-20]
    np.testing.assert_allclose(inner, -1.0 / HIGHWAY_RADIUS, atol=2e-4)
    assert geometry.left is not None and geometry.right is not None
    assert geometry.width == pytest.approx(3.6, abs=1e-6)


def test_real_highway_neighbours(scenarios_dir):
    net = load_scenario(scenarios_dir / "USA_US101-22_3_T-1.xml").scenario.lanelet_network
    geometry = lane_geometry(net, [20, 19])
    assert geometry.left_sequence[0] == 52 and geometry.right is None
    assert np.abs(geometry.path.kappa).max() < 0.05


def test_distance_to_intersection_builtin():
    net = builtin_intersection().scenario.lanelet_network
    path = reference_path(net, [475, 1803, 472])
    # 475 runs from y=-90 to the intersection entry at y=-14.75: 75.25 m.
    assert distance_to_intersection(net, path, 30.0) == pytest.approx(45.25, abs=0.05)
    assert distance_to_intersection(net, path, 80.0) == 0.0
    assert distance_to_intersection(builtin_highway().scenario.lanelet_network,
                                    reference_path(builtin_highway().scenario.lanelet_network, [200]), 0.0) == np.inf


@pytest.mark.parametrize("name", ["left_turn", "straight"])
def test_ego_and_oncoming_paths_cross(name):
    setup = paper_setup(name)
    net = setup.loaded.scenario.lanelet_network
    ego = reference_path(net, setup.route)
    other = reference_path(net, setup.obstacles[0].route)
    crossing = path_crossing(ego, other)
    assert crossing is not None
    s_ego, _ = crossing
    start, end = next((a, b) for lid, a, b in ego.segments if lid in (1802, 1803))
    assert start <= s_ego <= end
