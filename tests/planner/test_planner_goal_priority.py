"""The goal's lane and the goal's time window outrank comfort. A slower car ahead in a neighbour lane leaves
room to change in behind it (``_scene._alongside``), a lane change may slow to that car's speed
(``StreamContext.left_leader_v`` / ``right_leader_v``), near the goal a plan that stays out of the route lane
pays ``PlannerConfig.goal_lane_cost`` (closed loop on DEU_A9-2_1, whose goal is the lane to the right within
5 s), and a window that comfortable driving would miss puts the episode in a hurry (``Scene.hurry``; closed loop
on DEU_Ffb-1_1)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scenes import lane_pose, straight_prediction, view_of

from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.planner._scene import DROP_IN_DECEL, analyse_scene, stream_context
from ffjax.planner._streams import MARGINS, left_grid
from ffjax.predict import ConstantVelocityPredictor
from ffjax.sim import run_scenario
from ffjax.world import goal_positions, load_scenario, project, scenario_route

A9 = "DEU_A9-2_1_T-1.xml"


def _left_lane_context(v0: float, gap: float, v_car: float):
    """The root stream context of the ego at ``v0`` on the paper's highway with one car in the left lane
    ``gap`` m ahead (centre to centre; negative: behind) at ``v_car``."""
    view, episode = view_of("overtake", v0)
    lanes = episode.lanes
    s0 = float(project(lanes.path, view.ego.x, view.ego.y)[0])
    config = PlannerConfig()
    scene = analyse_scene(view, straight_prediction([lane_pose(lanes, s0 + gap, "left")], [v_car]), config)
    start = scene.start
    return stream_context(scene, float(start.s), float(start.ds), float(start.l), 0.0), config


def test_a_slower_car_ahead_that_a_gentle_slow_down_drops_in_behind_leaves_the_lane_open():
    # 21 m ahead, 6 m/s slower: at constant speeds alongside within 3 s (21 - 3·6 < 6.7 m), but slowing at
    # DROP_IN_DECEL sheds the 6 m/s within (6²)/(2·1.5) = 12 m: the ego changes in behind it.
    assert 21.0 - 6.0 ** 2 / (2.0 * DROP_IN_DECEL) > 4.5 + 2.0
    ctx, _ = _left_lane_context(16.0, 21.0, 10.0)
    assert bool(ctx.has_left) and float(ctx.left_leader_v) == pytest.approx(10.0, abs=0.05)
    # ... and the change's slowest end speeds reach below that car's speed.
    level = PlannerConfig().levels[0]
    assert float(np.min(np.asarray(left_grid(ctx, level).v_end))) <= 10.0 - MARGINS.change_below + 0.05


@pytest.mark.parametrize("v0, gap, v_car", [
    (20.0, 21.0, 10.0),     # 10 m/s slower: slowing at 1.5 m/s² would take 33 m
    (16.0, 3.0, 16.0),      # beside the ego
    (16.0, -10.0, 22.0),    # faster, closing from behind
])
def test_a_car_alongside_or_closing_keeps_the_neighbour_lane_closed(v0, gap, v_car):
    ctx, _ = _left_lane_context(v0, gap, v_car)
    assert not bool(ctx.has_left)


def test_without_a_car_in_the_neighbour_lane_a_change_keeps_its_usual_speeds():
    ctx, _ = _left_lane_context(16.0, 300.0, 16.0)      # beyond every stretch the scene reads
    level = PlannerConfig().levels[0]
    v_lo = min(float(ctx.v0), float(ctx.v_desired)) - MARGINS.change_below
    assert float(np.min(np.asarray(left_grid(ctx, level).v_end))) == pytest.approx(v_lo, abs=0.05)


@pytest.fixture(scope="module")
def a9(shared_scenario):
    path = shared_scenario(A9)
    return load_scenario(path)


def _in_goal_shape(loaded, state) -> bool:
    point = np.array([state["x"], state["y"]])
    return any(shape.contains_point(point) for shape in goal_positions(loaded.planning_problem().goal))


@pytest.mark.parametrize("goal_lane_cost, reached", [(PlannerConfig().goal_lane_cost, True), (0.0, False)])
def test_near_the_goal_the_ego_changes_into_its_lane_behind_a_slower_car(a9, goal_lane_cost, reached):
    """DEU_A9-2_1: the ego starts at 33 m/s in the left lane, a 27 m/s car 22 m ahead in the goal's lane (the
    right one; 5 s). Staying left cost a follow's maneuver constant, changing behind the car (slowing by
    6 m/s) more in jerk: without ``goal_lane_cost`` the ego stays left and the window closes."""
    route = scenario_route(a9.scenario.lanelet_network, a9.planning_problem())
    assert route.lane_changes != 0
    episode = run_scenario(a9, FFStreamsPlanner(PlannerConfig(goal_lane_cost=goal_lane_cost)),
                           ConstantVelocityPredictor())
    assert not _in_goal_shape(a9, episode.states[0])
    assert episode.outcome == ("goal" if reached else "timeout"), episode.reason
    if reached:
        assert _in_goal_shape(a9, episode.states[-1]) and episode.solution_valid, episode.solution_check
        assert episode.min_distance > 0.0


def test_goal_lane_cost_must_be_finite_and_not_negative():
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="goal_lane_cost"):
            PlannerConfig(goal_lane_cost=bad)


def test_late_reads_the_goal_window_against_a_comfortable_speed_change():
    from ffjax.planner._config import ComfortLimits
    from ffjax.planner._scene import GOAL_REACH, HURRY_SLACK, _late

    comfort = ComfortLimits()
    view, _ = view_of("overtake", 10.0)

    def late(goal_s, deadline, s0=0.0, v0=10.0, v_cruise=10.0):
        return _late(dataclasses.replace(view, time=1.0, goal_s=goal_s, goal_deadline=1.0 + deadline), s0, v0,
                     v_cruise, comfort)

    # Cruising at 10 m/s: 10 m/s · (5 s - slack) is the most it covers in time.
    reach = 10.0 * (5.0 - HURRY_SLACK)
    assert not late(reach - GOAL_REACH - 0.1, 5.0) and late(reach - GOAL_REACH + 0.1, 5.0)
    # Slowing to 6 m/s at comfort.dec covers less, speeding up to 14 m/s at comfort.acc more.
    t_dec, t_acc = 4.0 / comfort.dec, 4.0 / comfort.acc
    slow = 0.5 * (10.0 + 6.0) * t_dec + 6.0 * (5.0 - HURRY_SLACK - t_dec)
    fast = 0.5 * (10.0 + 14.0) * t_acc + 14.0 * (5.0 - HURRY_SLACK - t_acc)
    assert late(slow - GOAL_REACH + 0.1, 5.0, v_cruise=6.0) and not late(slow - GOAL_REACH - 0.1, 5.0, v_cruise=6.0)
    assert not late(fast - GOAL_REACH - 0.1, 5.0, v_cruise=14.0) and late(fast - GOAL_REACH + 0.1, 5.0, v_cruise=14.0)
    # No window, a window closing within the slack, or a start already in the region: no hurry (nothing to win).
    assert not late(100.0, float("inf")) and not late(1.0, HURRY_SLACK - 0.5) and not late(-5.0, 5.0)


FFB = "DEU_Ffb-1_1_T-1.xml"


@pytest.mark.parametrize("goal_hurry, reached", [(True, True), (False, False)])
def test_a_goal_window_that_comfortable_driving_misses_is_met_at_the_physical_limits(shared_scenario, goal_hurry,
                                                                                     reached):
    """DEU_Ffb-1_1: 57 m to the goal region in 5 s from 14 m/s, with curves in the region; the comfort scoring
    slows for them to 6.7 m/s and the window closes 0.9 s early. In a hurry (from the first cycle) the ego drives
    through at a_lat_max and arrives in time, with a valid solution."""
    path = shared_scenario(FFB)
    episode = run_scenario(load_scenario(path), FFStreamsPlanner(PlannerConfig(goal_hurry=goal_hurry)),
                           ConstantVelocityPredictor())
    assert episode.outcome == ("goal" if reached else "timeout"), episode.reason
    if reached:
        assert episode.solution_valid, episode.solution_check


@pytest.mark.parametrize("near_goal, goal_close, enabled, stays, enters", [
    (True, True, True, [False, False, True, False], [False, False, False, True]),
    (True, False, True, [False, False, True, False], [False, False, False, False]),   # far: cost, no waiver
    (False, False, True, [False] * 4, [False] * 4),
    (True, True, False, [False] * 4, [False] * 4),                                     # goal_lane_cost = 0
])
def test_goal_lane_moves_mark_staying_off_and_entering_by_start_and_end_lane(near_goal, goal_close, enabled,
                                                                              stays, enters):
    """Two starts (in the route lane at l = 0.1, in the left lane at l = 3.4), two candidates each ending at
    l = 3.5 and l = 0.2: only the left-lane start's candidates count, by where they end."""
    import types

    from ffjax.planner._planner import _goal_lane_moves

    scene = types.SimpleNamespace(lanes={"init": 0.0, "left": 3.6, "right": None}, near_goal=near_goal,
                                  goal_close=goal_close)
    out = types.SimpleNamespace(cost=np.zeros(4), l_end=np.array([3.5, 0.2, 3.5, 0.2]))
    off, into = _goal_lane_moves(out, scene, [0.1, 3.4], enabled)
    assert off.tolist() == stays and into.tolist() == enters
