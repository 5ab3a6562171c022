"""load_scenario refuses broken maps with a ScenarioError naming the file, the lanelet and the field."""
from __future__ import annotations

import re

import pytest

from ffjax.world import MAX_COORDINATE, ScenarioError, builtin_highway, load_scenario, reference_path, write_scenario


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> str:
    """The built-in highway as CommonRoad XML text (edited into broken files below)."""
    path = write_scenario(builtin_highway(), tmp_path_factory.mktemp("map") / "highway.xml")
    return path.read_text()


def _write(tmp_path, text: str, name: str = "bad.xml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _first_x(text: str) -> re.Match:
    return re.search(r"<x>([^<]+)</x>", text)


def test_the_unedited_file_loads_and_gives_a_path(source, tmp_path):
    loaded = load_scenario(_write(tmp_path, source, "ok.xml"))
    net = loaded.scenario.lanelet_network
    assert len(net.lanelets) > 1
    reference_path(net, [net.lanelets[0].lanelet_id])


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_coordinate_names_the_lanelet(source, tmp_path, value):
    match = _first_x(source)
    with pytest.raises(ScenarioError, match=r"bad\.xml: lanelet \d+: left_vertices\[0\] .* is not finite"):
        load_scenario(_write(tmp_path, source.replace(match.group(0), f"<x>{value}</x>", 1)))


def test_coordinate_beyond_the_sane_extent(source, tmp_path):
    match = _first_x(source)
    assert MAX_COORDINATE == 1e6
    with pytest.raises(ScenarioError, match=r"lanelet \d+: left_vertices\[0\] .* beyond ±1e\+06 m"):
        load_scenario(_write(tmp_path, source.replace(match.group(0), "<x>1e8</x>", 1)))
    # Just inside the extent is accepted.
    load_scenario(_write(tmp_path, source.replace(match.group(0), "<x>9.9e5</x>", 1), "far.xml"))


def test_duplicate_lanelet_id(source, tmp_path):
    ids = re.findall(r'<lanelet id="(\d+)"', source)
    text = source.replace(f'<lanelet id="{ids[1]}"', f'<lanelet id="{ids[0]}"', 1)
    with pytest.raises(ScenarioError, match=rf"lanelet id {ids[0]} is used 2 times"):
        load_scenario(_write(tmp_path, text))


@pytest.mark.parametrize("field,tag", [("successor", "successor"), ("predecessor", "predecessor"),
                                       ("adj_left", "adjacentLeft"), ("adj_right", "adjacentRight")])
def test_reference_to_a_missing_lanelet(source, tmp_path, field, tag):
    match = re.search(rf'<{tag} ref="(\d+)"', source)
    if match is None:
        pytest.skip(f"the built-in map has no <{tag}>")
    text = source.replace(match.group(0), f'<{tag} ref="987654"', 1)
    with pytest.raises(ScenarioError, match=rf"lanelet \d+: {field} 987654 does not exist"):
        load_scenario(_write(tmp_path, text))


def test_a_directory_is_not_reported_as_missing(tmp_path):
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match="file does not exist"):
        load_scenario(tmp_path / "nope.xml")


def test_empty_commonroad_root(source, tmp_path):
    root = re.search(r"<commonRoad[^>]*>", source).group(0)
    with pytest.raises(ScenarioError, match=r"no lanelets") as info:
        load_scenario(_write(tmp_path, root + "</commonRoad>"))
    assert "AttributeError" not in str(info.value)


def test_wrong_root_element(tmp_path):
    with pytest.raises(ScenarioError, match=r"not a CommonRoad file \(root element <svg>"):
        load_scenario(_write(tmp_path, "<svg></svg>"))


def test_shared_scenarios_still_load(scenarios_dir):
    """The checks accept real maps (sample of the evaluation data)."""
    for name in ("ZAM_Zip-1_6_T-1.xml", "USA_US101-22_3_T-1.xml", "DEU_A9-1_2_T-1.xml", "C-DEU_B471-2_1.xml"):
        path = scenarios_dir / name
        if path.is_file():
            assert load_scenario(path).scenario.lanelet_network.lanelets
