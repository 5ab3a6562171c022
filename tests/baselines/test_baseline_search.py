"""The primitive search and the closed-loop planner on a straight two-lane road."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _baseline_world import (
    LANE_WIDTH,
    SET_167,
    goal_ahead,
    moving_obstacles,
    primitive_file,
    static_obstacle,
    straight_road,
    view_on,
)
from commonroad.common.util import Interval
from commonroad.geometry.shape import Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.scenario.state import CustomState, KSState

from ffjax.baselines import (
    BaselineConfig,
    GoalTest,
    MotionPrimitivePlanner,
    SearchConfig,
    SearchProblem,
    load_primitives,
    resample_prediction,
    road_boundary,
)
from ffjax.collision import ALL_MODES, CollisionConfig, RoadBoundaryChecker, dc_collision_free
from ffjax.planner import Decision, PlannedTrajectory
from ffjax.predict import Prediction
from ffjax.world import ReferencePath

FAST = SearchConfig(time_budget=2.0, max_expansions=1500)


@pytest.fixture(scope="module")
def prims(shared_dir):
    return load_primitives(primitive_file(shared_dir, SET_167))


@pytest.fixture(scope="module")
def road():
    return straight_road()


def _planner(prims, **overrides):
    return MotionPrimitivePlanner(BaselineConfig(primitives=prims, search=overrides.pop("search", FAST), **overrides))


def _dc_free(plan, prediction: Prediction) -> bool:
    """Independent check: the plan's footprints vs every mode of ``prediction`` (drivability checker)."""
    traj = plan.trajectory
    steps = min(len(traj), len(prediction.t))
    np.testing.assert_allclose(prediction.t[:steps], traj.t[:steps], atol=1e-9)
    config = CollisionConfig(num_modes=ALL_MODES)
    free = dc_collision_free(config, traj.x[None, :steps], traj.y[None, :steps], traj.yaw[None, :steps],
                             prediction.xy[:, :, :steps], prediction.yaw[:, :, :steps], prediction.prob,
                             prediction.length, prediction.width)
    return bool(free.all())


@pytest.mark.parametrize("algorithm", ["gbfs", "wastar", "astar"])
def test_empty_straight_road_reaches_goal_ahead(prims, road, algorithm):
    goal = goal_ahead(60.0)
    view = view_on(road, goal)
    search = dataclasses.replace(FAST, algorithm=algorithm, max_expansions=3000, time_budget=10.0)
    plan = _planner(prims, search=search).plan(view, None)
    d = plan.diagnostics
    assert d["status"] == "goal" and d["goal_reached"] and not d["fallback"] and d["dt"] == pytest.approx(0.1)
    traj = plan.trajectory
    np.testing.assert_allclose(np.diff(traj.t), 0.1)
    assert (traj.t[0], traj.x[0], traj.y[0], traj.v[0]) == (0.0, 10.0, 0.0, 8.0)   # starts at the ego state
    last = KSState(position=np.array([traj.x[-1], traj.y[-1]]), orientation=traj.yaw[-1], velocity=traj.v[-1],
                   steering_angle=0.0, time_step=len(traj) - 1)
    assert goal.is_reached(last)
    assert not goal.is_reached(dataclasses.replace(last, position=np.array([traj.x[-2], traj.y[-2]]),
                                                   time_step=len(traj) - 2))          # trimmed at the first goal state
    assert np.all(np.abs(traj.y) < LANE_WIDTH)
    assert len(plan.actions) == d["depth"] and plan.decision in (Decision.FOLLOW, Decision.YIELD)


def test_ucs_is_not_slower_than_gbfs(prims, road):
    view = view_on(road, goal_ahead(35.0, length=10.0))
    times = {}
    for algorithm in ("ucs", "gbfs"):
        search = dataclasses.replace(FAST, algorithm=algorithm, max_expansions=5000, time_budget=20.0)
        plan = _planner(prims, search=search, use_road_boundary=False).plan(view, None)
        assert plan.diagnostics["status"] == "goal"
        times[algorithm] = plan.trajectory.t[-1]
    assert times["ucs"] <= times["gbfs"] + 1e-9      # UCS (f = g) finds the minimum-time primitive sequence


@pytest.mark.parametrize("backend", ["numpy", "batched", "dc"])
def test_static_obstacle_blocking_lane_is_passed_or_no_plan(prims, road, backend):
    prediction = static_obstacle(40.0, 0.0)
    search = SearchConfig(time_budget=20.0, max_expansions=1500)        # the budget includes the first jit compile
    plan = _planner(prims, collision_backend=backend, search=search, accept_partial=False).plan(
        view_on(road, goal_ahead(110.0)), prediction)
    if plan.is_fallback:
        assert plan.diagnostics["status"] in ("budget", "exhausted")
        return
    assert _dc_free(plan, prediction)
    traj = plan.trajectory
    beside = np.abs(traj.x - 40.0) < 4.5
    assert beside.any() and np.all(np.abs(traj.y[beside]) > 1.7)          # went around, not through
    assert plan.decision is Decision.LEFT_CHANGE and plan.diagnostics["status"] == "goal"


def test_fully_blocked_road_gives_fallback_without_exception(prims, road):
    wall = static_obstacle(30.0, 1.75, width=2 * LANE_WIDTH + 2.0, length=2.0)
    search = SearchConfig(time_budget=1.0, max_expansions=300)
    plan = _planner(prims, search=search, accept_partial=False).plan(view_on(road, goal_ahead(110.0)), wall)
    assert plan.is_fallback and plan.decision is Decision.FALLBACK
    d = plan.diagnostics
    assert d["fallback"] and d["status"] in ("budget", "exhausted") and d["expansions"] <= 300
    traj = plan.trajectory
    assert traj.v[0] == pytest.approx(8.0) and traj.v[-1] == 0.0 and np.all(np.diff(traj.v) <= 0)
    assert np.all(np.diff(traj.x) >= 0) and traj.x[-1] < 30.0 - 1.0 - 2.254


def test_plans_are_collision_free_against_their_predictions(prims, road):
    rejected = 0
    for seed in range(8):
        prediction = moving_obstacles(np.random.default_rng(seed))
        search = SearchConfig(time_budget=10.0, max_expansions=800)
        plan = _planner(prims, num_modes=prediction.num_modes, search=search).plan(
            view_on(road, goal_ahead(110.0)), prediction)
        rejected += plan.diagnostics.get("rejected", 0)
        if not plan.is_fallback:
            assert _dc_free(plan, prediction), (seed, plan.diagnostics)
    assert rejected > 0          # the obstacles did get in the way of some successors


def test_plan_respects_road_boundary(prims, road):
    plan = _planner(prims).plan(view_on(road, goal_ahead(60.0)), static_obstacle(35.0, 0.0))
    checker = RoadBoundaryChecker(road.lanelet_network, method="aligned_triangulation", axis=2)
    hits = checker.collides(plan.trajectory.x, plan.trajectory.y, plan.trajectory.yaw, 4.508, 1.610)
    assert not np.any(hits)


def test_replanning_later_uses_absolute_time_and_snaps(prims, road):
    view = dataclasses.replace(view_on(road, goal_ahead(60.0), x=20.0, v=9.3), time=2.0)
    plan = _planner(prims).plan(view, None)
    d = plan.diagnostics
    assert d["start_step"] == 20 and d["snapped_v"] == 8.0 and d["snapped_steer"] == 0.0
    assert plan.trajectory.v[0] == pytest.approx(9.3) and plan.trajectory.v[1] <= 9.3
    late_goal = goal_ahead(60.0, steps=10)          # goal window already over at t = 2 s
    plan = _planner(prims).plan(dataclasses.replace(view, goal=late_goal), None)
    assert plan.is_fallback and plan.diagnostics["status"] == "exhausted"


def test_decision_labels(prims, road):
    planner = _planner(prims)
    view = view_on(road, goal_ahead(60.0))
    t = np.arange(51) * 0.1

    def traj(l, v):
        nan = np.full_like(t, np.nan)
        return PlannedTrajectory(t=t, x=10 + 8 * t, y=l, yaw=0 * t, v=v, a=nan, kappa=nan, s=10 + 8 * t, ds=nan,
                                 dds=nan, l=l, dl=nan, ddl=nan)
    flat, const = np.zeros_like(t), np.full_like(t, 8.0)
    assert planner.decision(view, traj(np.linspace(0, 3.5, 51), const)) is Decision.LEFT_CHANGE
    assert planner.decision(view, traj(np.linspace(0, -3.5, 51), const)) is Decision.RIGHT_CHANGE
    assert planner.decision(view, traj(flat, np.linspace(8, 0, 51))) is Decision.STOP
    assert planner.decision(view, traj(flat, np.linspace(8, 5, 51))) is Decision.YIELD
    assert planner.decision(view, traj(flat + 0.5, const)) is Decision.FOLLOW


def test_bad_inputs_raise_clear_errors(prims, road):
    planner = _planner(prims)
    with pytest.raises(ValueError, match="goal"):
        planner.plan(view_on(road, None), None)
    with pytest.raises(ValueError, match="prediction"):
        planner.plan(view_on(road, goal_ahead(60.0)), np.zeros((1, 1, 5, 2)))
    with pytest.raises(ValueError, match="algorithm"):
        SearchConfig(algorithm="dfs")
    with pytest.raises(ValueError, match="weight"):
        SearchConfig(algorithm="wastar", weight=1.0)
    with pytest.raises(ValueError, match="snap"):
        BaselineConfig(snap="none")
    with pytest.raises(ValueError, match="scenario"):
        road_boundary(object())


def test_goal_test_agrees_with_goal_region(road):
    goal = goal_ahead(60.0, steps=40)
    test = GoalTest(goal)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(40, 80, (50, 5)), rng.uniform(-5, 8, (50, 5))
    yaw, v, steer = rng.uniform(-0.3, 0.3, (50, 5)), rng.uniform(0, 20, (50, 5)), np.zeros((50, 5))
    steps = np.arange(36, 41)
    first = test.first_reached(x, y, yaw, v, steer, steps=steps)
    for n in range(50):
        reached = [goal.is_reached(KSState(position=np.array([x[n, s], y[n, s]]), orientation=yaw[n, s],
                                           velocity=v[n, s], steering_angle=0.0, time_step=int(steps[s])))
                   for s in range(5)]
        assert first[n] == (reached.index(True) if any(reached) else -1)
    assert test.distance(np.array([60.0, 30.0]), np.array([1.75, 1.75])) == pytest.approx([0.0, 20.0])


def test_resample_prediction_is_linear_in_time():
    t = np.arange(0.0, 2.01, 0.5)
    xy = np.stack([3.0 * t, 1.0 + 0 * t], axis=-1)[None, None]
    pred = Prediction(t, xy, np.full((1, 1, len(t)), np.pi - 0.1), np.ones((1, 1)), np.ones(1), np.ones(1),
                      np.zeros(1, dtype=np.int64))
    xy_f, yaw_f, t_f = resample_prediction(pred, 0.1)
    np.testing.assert_allclose(t_f, np.arange(21) * 0.1)
    np.testing.assert_allclose(xy_f[0, 0, :, 0], 3.0 * t_f, atol=1e-5)
    np.testing.assert_allclose(yaw_f, np.pi - 0.1, atol=1e-6)


def _curve_route(straight: float = 40.0, radius: float = 10.0):
    """A ReferencePath along +x for ``straight`` m, then a left quarter circle of ``radius``."""
    ds = 0.5
    s = np.arange(0.0, straight + 0.5 * np.pi * radius + 30.0, ds)
    kappa = np.where((s >= straight) & (s < straight + 0.5 * np.pi * radius), 1.0 / radius, 0.0)
    theta = np.concatenate([[0.0], np.cumsum(kappa[:-1] * ds)])
    x = np.concatenate([[0.0], np.cumsum(np.cos(theta[:-1]) * ds)])
    y = np.concatenate([[0.0], np.cumsum(np.sin(theta[:-1]) * ds)])
    return ReferencePath(s, x, y, theta, kappa)


def _route_problem(prims, route, goal):
    test = GoalTest(goal)
    return SearchProblem(prims, (0.0, 0.0, 0.0, 8.0, 0.0), prims.starting_with(8.0, 0.0), test, route=route,
                         route_goal_s=test.entry_arclength(route))


def test_route_heuristic_progress_lateral_offset_and_overspeed(prims):
    """The lane-aware heuristic falls with progress, grows with lateral offset, and charges a speed that
    cannot be braked (at route_decel) below a curve's sqrt(a_lat / kappa) before the curve."""
    from ffjax.baselines._search import _heuristic
    route = _curve_route()
    gx, gy = route.interpolate(np.array([route.length - 10.0]))[:2]
    goal = GoalRegion([CustomState(position=Rectangle(6.0, 6.0, np.array([gx[0], gy[0]]), 0.0),
                                   time_step=Interval(0, 500))])
    problem = _route_problem(prims, route, goal)
    config = SearchConfig(heuristic="route")
    h = lambda x, y, v: _heuristic(problem, config, np.atleast_1d(x), np.atleast_1d(y), np.atleast_1d(v), 0)  # noqa: E731
    assert h(10.0, 0.0, 5.0)[0] > h(20.0, 0.0, 5.0)[0] > 0.0                     # progress lowers h
    assert h(20.0, 1.0, 5.0)[0] == pytest.approx(h(20.0, 0.0, 5.0)[0] + config.lateral_weight / config.v_ref,
                                                 abs=1e-6)
    # 10 m before a curve with limit sqrt(2.5 * 10) = 5 m/s: 9 m/s brakes to 1 m/s (free), 14 m/s
    # only to sqrt(196 - 80) = 10.8 m/s, an excess of 5.8 m/s = 1.4 s at 4 m/s²
    v_lim = np.sqrt(config.route_lat_acc * 10.0)
    assert h(30.0, 0.0, 9.0)[0] == pytest.approx(h(30.0, 0.0, 1.0)[0], abs=1e-9)
    assert h(30.0, 0.0, 14.0)[0] - h(30.0, 0.0, 1.0)[0] == pytest.approx(
        (np.sqrt(14.0 ** 2 - 2 * config.route_decel * 10.0) - v_lim) / config.route_decel, abs=0.05)
    inside = np.array([gx[0], gy[0]])
    assert h(*inside, 5.0)[0] == pytest.approx(0.0, abs=0.1)                       # at the goal entry: ~0
    with pytest.raises(ValueError, match="route"):
        bare = SearchProblem(prims, (0.0, 0.0, 0.0, 8.0, 0.0), prims.starting_with(8.0, 0.0), GoalTest(goal))
        _heuristic(bare, config, np.zeros(1), np.zeros(1), np.ones(1), 0)


@pytest.mark.parametrize("heuristic", ["distance", "route"])
def test_other_heuristics_reach_goal_ahead(prims, road, heuristic):
    goal = goal_ahead(60.0)
    search = dataclasses.replace(FAST, heuristic=heuristic, max_expansions=3000, time_budget=10.0)
    plan = _planner(prims, search=search).plan(view_on(road, goal), None)
    assert plan.diagnostics["status"] == "goal" and not plan.diagnostics["fallback"]
    traj = plan.trajectory
    assert goal.is_reached(KSState(position=np.array([traj.x[-1], traj.y[-1]]), orientation=traj.yaw[-1],
                                   velocity=traj.v[-1], steering_angle=0.0, time_step=len(traj) - 1))


def test_search_config_rejects_unknown_heuristic():
    with pytest.raises(ValueError, match="heuristic"):
        SearchConfig(heuristic="euclid")
    with pytest.raises(ValueError, match="v_ref"):
        SearchConfig(v_ref=0.0)


def test_goal_test_of_a_shape_group_goal_agrees_with_goal_region():
    """A goal given as lanelets is read as a ShapeGroup of their polygons (no shapely object of its own)."""
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Polygon, ShapeGroup
    from commonroad.planning.goal import GoalRegion
    from commonroad.scenario.state import CustomState

    left = Polygon(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 3.0], [0.0, 3.0]]))
    right = Polygon(np.array([[20.0, 5.0], [30.0, 5.0], [30.0, 8.0], [20.0, 8.0]]))
    goal = GoalRegion([CustomState(time_step=Interval(0, 50), position=ShapeGroup([left, right]))])
    test = GoalTest(goal)
    assert test.boxes.tolist() == [[0.0, 0.0, 30.0, 8.0]]
    x, y = np.array([[5.0, 25.0, 15.0, 40.0]]), np.array([[1.5, 6.0, 4.0, 1.0]])
    zeros = np.zeros_like(x)
    first = test.first_reached(x, y, zeros, zeros + 5.0, zeros, steps=np.arange(10, 14))
    expect = [goal.is_reached(KSState(position=np.array([x[0, s], y[0, s]]), orientation=0.0, velocity=5.0,
                                      steering_angle=0.0, time_step=10 + s)) for s in range(4)]
    assert expect == [True, True, False, False]
    assert first[0] == 0
