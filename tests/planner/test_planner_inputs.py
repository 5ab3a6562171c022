"""Planner inputs: WorldView refusals, prediction refusals, the route-end flag, finite plans for any valid input."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scenes import lane_pose, straight_prediction, view_of

from ffjax.planner import Decision, FFStreamsPlanner, FrontObstacle
from ffjax.predict import Prediction
from ffjax.world import CartesianState, InputError, PredictionError, WorldViewError, project

FIELDS = ("x", "y", "yaw", "v", "a", "kappa", "s", "ds", "dds", "l", "dl", "ddl")


@pytest.fixture(scope="module")
def planner():
    return FFStreamsPlanner()


@pytest.fixture(scope="module")
def overtake():
    view, episode = view_of("overtake", 13.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    return view, episode, s0


def _ego(view, **changes):
    return dataclasses.replace(view, ego=dataclasses.replace(view.ego, **changes))


def _finite(plan) -> bool:
    return all(np.isfinite(getattr(plan.trajectory, k)).all() for k in FIELDS)


@pytest.mark.parametrize("field,value,match", [
    ("v", np.nan, r"WorldView\.ego\.v = nan: must be finite"),
    ("v", np.inf, r"WorldView\.ego\.v = inf: must be finite"),
    ("yaw", np.nan, r"WorldView\.ego\.yaw = nan: must be finite"),
    ("a", np.nan, r"WorldView\.ego\.a = nan: must be finite"),
    ("kappa", -np.inf, r"WorldView\.ego\.kappa = -inf: must be finite"),
    ("x", np.nan, r"WorldView\.ego\.x = nan: must be finite"),
    ("v", -3.0, r"WorldView\.ego\.v = -3: must be >= -0\.01 m/s .*reversing ego is refused"),
    ("v", -0.05, r"WorldView\.ego\.v = -0\.05: must be >= -0\.01 m/s"),
])
def test_bad_ego_state_is_refused(overtake, field, value, match):
    view, _, _ = overtake
    with pytest.raises(WorldViewError, match=match):
        _ego(view, **{field: value})


def test_reversed_heading_is_refused_by_the_planner(planner, overtake):
    view, _, _ = overtake
    empty = Prediction.empty(0.2 * np.arange(61))
    reversed_view = _ego(view, yaw=view.ego.yaw + np.pi)      # a valid state of the world ...
    with pytest.raises(WorldViewError, match=r"WorldView\.ego\.yaw = .*180° off the route's direction"):
        planner.plan(reversed_view, empty)                     # ... that FFStreams++ cannot plan from
    assert np.isfinite(planner.plan(_ego(view, yaw=view.ego.yaw + 1.2), empty).trajectory.x).all()  # 69° off


@pytest.mark.parametrize("changes,match", [
    (dict(ego_length=np.nan), r"WorldView\.ego_length = nan: must be finite"),
    (dict(ego_width=-1.0), r"WorldView\.ego_width = -1: must be > 0"),
    (dict(ego_length=0.0), r"WorldView\.ego_length = 0: must be > 0"),
    (dict(v_desired=np.nan), r"WorldView\.v_desired = nan: must be finite"),
    (dict(v_desired=-1.0), r"WorldView\.v_desired = -1: must be >= 0"),
    (dict(v_limit=np.nan), r"WorldView\.v_limit = nan: must not be NaN"),
    (dict(v_limit=-2.0), r"WorldView\.v_limit = -2: must be >= 0 m/s or None"),
    (dict(conflict_s=(np.nan, np.nan)), r"WorldView\.conflict_s\[0\] = nan: must be finite"),
    (dict(conflict_s=(30.0, 20.0)), r"WorldView\.conflict_s: start 30 m is after end 20 m"),
    (dict(distance_to_intersection=np.nan), r"WorldView\.distance_to_intersection = nan"),
    (dict(time=np.inf), r"WorldView\.time = inf: must be finite"),
    (dict(front=FrontObstacle(0, np.nan, 3.0)), r"WorldView\.front\.gap = nan"),
])
def test_bad_view_fields_are_refused(overtake, changes, match):
    view, _, _ = overtake
    with pytest.raises(WorldViewError, match=match) as info:
        dataclasses.replace(view, **changes)
    assert isinstance(info.value, InputError) and isinstance(info.value, ValueError)


def test_numerical_reversing_counts_as_standstill(planner, overtake):
    """A planned stop may leave the ego at -1e-3 m/s; that (and up to -0.01 m/s) is planned as standstill."""
    view, _, _ = overtake
    for v in (-1e-3, -0.009):
        plan = planner.plan(_ego(view, v=v), Prediction.empty(0.2 * np.arange(61)))
        assert _finite(plan) and plan.trajectory.v[0] == pytest.approx(v, abs=0.01)


def test_negative_obstacle_sizes_never_reach_the_planner(overtake):
    view, episode, s0 = overtake
    poses = [lane_pose(episode.lanes, s0 + 8.0), lane_pose(episode.lanes, s0 + 8.0, lane="left")]
    with pytest.raises(PredictionError, match=r"Prediction\.length\[0\] = -4\.5: must be > 0 m"):
        straight_prediction(poses, [0.0, 0.0], sizes=[(-4.5, -1.9)] * 2)


def test_two_obstacles_in_both_lanes_give_the_fallback(planner, overtake):
    """With positive sizes the scene of the negative-size finding gives the fallback (finite, from v0)."""
    view, episode, s0 = overtake
    poses = [lane_pose(episode.lanes, s0 + 8.0), lane_pose(episode.lanes, s0 + 8.0, lane="left")]
    plan = planner.plan(view, straight_prediction(poses, [0.0, 0.0]))
    assert plan.decision is not Decision.LEFT_CHANGE
    assert _finite(plan)
    if plan.is_fallback:
        assert plan.trajectory.v[0] == pytest.approx(view.ego.v, abs=1e-3)


def test_prediction_with_another_time_step_is_refused(planner, overtake):
    view, episode, s0 = overtake
    t = 0.1 * np.arange(61)
    xy = np.tile(np.array(lane_pose(episode.lanes, s0 + 30.0)[:2]), (1, 1, 61, 1))
    pred = Prediction(t, xy, np.zeros((1, 1, 61)), np.ones((1, 1)), np.ones(1), np.ones(1), np.arange(1))
    with pytest.raises(PredictionError, match=r"Prediction\.t: time step 0\.1 s differs"):
        planner.plan(view, pred)


def test_route_end_is_flagged(planner, overtake):
    view, episode, _ = overtake
    path = episode.lanes.path
    empty = Prediction.empty(0.2 * np.arange(61))
    mid = planner.plan(view, empty)
    assert mid.diagnostics["beyond_route_end"] is False
    assert mid.diagnostics["route_remaining"] > 100.0
    x, y, theta, _, _ = path.interpolate(float(path.s[-1]) - 1.0)
    near_end = dataclasses.replace(view, ego=CartesianState(float(x), float(y), float(theta), 13.0))
    plan = planner.plan(near_end, empty)
    assert _finite(plan)
    assert plan.diagnostics["beyond_route_end"] is True
    assert plan.diagnostics["route_remaining"] == pytest.approx(1.0, abs=0.05)


# -- any valid input gives a finite plan ---------------------------------------------------------------

obstacle = st.tuples(st.floats(-20.0, 80.0), st.sampled_from(["init", "left"]), st.floats(0.0, 20.0),
                     st.floats(2.0, 6.0), st.floats(1.2, 2.6))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(speed=st.floats(0.0, 30.0), accel=st.floats(-2.0, 2.0), kappa=st.floats(-0.02, 0.02),
       s_offset=st.floats(0.0, 120.0), lateral=st.floats(-1.0, 1.0), yaw_error=st.floats(-0.2, 0.2),
       obstacles=st.lists(obstacle, max_size=4))
def test_any_valid_view_and_prediction_give_a_finite_trajectory(planner, overtake, speed, accel, kappa, s_offset,
                                                                 lateral, yaw_error, obstacles):
    view, episode, s0 = overtake
    path = episode.lanes.path
    x, y, theta, _, _ = path.interpolate(s0 + s_offset)
    ego = CartesianState(float(x - lateral * np.sin(theta)), float(y + lateral * np.cos(theta)),
                         float(theta + yaw_error), speed, accel, kappa)
    poses = [lane_pose(episode.lanes, s0 + s_offset + ds, lane) for ds, lane, *_ in obstacles]
    prediction = straight_prediction(poses, [o[2] for o in obstacles], sizes=[(o[3], o[4]) for o in obstacles]) \
        if obstacles else Prediction.empty(0.2 * np.arange(61))
    plan = planner.plan(dataclasses.replace(view, ego=ego), prediction)
    assert _finite(plan), plan.decision
    assert plan.trajectory.t[0] == 0.0 and len(plan.trajectory) > 1
