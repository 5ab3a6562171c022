"""The wait-then-overtake set-up: a faster neighbour close behind in the left lane, drawn reproducibly by
seed relative to the ego; the paper's set-ups draw exactly as before."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.sim import make_episode
from ffjax.world import ALL_SETUP_NAMES, WAIT_NEIGHBOUR, WAITING_SETUP_NAMES, paper_setup, project


def _start(episode, name):
    """(s relative to the ego's start, lateral offset, speed) of obstacle ``name`` at t = 0."""
    track = episode.tracks[episode.names.index(name)]
    i = int(np.searchsorted(track.t, 0.0))
    s_o, l_o = project(episode.lanes.path, track.x[i], track.y[i])
    s_e, _ = project(episode.lanes.path, *episode.setup.ego_start[:2])
    return float(s_o - s_e), float(l_o), float(track.v[i])


@pytest.mark.parametrize("map_kind", ["real", "builtin"])
def test_the_neighbour_starts_close_behind_in_the_left_lane_and_faster(scenarios_dir, map_kind):
    setup = paper_setup("overtake_wait", map_kind=map_kind, scenarios_dir=scenarios_dir)
    assert (setup.name, setup.requires_passing, setup.waiting_reference) == ("overtake_wait", "front", "left_behind")
    lo, hi = WAIT_NEIGHBOUR.start_s_range
    for seed in range(8):
        episode = make_episode(setup, seed)
        ds, lateral, speed = _start(episode, "left_behind")
        assert lo - 0.1 <= ds <= hi + 0.1                         # behind the ego, within the documented range
        assert lateral == pytest.approx(episode.lanes.width, abs=0.3)     # one lane to the left
        faster = speed - episode.ego_speed
        assert WAIT_NEIGHBOUR.faster_by[0] <= faster <= WAIT_NEIGHBOUR.faster_by[1]
        track = episode.tracks[episode.names.index("left_behind")]
        np.testing.assert_allclose(track.v, speed)               # it keeps that speed
        # the slow front car is the overtake's, 35 m ahead
        assert _start(episode, "front")[0] == pytest.approx(35.0, abs=0.5)


def test_an_episode_is_reproducible_by_seed(scenarios_dir):
    setup = paper_setup("overtake_wait", map_kind="real", scenarios_dir=scenarios_dir)
    a, b, other = make_episode(setup, 1003), make_episode(setup, 1003), make_episode(setup, 1004)
    assert a.drawn == b.drawn and a.drawn != other.drawn
    for ta, tb in zip(a.tracks, b.tracks):
        np.testing.assert_array_equal(np.stack([ta.x, ta.y, ta.v]), np.stack([tb.x, tb.y, tb.v]))


def test_the_overtake_draws_are_the_papers_draws_in_their_order():
    """The variant added a draw option; the overtake still draws ego speed, neighbour start, neighbour speed
    from the seed's generator in that order and from those ranges (its episodes are unchanged)."""
    setup = paper_setup("overtake")
    for seed in range(6):
        rng = np.random.default_rng(seed)
        ego, start, speed = rng.uniform(12.0, 14.0), rng.uniform(-50.0, -25.0), rng.uniform(10.0, 14.0)
        drawn = make_episode(setup, seed).drawn
        assert (drawn["ego_speed"], drawn["left_behind_start"], drawn["left_behind_speed"]) == (ego, start, speed)


def test_the_waiting_set_ups_are_those_with_a_waiting_reference():
    assert [n for n in ALL_SETUP_NAMES if paper_setup(n).waiting_reference is not None] == list(WAITING_SETUP_NAMES)
