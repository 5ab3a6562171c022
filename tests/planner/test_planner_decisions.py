"""The planner's decisions on the built-in maps, its constraints, independent collision checks, fallback."""
from __future__ import annotations

import logging

import jax
import numpy as np
import pytest
from scenes import lane_pose, straight_prediction, view_of

from ffjax.collision import CollisionConfig, dc_collision_free
from ffjax.planner import Decision, FFStreamsPlanner, PlannerConfig
from ffjax.predict import Prediction
from ffjax.world import project


@pytest.fixture(scope="module")
def planner():
    return FFStreamsPlanner()


def _check_plan(planner, view, prediction, plan):
    """Constraints (a_max, v_max, kappa_max) and an independent drivability-checker collision check."""
    cfg = planner.config
    traj = plan.trajectory
    if not (plan.diagnostics["emergency"] or plan.is_fallback):
        assert np.all(np.abs(traj.a) <= cfg.sampling.a_max + 1e-3)
        assert np.all(np.abs(traj.dds) <= cfg.sampling.a_max + 1e-3)
    assert np.all(traj.v <= cfg.sampling.v_max)
    assert np.all(np.abs(traj.kappa) <= cfg.sampling.kappa_max + 1e-6)
    if prediction.num_obstacles and not plan.is_fallback:
        n = len(traj.t)
        top = prediction.top_modes(cfg.collision.num_modes)
        free = dc_collision_free(CollisionConfig(margin_lon=0.0, margin_lat=0.0, num_modes=2),
                                 traj.x[None], traj.y[None], traj.yaw[None], top.xy[:, :, :n], top.yaw[:, :, :n],
                                 top.prob, top.length, top.width)
        assert free.all(), "the plan collides with the prediction it was planned against"


def test_no_front_obstacle_follows(planner):
    view, _ = view_of("overtake", 13.0)
    prediction = Prediction.empty(0.2 * np.arange(61))
    plan = planner.plan(view, prediction)
    assert plan.decision is Decision.FOLLOW
    assert plan.actions[0].name == "keep_speed"
    _check_plan(planner, view, prediction, plan)


def test_slow_front_obstacle_with_clear_left_lane_overtakes(planner):
    view, episode = view_of("overtake", 13.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    prediction = straight_prediction([lane_pose(episode.lanes, s0 + 30.0)], [4.0])
    plan = planner.plan(view, prediction)
    assert plan.decision is Decision.LEFT_CHANGE
    _check_plan(planner, view, prediction, plan)


def test_fast_neighbour_from_behind_blocks_the_lane_change(planner):
    view, episode = view_of("overtake", 10.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    front = lane_pose(episode.lanes, s0 + 30.0)
    behind = lane_pose(episode.lanes, s0 - 12.0, lane="left")
    prediction = straight_prediction([front, behind], [4.0, 16.0])
    plan = planner.plan(view, prediction)
    # The ego keeps its whole body in its own lane until the neighbour is past it: either it does not change
    # lanes, or it begins a slow (comfortable, > 5 s) change that crosses the lane line behind the neighbour.
    traj = plan.trajectory
    neighbour_rear = (s0 - 12.0 + 16.0 * np.asarray(traj.t)) - 2.25
    alongside = neighbour_rear < np.asarray(traj.s) + 0.5 * view.ego_length
    body_left = np.asarray(traj.l) + 0.5 * view.ego_width
    assert np.all(body_left[alongside] <= 0.5 * episode.lanes.width), plan.decision
    if plan.decision in (Decision.LEFT_CHANGE, Decision.RIGHT_CHANGE, Decision.OVERTAKE):
        assert plan.diagnostics["discomfort"] == 0.0
    _check_plan(planner, view, prediction, plan)
    # Once the neighbour is far ahead, the same front obstacle is overtaken.
    passed = lane_pose(episode.lanes, s0 + 60.0, lane="left")
    later = planner.plan(view, straight_prediction([front, passed], [4.0, 16.0]))
    assert later.decision is Decision.LEFT_CHANGE


def _oncoming(episode, distance_to_crossing: float, speed: float) -> Prediction:
    """The oncoming vehicle predicted along its lane (constant speed, the map's path), one mode."""
    from ffjax.world import path_crossing, reference_path
    net = episode.setup.loaded.scenario.lanelet_network
    path = reference_path(net, episode.setup.obstacles[0].route)
    _, s_cross = path_crossing(episode.lanes.path, path)
    s = s_cross - distance_to_crossing + speed * 0.2 * np.arange(61)
    x, y, theta, _, _ = path.interpolate(s)
    xy = np.stack([x, y], -1)[None, None]
    return Prediction(0.2 * np.arange(61), xy, theta[None, None], np.ones((1, 1)), np.array([5.0]),
                      np.array([2.0]), np.array([1]))


@pytest.mark.parametrize("name", ["left_turn", "straight"])
def test_intersection_yields_to_a_crossing_oncoming_vehicle(planner, name):
    view, episode = view_of(name, 6.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    arrival = (episode.conflict_s[0] - s0) / 6.0           # when the ego would reach the conflict zone
    # A slow oncoming vehicle (4 m/s) reaches the crossing at the same time and occupies it for ~3 s.
    prediction = _oncoming(episode, 4.0 * arrival, 4.0)
    plan = planner.plan(view, prediction)
    assert plan.decision in (Decision.YIELD, Decision.STOP)
    _check_plan(planner, view, prediction, plan)
    far = _oncoming(episode, 200.0, 8.9)
    planner.reset()            # another situation, not the next cycle: no switch cost from the yield above
    go = planner.plan(view, far)
    assert go.decision is Decision.FOLLOW
    _check_plan(planner, view, far, go)


def test_no_plan_at_any_level_falls_back(planner):
    view, episode = view_of("overtake", 14.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    # A wall of stationary obstacles across every lane 8 m ahead: nothing can avoid it.
    poses = [lane_pose(episode.lanes, s0 + 8.0)]
    x, y, yaw = poses[0]
    for off in (-3.6, 3.6, 7.2):
        poses.append((x - off * np.sin(yaw), y + off * np.cos(yaw), yaw))
    plan = planner.plan(view, straight_prediction(poses, [0.0] * 4))
    assert plan.is_fallback and plan.decision is Decision.FALLBACK
    assert plan.diagnostics["fallback"] and plan.diagnostics["level"] == planner.config.max_level
    assert np.all(np.diff(plan.trajectory.v) <= 1e-6) and plan.trajectory.v[-1] == pytest.approx(0.0, abs=1e-6)


def test_inspectable_problem_files(tmp_path):
    planner = FFStreamsPlanner(PlannerConfig(write_problems=tmp_path))
    view, episode = view_of("overtake", 13.0)
    planner.plan(view, Prediction.empty(0.2 * np.arange(61)))
    problems = sorted(tmp_path.glob("*.pddl"))
    plans = sorted(tmp_path.glob("*.plan"))
    assert problems and plans
    text = problems[0].read_text()
    assert "(:goal" in text and "(safe_end" in text and "traj_cost" in text
    assert "(keep_speed q0" in plans[0].read_text()


class _CompileCounter(logging.Handler):
    def __init__(self):
        super().__init__()
        self.count = 0

    def emit(self, record):
        if "Compiling" in record.getMessage() or "compiling" in record.getMessage():
            self.count += 1


def test_no_recompilation_over_fifty_cycles(planner):
    view, episode = view_of("overtake", 12.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    rng = np.random.default_rng(0)

    def prediction(k):
        front = lane_pose(episode.lanes, s0 + 20.0 + rng.uniform(0, 40))
        behind = lane_pose(episode.lanes, s0 - rng.uniform(5, 40), lane="left")
        return straight_prediction([front, behind], [rng.uniform(0, 6), rng.uniform(8, 16)])

    planner.warmup(view, prediction(0))
    for k in range(3):                     # every level and the emergency level once
        planner.plan(view, prediction(k))
    counter = _CompileCounter()
    logger = logging.getLogger("jax")
    logger.addHandler(counter)
    jax.config.update("jax_log_compiles", True)
    try:
        levels = set()
        for k in range(50):
            plan = planner.plan(view, prediction(k))
            levels.add(plan.diagnostics["level"])
    finally:
        jax.config.update("jax_log_compiles", False)
        logger.removeHandler(counter)
    assert counter.count == 0, f"{counter.count} compilations during 50 cycles (levels seen: {levels})"


def test_stream_set_restriction_is_respected():
    """Without the lane-change streams the slow front obstacle is followed, not overtaken."""
    import dataclasses
    planner = FFStreamsPlanner(dataclasses.replace(PlannerConfig(), streams=("follow", "yield", "stop")))
    view, episode = view_of("overtake", 13.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    plan = planner.plan(view, straight_prediction([lane_pose(episode.lanes, s0 + 30.0)], [4.0]))
    assert plan.decision in (Decision.YIELD, Decision.FALLBACK)
    assert plan.diagnostics["maneuvers"] in ("yield", "")
    with pytest.raises(ValueError, match="streams"):
        PlannerConfig(streams=("teleport",))
