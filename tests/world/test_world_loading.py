"""Loading real and built-in maps, XML round trips, and clear errors on bad input."""
from __future__ import annotations

import re

import numpy as np
import pytest

from ffjax.world import (
    ScenarioError,
    builtin_highway,
    builtin_intersection,
    lane_sequence,
    load_scenario,
    locate_lanelet,
    reference_path,
    write_scenario,
)

PAPER_MAPS = ["DEU_Nuremberg-39_5_T-1.xml", "USA_US101-22_3_T-1.xml"]


@pytest.mark.parametrize("name", PAPER_MAPS)
def test_paper_maps_load_with_planning_problem(scenarios_dir, name):
    loaded = load_scenario(scenarios_dir / name, require_planning_problem=True)
    assert loaded.dt == pytest.approx(0.1)
    assert len(loaded.scenario.lanelet_network.lanelets) >= 13
    assert loaded.scenario.dynamic_obstacles


@pytest.mark.parametrize("build", [builtin_intersection, builtin_highway])
def test_builtin_maps_round_trip_through_xml(tmp_path, build):
    original = build()
    path = write_scenario(original, tmp_path / "map.xml")
    reread = load_scenario(path, require_planning_problem=True)
    net0, net1 = original.scenario.lanelet_network, reread.scenario.lanelet_network
    assert {l.lanelet_id for l in net0.lanelets} == {l.lanelet_id for l in net1.lanelets}
    for lanelet in net0.lanelets:
        other = net1.find_lanelet_by_id(lanelet.lanelet_id)
        np.testing.assert_allclose(other.center_vertices, lanelet.center_vertices, atol=1e-3)
        assert sorted(other.successor) == sorted(lanelet.successor)
    assert set(reread.planning_problems.planning_problem_dict) == set(original.planning_problems.planning_problem_dict)
    assert len(net1.intersections) == len(net0.intersections)


def test_missing_file_names_the_path(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist") as err:
        load_scenario(tmp_path / "nope.xml")
    assert "nope.xml" in str(err.value)


def test_truncated_xml_is_malformed(tmp_path, scenarios_dir):
    text = (scenarios_dir / PAPER_MAPS[0]).read_text()
    bad = tmp_path / "truncated.xml"
    bad.write_text(text[: len(text) // 2])
    with pytest.raises(ScenarioError, match="malformed XML") as err:
        load_scenario(bad)
    assert "truncated.xml" in str(err.value)


def test_scenario_without_planning_problem(scenarios_dir):
    loaded = load_scenario(scenarios_dir / "T_intersection.xml")   # the manifest lists it without one
    with pytest.raises(ScenarioError, match="no planning problem"):
        load_scenario(scenarios_dir / "T_intersection.xml", require_planning_problem=True)
    with pytest.raises(ScenarioError, match="no planning problem"):
        loaded.planning_problem()


def test_lanelet_with_one_vertex_is_rejected(tmp_path):
    original = builtin_highway()
    path = write_scenario(original, tmp_path / "map.xml")
    text = path.read_text()
    # Keep only the first <point> of the first lanelet's left bound.
    start = text.index("<leftBound>")
    first_end = text.index("</point>", start) + len("</point>")
    bound_end = text.index("</leftBound>", start)
    broken = tmp_path / "one_vertex.xml"
    broken.write_text(text[:first_end] + text[bound_end:])
    with pytest.raises(ScenarioError, match="fewer than two") as err:
        load_scenario(broken)
    assert "one_vertex.xml" in str(err.value)


def test_all_shared_scenarios_load_and_build_reference_paths(scenarios_dir):
    files = sorted(scenarios_dir.glob("*.xml"))
    assert len(files) == 95
    failures = []
    built = 0
    for path in files:
        try:
            loaded = load_scenario(path)
        except ScenarioError as err:
            failures.append(str(err))
            continue
        network = loaded.scenario.lanelet_network
        for lanelet in network.lanelets:
            if not lanelet.successor:
                continue
            try:
                ref = reference_path(network, lane_sequence(network, lanelet.lanelet_id, max_length=300.0))
            except (ScenarioError, ValueError) as err:
                failures.append(f"{path.name} lanelet {lanelet.lanelet_id}: {err}")
                continue
            assert np.all(np.isfinite(ref.kappa)) and np.allclose(np.diff(ref.s), ref.ds)
            built += 1
    assert not failures, "\n".join(failures)
    assert built > 1000


def test_a_start_off_every_lanelet_names_the_nearest_and_its_distance():
    """DEU_TestRightBeforeLeft-1_2 has its own start 54.75 m from the map: the error must say how far off it is
    (an offset map, not a start on a lanelet's edge)."""
    network = builtin_intersection().scenario.lanelet_network
    x, y = network.lanelets[0].center_vertices[0]
    assert locate_lanelet(network, float(x), float(y)) in {ll.lanelet_id for ll in network.lanelets}
    vertices = np.concatenate([np.concatenate([ll.left_vertices, ll.right_vertices]) for ll in network.lanelets])
    far = float(vertices.max()) + 100.0
    with pytest.raises(ScenarioError, match=r"on no lanelet \(the nearest, lanelet \d+, is [\d.]+ m away\)") as err:
        locate_lanelet(network, far, far)
    named, distance = re.search(r"lanelet (\d+), is ([\d.]+) m", str(err.value)).groups()
    # Independent bounds: no boundary vertex is nearer than the named distance, the named lanelet's own are
    # at most a vertex spacing farther (its polygon's edges lie between them).
    gaps = np.linalg.norm(vertices - far, axis=1)
    own = network.find_lanelet_by_id(int(named))
    own_gaps = np.linalg.norm(np.concatenate([own.left_vertices, own.right_vertices]) - far, axis=1)
    assert float(distance) <= gaps.min() + 0.01
    assert own_gaps.min() - float(distance) < 20.0
