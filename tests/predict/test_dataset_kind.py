"""The kind of a file comes from its map and traffic; files with inconsistent speeds are kept."""
from __future__ import annotations

import numpy as np
import pytest
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType

from ffjax.predict import TINY, crossing_lanelets, load_windows, map_kind, speed_consistency
from ffjax.world import ObstacleTrack


def _network(types: set) -> LaneletNetwork:
    x = np.linspace(0.0, 50.0, 6)
    centre = np.stack([x, np.zeros_like(x)], 1)
    ll = Lanelet(centre + [0, 1.75], centre, centre - [0, 1.75], 1, lanelet_type=types)
    return LaneletNetwork.create_from_lanelet_list([ll])


def _track(speed: float) -> ObstacleTrack:
    t = 0.1 * np.arange(30)
    return ObstacleTrack(1, t, speed * t, np.zeros_like(t), np.zeros_like(t), np.full_like(t, speed),
                         np.zeros_like(t), 4.5, 1.8)


@pytest.mark.parametrize("types,speed,kind", [
    ({LaneletType.HIGHWAY}, 5.0, "highway"),          # lanelet types decide, whatever the traffic
    ({LaneletType.INTERSECTION}, 30.0, "intersection"),
    ({LaneletType.CROSSWALK}, 30.0, "intersection"),
    ({LaneletType.URBAN}, 30.0, "highway"),  # "urban" is not evidence (converted highways carry it): speed
    ({LaneletType.URBAN}, 4.0, "intersection"),
    (set(), 25.0, "highway"),
    (set(), 10.0, "highway"),  # no junction: a congested highway (NGSIM US-101 runs at a median 11 m/s)
    (set(), 4.0, "intersection"),
])
def test_kind_from_lanelet_types_then_speed(types, speed, kind):
    assert map_kind(_network(types), [_track(speed)]) == kind


def test_crossing_centre_lines_make_an_intersection():
    x = np.linspace(-20.0, 20.0, 5)
    along = np.stack([x, np.zeros_like(x)], 1)
    across = np.stack([np.zeros_like(x), x], 1)
    lls = [Lanelet(c + off, c, c - off, i + 1, lanelet_type={LaneletType.HIGHWAY})
           for i, (c, off) in enumerate(((along, [0, 1.75]), (across, [-1.75, 0])))]
    net = LaneletNetwork.create_from_lanelet_list(lls)
    assert crossing_lanelets(net) == 1
    assert map_kind(net, [_track(30.0)]) == "intersection"
    assert crossing_lanelets(_network({LaneletType.HIGHWAY})) == 0


def test_no_evidence_is_intersection():
    assert map_kind(_network(set()), []) == "intersection"


def test_inconsistent_speeds_are_derived_not_skipped(scenarios_dir):
    """The shipped SinD files state speeds far from their positions' speed: kept, speeds from positions."""
    path = scenarios_dir / "CHN_SIND-834_1052_T-1127.cr.xml"
    kept = load_windows([path], TINY)
    assert len(kept) == 1 and kept[0].speed_derived and kept[0].windows
    assert kept[0].kind == "intersection"
    assert load_windows([path], TINY, inconsistent_speed="skip") == []
    h = kept[0].windows[0].history
    ok = h.valid[:, -1] & h.valid[:, -2]
    v_pos = np.linalg.norm(h.xy[ok, -1] - h.xy[ok, -2], axis=-1) / TINY.step_dt
    moving = v_pos > 1.0
    assert moving.any()
    np.testing.assert_allclose(h.v[ok, -1][moving], v_pos[moving], rtol=0.2)
    with pytest.raises(ValueError, match="inconsistent_speed"):
        load_windows([path], TINY, inconsistent_speed="drop")


def test_speed_consistency_flags_a_halved_speed():
    tr = _track(10.0)
    half = ObstacleTrack(1, tr.t, tr.x, tr.y, tr.yaw, tr.v / 2, tr.a, 4.5, 1.8)
    assert speed_consistency([tr]) == pytest.approx(1.0)
    assert speed_consistency([half]) == pytest.approx(0.5)
