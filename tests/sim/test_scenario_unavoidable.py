"""Unavoidable at start: a collision no escape from the initial state avoids is flagged, in the episode, its
benchmark row and the tables, apart from the planner's own collisions. Constructed on a real map (US-101,
five lanes) with its recorded traffic removed and non-reactive chasers added as commonroad-io obstacles."""
from __future__ import annotations

import copy

import numpy as np
import pytest
from recorded_traffic import emptied_scenario, recorded_car

from ffjax.experiment import benchmark_row, failures_table, family_table
from ffjax.planner import FFStreamsPlanner
from ffjax.predict import ConstantVelocityPredictor
from ffjax.sim import _scenario_world as world
from ffjax.sim import run_scenario
from ffjax.world import obstacle_tracks, project, scenario_route

BASE_FILE = "USA_US101-9_3_T-1.xml"      # 0.1 s, goal: be on the map at step 80; lanes left and right of the ego


@pytest.fixture(scope="module")
def base(shared_scenario):
    loaded = emptied_scenario(shared_scenario(BASE_FILE))
    problem = loaded.planning_problem()
    route = scenario_route(loaded.scenario.lanelet_network, problem)
    assert route.lanes.left is not None and route.lanes.right is not None, "the base needs lanes on both sides"
    return loaded, problem, route


def _chaser(obstacle_id: int, route, problem, *, behind: float, lateral: float, speed: float, dt: float,
            steps: int = 120):
    """A car ``behind`` m behind the ego's start at ``lateral`` m from the route lane, driving ``speed`` m/s
    along it, recorded (it does not react)."""
    path = route.lanes.path
    s0, _ = project(path, *(float(c) for c in problem.initial_state.position))
    s = float(s0) - behind + speed * dt * np.arange(steps + 1)
    return recorded_car(obstacle_id, path, int(problem.initial_state.time_step), s, np.full(steps + 1, speed),
                        lateral)


def _with(base, *chasers):
    loaded, problem, route = base
    loaded = copy.deepcopy(loaded)
    loaded.scenario.add_objects(list(chasers))
    return loaded


def _start(problem) -> dict:
    init = problem.initial_state
    return dict(x=float(init.position[0]), y=float(init.position[1]), v=float(init.velocity))


def _lanes(route, problem):
    _, l0 = project(route.lanes.path, *(float(c) for c in problem.initial_state.position))
    return float(l0), route.lanes.width


def _boxed_in(base):
    """Cars 8 m behind the ego in its lane and in both neighbour lanes at 45 m/s: nothing outruns them."""
    loaded, problem, route = base
    l0, w = _lanes(route, problem)
    return [_chaser(900 + k, route, problem, behind=8.0, lateral=l0 + d, speed=45.0, dt=loaded.dt)
            for k, d in enumerate((0.0, w, -w))]


def test_cars_faster_than_the_ego_can_accelerate_behind_it_in_every_lane_are_unavoidable(base):
    loaded, problem, route = base
    scenario = _with(base, *_boxed_in(base))
    tracks = obstacle_tracks(scenario.scenario)
    assert world.unavoidable_at_start(route, _start(problem), tracks, 0.0, loaded.dt)


def test_an_escape_at_the_acceleration_limit_makes_it_avoidable_and_only_that_escape(base, monkeypatch):
    loaded, problem, route = base
    l0, w = _lanes(route, problem)
    # Both neighbour lanes hold a convoy at the ego's speed with gaps shorter than the ego (no way over);
    # in the ego's lane a car 40 m behind at 25 m/s, which braking and keeping the ego's 15 m/s run into
    # within 4 s but full throttle outruns.
    v0 = float(problem.initial_state.velocity)
    convoy = [_chaser(910 + 20 * k + j, route, problem, behind=-60.0 + 8.0 * j, lateral=l0 + d, speed=v0,
                      dt=loaded.dt) for k, d in enumerate((w, -w)) for j in range(16)]
    chasers = [_chaser(900, route, problem, behind=40.0, lateral=l0, speed=25.0, dt=loaded.dt), *convoy]
    tracks = obstacle_tracks(_with(base, *chasers).scenario)
    assert not world.unavoidable_at_start(route, _start(problem), tracks, 0.0, loaded.dt)
    monkeypatch.setattr(world, "ESCAPE_ACCELERATIONS", tuple(a for a in world.ESCAPE_ACCELERATIONS if a <= 0.0))
    assert world.unavoidable_at_start(route, _start(problem), tracks, 0.0, loaded.dt)


def test_a_clear_road_is_not_unavoidable(base):
    loaded, problem, route = base
    assert not world.unavoidable_at_start(route, _start(problem), [], 0.0, loaded.dt)
    far = _chaser(900, route, problem, behind=300.0, lateral=0.0, speed=20.0, dt=loaded.dt)
    assert not world.unavoidable_at_start(route, _start(problem), obstacle_tracks(_with(base, far).scenario),
                                          0.0, loaded.dt)


def test_an_unavoidable_rear_end_is_its_own_outcome_in_the_episode_the_row_and_the_tables(base):
    loaded, _, _ = base
    episode = run_scenario(_with(base, *_boxed_in(base)), FFStreamsPlanner(), ConstantVelocityPredictor(),
                           check=False)
    assert episode.outcome == "rear_ended", episode.reason
    assert episode.unavoidable_at_start is True
    assert "unavoidable at start" in episode.reason
    row = benchmark_row(episode, planner="ffstreams", predictor="cv", config_hash="h", code_version="c", wall_s=1.0)
    assert row["unavoidable_at_start"] == 1
    table = family_table([row]).splitlines()
    header = [c.strip() for c in table[0].split("|")]
    cells = dict(zip(header, (c.strip() for c in table[-1].split("|"))))
    assert cells["unavoidable at start"] == "100%" and cells["rear-ended"] == "0%" and cells["collision"] == "0%"
    assert "rear_ended (unavoidable at start)" in failures_table([row])
