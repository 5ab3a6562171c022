"""A file whose recorded speeds disagree with its positions: the run's obstacles move as their positions do."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from ffjax.sim._scenario_world import scenario_obstacles
from ffjax.world import SPEED_TOLERANCE, load_scenario, obstacle_tracks

CONSISTENT = "USA_US101-9_3_T-1.xml"                      # NGSIM: speeds match positions
HALVED = "DEU_LocationALower36-1_36376_T-451.cr.xml"       # highD window: states half its positions' speed


def _loaded(shared_scenario, name):
    path = shared_scenario(name)
    return load_scenario(path)


def _position_speed(track):
    return np.hypot(np.gradient(track.x, track.t), np.gradient(track.y, track.t))


def _moving(tracks):
    return [tr for tr in tracks if len(tr.t) > 5 and np.median(tr.v) > 2.0]


def test_a_consistent_file_keeps_its_recorded_speeds(shared_scenario):
    loaded = _loaded(shared_scenario, CONSISTENT)
    obstacles = scenario_obstacles(loaded.scenario, loaded.planning_problem(), 10.0)
    assert obstacles.speed_ratio == pytest.approx(1.0, abs=SPEED_TOLERANCE)
    recorded = {tr.obstacle_id: tr for tr in obstacle_tracks(loaded.scenario)}
    for track in obstacles.tracks:
        if track.obstacle_id in recorded:
            assert np.array_equal(track.v, recorded[track.obstacle_id].v)


def test_speeds_halved_in_memory_are_derived_back_from_the_positions(shared_scenario):
    # Cross-check: derived from positions, the halved speeds come back to the recorded ones (within the
    # central differences' error on a 0.1 s grid).
    loaded = _loaded(shared_scenario, CONSISTENT)
    recorded = {tr.obstacle_id: tr for tr in _moving(obstacle_tracks(loaded.scenario))}
    halved = copy.deepcopy(loaded.scenario)
    for obstacle in halved.dynamic_obstacles:
        for state in [obstacle.initial_state, *obstacle.prediction.trajectory.state_list]:
            state.velocity = 0.5 * state.velocity
    obstacles = scenario_obstacles(halved, loaded.planning_problem(), 10.0)
    assert obstacles.speed_ratio == pytest.approx(0.5, abs=0.05)
    derived = [tr for tr in obstacles.tracks if tr.obstacle_id in recorded]
    assert len(derived) >= 5
    for track in derived:
        truth = recorded[track.obstacle_id].v
        assert np.median(np.abs(track.v - truth)) < 0.05 * np.median(truth), track.obstacle_id


def test_a_shipped_file_stating_half_its_speed_gets_its_positions_speed(shared_scenario):
    loaded = _loaded(shared_scenario, HALVED)
    stated = _moving(obstacle_tracks(loaded.scenario))
    assert np.median([np.median(tr.v / np.maximum(_position_speed(tr), 1e-6)) for tr in stated]) \
        == pytest.approx(0.5, abs=0.02)
    obstacles = scenario_obstacles(loaded.scenario, loaded.planning_problem(), 10.0)
    assert obstacles.speed_ratio == pytest.approx(0.5, abs=0.02)
    for track in _moving(obstacles.tracks):
        assert np.allclose(track.v, _position_speed(track))


def test_the_tables_count_the_runs_whose_speeds_came_from_positions(shared_scenario):
    # The ratio the run reports for the shipped highD window, through the row into both tables; a consistent
    # file and a row without a ratio (a file that could not be read) count as neither.
    from ffjax.experiment import benchmark_row, failures_table, family_table
    from ffjax.sim import ScenarioEpisode

    loaded = _loaded(shared_scenario, HALVED)
    ratio = scenario_obstacles(loaded.scenario, loaded.planning_problem(), 10.0).speed_ratio
    episodes = [ScenarioEpisode(HALVED, 1, "rear_ended", reason="rear-ended by obstacle 7", speed_ratio=ratio),
                ScenarioEpisode(HALVED, 2, "goal", speed_ratio=ratio, solution_valid=True),
                ScenarioEpisode(CONSISTENT, 1, "timeout", reason="late", speed_ratio=1.0),
                ScenarioEpisode("broken.xml", None, "error", reason="unreadable", speed_ratio=math.nan)]
    rows = [benchmark_row(e, planner="ffstreams", predictor="cv", config_hash="h", code_version="c", wall_s=1.0)
            for e in episodes]
    table = family_table(rows).splitlines()
    header = [c.strip() for c in table[0].split("|")]
    cells = {line.split("|")[1].strip(): dict(zip(header, (c.strip() for c in line.split("|")))) for line in table[2:]}
    assert cells["highD"]["speeds from positions (successes)"] == "2 (1)"
    assert cells["NGSIM US-101"]["speeds from positions (successes)"] == "0 (0)"
    assert cells["all"]["speeds from positions (successes)"] == "2 (1)"
    failures = failures_table(rows)
    assert f"rear-ended by obstacle 7 (recorded speeds {ratio:.2f} x the positions')" in failures
    assert "late |" in failures and "unreadable |" in failures
