"""Lanelets that share a bound but that the map leaves unlinked (DEU_Muc-2_1: the ego on one of two parallel
lanelets, the goal on the other, neither lists the other as adjacent) are neighbours for the route
(``ffjax.world._lanes.missing_neighbours``); the scenario itself is not changed."""
from __future__ import annotations

import numpy as np
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork

from ffjax.world import load_scenario, scenario_route
from ffjax.world._lanes import SHARED_BOUND_TOL, missing_neighbours, with_missing_neighbours

MUC = "DEU_Muc-2_1_T-1.xml"


def _lanelet(lanelet_id: int, y_right: float, *, width: float = 3.5, reverse: bool = False, n: int = 11,
             **links) -> Lanelet:
    """A straight 100 m lanelet along +x (-x when ``reverse``) whose bounds lie at y_right and y_right + width."""
    x = np.linspace(0.0, 100.0, n)
    right, left = np.stack([x, np.full(n, y_right)], 1), np.stack([x, np.full(n, y_right + width)], 1)
    if reverse:        # driving along -x: its left bound is the lower line
        right, left = left[::-1], right[::-1]
    return Lanelet(left, 0.5 * (left + right), right, lanelet_id, **links)


def _network(*lanelets: Lanelet) -> LaneletNetwork:
    network = LaneletNetwork()
    for lanelet in lanelets:
        network.add_lanelet(lanelet)
    return network


def test_an_unlinked_pair_sharing_a_bound_is_found_and_a_linked_or_opposite_pair_is_not():
    network = _network(
        _lanelet(1, 0.0, adjacent_left=2, adjacent_left_same_direction=True),
        _lanelet(2, 3.5, adjacent_right=1, adjacent_right_same_direction=True),
        _lanelet(3, 7.0, n=23),                # shares 2's left bound (other vertex count), unlinked
        _lanelet(4, 10.5, reverse=True),       # shares 3's left bound, but drives the other way
        _lanelet(5, 14.0 + 2 * SHARED_BOUND_TOL),   # a gap of twice the tolerance to 4: not one line
    )
    assert missing_neighbours(network) == [(3, 2)]


def test_the_filled_in_network_is_a_copy_and_a_network_without_gaps_is_returned_as_is():
    network = _network(_lanelet(1, 0.0), _lanelet(2, 3.5))
    linked, pairs = with_missing_neighbours(network)
    assert pairs == [(2, 1)] and linked is not network
    left, right = linked.find_lanelet_by_id(2), linked.find_lanelet_by_id(1)
    assert (left.adj_right, left.adj_right_same_direction, right.adj_left, right.adj_left_same_direction) \
        == (1, True, 2, True)
    assert network.find_lanelet_by_id(2).adj_right is None and network.find_lanelet_by_id(1).adj_left is None
    again, none = with_missing_neighbours(linked)
    assert again is linked and none == []


def test_a_goal_on_an_unlinked_parallel_lanelet_gets_a_route_with_a_lane_change(shared_scenario):
    path = shared_scenario(MUC)
    loaded = load_scenario(path)
    network = loaded.scenario.lanelet_network
    assert missing_neighbours(network) == [(34782, 34784)]
    route = scenario_route(network, loaded.planning_problem())
    assert route.route == (34782, 34784) and route.lane_changes == -1      # the goal lies on the right one
    assert route.lanes.sequence[0] == 34784 and route.lanes.left_sequence[:1] == [34782]
    assert np.isfinite(route.goal_s)
    assert network.find_lanelet_by_id(34782).adj_right is None             # the scenario keeps its own map
