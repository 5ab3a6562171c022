"""Braking leaders (``ffjax/planner/_braking.py``): the speed tracker's slope, the re-timed prediction against
closed forms, and closed loop on a real map: a recorded leader braking hard in front of the ego, which constant
velocity prediction alone runs into."""
from __future__ import annotations

import numpy as np
import pytest
from recorded_traffic import emptied_scenario, recorded_car

from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.planner._braking import MIN_SPAN, SpeedTracker, braking_leaders, with_braking_leaders
from ffjax.predict import ConstantVelocityPredictor, Prediction
from ffjax.sim import run_scenario
from ffjax.world import FrenetState, project, scenario_route

BASE_FILE = "USA_US101-9_3_T-1.xml"      # 0.1 s, goal: be on the map at step 80; 15.1 m/s start, straight lanes


# -- the tracker ---------------------------------------------------------------------------------------------
def test_the_tracker_fits_the_slope_of_the_speeds_it_saw_and_needs_a_span():
    tracker = SpeedTracker()
    ids = np.array([7, 9])
    for k in range(4):
        t = 0.2 * k
        tracker.update(t, ids, np.array([20.0 - 5.0 * t, 10.0 + 1.0 * t]))
        accel = tracker.acceleration(np.array([7, 9, 11]))
        if t < MIN_SPAN:
            assert np.isnan(accel).all()
        else:
            np.testing.assert_allclose(accel[:2], [-5.0, 1.0], atol=1e-9)
            assert np.isnan(accel[2])      # never seen


def test_noisy_speeds_are_no_deceleration_but_a_steady_brake_under_the_same_noise_is():
    jitter = np.array([0.0, 0.8, -0.7, 0.6, -0.8, 0.7])           # recorded speeds jump by ~1.5 m/s per cycle
    times = 0.2 * np.arange(len(jitter))
    noisy, braking = SpeedTracker(), SpeedTracker()
    for t, e in zip(times, jitter):
        noisy.update(t, np.array([1]), np.array([12.0 - 3.0 * t + e]))
        braking.update(t, np.array([1]), np.array([12.0 - 6.0 * t + 0.02 * e]))
    assert noisy.acceleration(np.array([1]))[0] == 0.0
    np.testing.assert_allclose(braking.acceleration(np.array([1])), [-6.0], atol=0.1)


def test_the_tracker_forgets_old_samples_and_restarts_on_a_time_going_back():
    tracker = SpeedTracker(window=1.0)
    for k in range(11):                    # 0..2 s: speed falls at 2 m/s² until 1 s, then holds
        t = 0.2 * k
        tracker.update(t, np.array([3]), np.array([10.0 - 2.0 * min(t, 1.0)]))
    np.testing.assert_allclose(tracker.acceleration(np.array([3])), [0.0], atol=1e-9)   # only 1..2 s are kept
    tracker.update(0.0, np.array([3]), np.array([10.0]))                               # a new episode
    assert np.isnan(tracker.acceleration(np.array([3]))).all()


# -- the re-timed prediction ---------------------------------------------------------------------------------
def _prediction(xy: np.ndarray, yaw: np.ndarray, dt: float) -> Prediction:
    m, k, s, _ = xy.shape
    return Prediction(dt * np.arange(s), xy, yaw, np.full((m, k), 1.0 / k), np.full(m, 4.5), np.full(m, 1.8),
                      np.arange(m))


def test_a_braking_leader_covers_the_braking_distance_along_its_own_path_and_the_others_are_untouched():
    dt, steps, v0, decel = 0.1, 61, 20.0, 5.0
    t = dt * np.arange(steps)
    straight = np.stack([10.0 + v0 * t, np.full(steps, 2.0)], -1)
    radius = 50.0                                         # an arc at v0: angle v0·t/R
    arc = np.stack([radius * np.sin(v0 * t / radius), radius * (1 - np.cos(v0 * t / radius))], -1)
    xy = np.stack([straight[None], arc[None], straight[None] + [0.0, 5.0]]).astype(np.float32)   # [3,1,S,2]
    yaw = np.stack([np.zeros(steps), v0 * t / radius, np.zeros(steps)])[:, None].astype(np.float32)
    pred = _prediction(xy, yaw, dt)
    out = with_braking_leaders(pred, np.array([True, True, False]), np.array([-decel, -decel, -decel]))
    tau = np.minimum(t, v0 / decel)
    braked = v0 * tau - 0.5 * decel * tau ** 2            # stops after 4 s, 40 m on
    np.testing.assert_allclose(out.xy[0, 0, :, 0], 10.0 + braked, atol=2e-3)
    np.testing.assert_allclose(out.xy[0, 0, :, 1], 2.0, atol=1e-6)
    angle = braked / radius                                # on the arc, the braking distance along it
    np.testing.assert_allclose(out.xy[1, 0], np.stack([radius * np.sin(angle), radius * (1 - np.cos(angle))], -1),
                               atol=0.02)                   # chords of 2 m on a 50 m radius: 1 cm off the arc
    np.testing.assert_allclose(out.yaw[1, 0], angle, atol=2e-3)
    np.testing.assert_array_equal(out.xy[2], pred.xy[2])
    np.testing.assert_array_equal(out.prob, pred.prob)


def test_a_leader_is_never_put_ahead_of_its_prediction():
    dt, steps = 0.1, 41
    t = dt * np.arange(steps)
    v = np.maximum(12.0 - 4.0 * t, 0.0)                  # predicted to brake at 4 m/s² already
    x = np.concatenate([[0.0], np.cumsum(0.5 * dt * (v[1:] + v[:-1]))])
    xy = np.stack([x, np.zeros(steps)], -1)[None, None].astype(np.float32)
    pred = _prediction(xy, np.zeros((1, 1, steps), np.float32), dt)
    out = with_braking_leaders(pred, np.array([True]), np.array([-1.0]))     # a milder estimate
    assert (out.xy[0, 0, :, 0] <= pred.xy[0, 0, :, 0] + 1e-4).all()
    np.testing.assert_allclose(out.xy[0, 0, -1, 0], pred.xy[0, 0, -1, 0], atol=1e-3)


class _Scene:
    def __init__(self, s, v, lanes, s0=0.0):
        self.obstacle_s, self.obstacle_v, self.obstacle_lane = np.array(s), np.array(v), lanes
        self.start = FrenetState(*(np.float64(x) for x in (s0, 10.0, 0.0, 0.0, 0.0, 0.0)))


def test_only_moving_braking_obstacles_ahead_in_a_lane_are_leaders():
    scene = _Scene(s=[30.0, 30.0, -20.0, 30.0, 30.0, 30.0], v=[10.0, 10.0, 10.0, 10.0, 0.0, 10.0],
                   lanes=["init", "off", "init", "left", "init", "right"])
    accel = np.array([-3.0, -3.0, -3.0, -1.0, -3.0, np.nan])
    np.testing.assert_array_equal(braking_leaders(scene, accel, 1.5), [True, False, False, False, False, False])


# -- closed loop on a real map -------------------------------------------------------------------------------
def _braking_leader(route, problem, dt: float, *, ahead: float, speed: float, decel: float, brake_at: float,
                    steps: int = 100):
    """A car ``ahead`` m in front of the ego's start in its lane at ``speed`` m/s that brakes at ``decel`` m/s²
    to a stop from ``brake_at`` s on (recorded: it does not react)."""
    path = route.lanes.path
    s0, l0 = project(path, *(float(c) for c in problem.initial_state.position))
    t = dt * np.arange(steps + 1)
    tau = np.clip(t - brake_at, 0.0, speed / decel)
    v = np.where(t < brake_at, speed, np.maximum(speed - decel * (t - brake_at), 0.0))
    s = float(s0) + ahead + speed * np.minimum(t, brake_at) + speed * tau - 0.5 * decel * tau ** 2
    return recorded_car(950, path, int(problem.initial_state.time_step), s, v, float(l0))


@pytest.fixture(scope="module")
def braking_scenario(shared_scenario):
    loaded = emptied_scenario(shared_scenario(BASE_FILE))
    problem = loaded.planning_problem()
    route = scenario_route(loaded.scenario.lanelet_network, problem)
    v0 = float(problem.initial_state.velocity)
    # 15 m ahead (10.5 m bumper to bumper), 3 m/s faster than the ego, then a 6 m/s² brake to a stop from 0.5 s
    # (CHN_Tianjin-12_28's leader: 20 m ahead, 5 m/s faster, 5.9 m/s² from 32 m/s).
    loaded.scenario.add_objects(_braking_leader(route, problem, loaded.dt, ahead=15.0, speed=v0 + 3.0, decel=6.0,
                                                brake_at=0.5))
    return loaded


def test_the_ego_stops_behind_a_hard_braking_leader_that_constant_velocity_alone_runs_into(braking_scenario):
    episode = run_scenario(braking_scenario, FFStreamsPlanner(), ConstantVelocityPredictor(), check=False)
    assert episode.outcome not in ("collision", "rear_ended"), episode.reason
    blind = FFStreamsPlanner(PlannerConfig(braking_leaders=False))
    episode = run_scenario(braking_scenario, blind, ConstantVelocityPredictor(), check=False)
    assert episode.outcome == "collision", episode.reason     # the scenario is one that needs the tracker


@pytest.mark.parametrize("decel", [0.0, -1.0, float("nan")])
def test_a_braking_threshold_that_is_not_positive_is_refused(decel):
    with pytest.raises(ValueError, match="braking_decel"):
        PlannerConfig(braking_decel=decel)
