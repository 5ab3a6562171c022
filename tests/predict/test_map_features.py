"""CommonRoad lanelet network → map arrays (ffjax.world.map_features)."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.world import EDGE_TYPES, builtin_highway, builtin_intersection, load_scenario, map_features


@pytest.mark.parametrize("make", [builtin_highway, builtin_intersection])
def test_pieces_are_short_resampled_and_linked(make):
    net = make().scenario.lanelet_network
    mf = map_features(net, max_length=25.0, segments=5)
    assert mf.centre.shape == mf.left.shape == mf.right.shape == (mf.num_pieces, 6, 2)
    length = np.linalg.norm(np.diff(mf.centre, axis=1), axis=-1).sum(axis=1)
    assert length.max() <= 25.0 + 1e-6
    assert set(mf.lanelet_id.tolist()) == {ll.lanelet_id for ll in net.lanelets}
    assert mf.edges.shape[1] == 2 and len(mf.edges) == len(mf.edge_type)
    assert mf.edges.min() >= 0 and mf.edges.max() < mf.num_pieces
    pred, succ = EDGE_TYPES.index("pred"), EDGE_TYPES.index("succ")
    # a predecessor's last centre point is its successor's first one
    for (src, dst), kind in zip(mf.edges, mf.edge_type):
        if kind == pred and mf.lanelet_id[src] == mf.lanelet_id[dst]:
            np.testing.assert_allclose(mf.centre[src, -1], mf.centre[dst, 0], atol=1e-6)
    assert (mf.edge_type == pred).sum() == (mf.edge_type == succ).sum()


def test_intersection_flags_and_neighbours(scenarios_dir):
    net = load_scenario(scenarios_dir / "USA_US101-22_3_T-1.xml").scenario.lanelet_network
    mf = map_features(net)
    assert {EDGE_TYPES[k] for k in np.unique(mf.edge_type)} >= {"pred", "succ", "left", "right"}
    inter = map_features(builtin_intersection().scenario.lanelet_network)
    assert inter.is_intersection.any() and not inter.is_intersection.all()


def test_subset_reindexes_the_lane_graph():
    mf = map_features(builtin_highway().scenario.lanelet_network)
    keep = np.arange(mf.num_pieces) % 2 == 0
    sub = mf.subset(keep)
    assert sub.num_pieces == keep.sum()
    assert len(sub.edges) == 0 or sub.edges.max() < sub.num_pieces
    with pytest.raises(ValueError, match="keep"):
        mf.subset(keep[:-1])


def test_bad_arguments_raise():
    net = builtin_highway().scenario.lanelet_network
    with pytest.raises(ValueError, match="max_length"):
        map_features(net, max_length=0)
    with pytest.raises(ValueError, match="segments"):
        map_features(net, segments=0)
