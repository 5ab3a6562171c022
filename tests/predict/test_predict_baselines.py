"""Kinematic and ground-truth baselines, the time grid and the yaw hand-off."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.predict import (
    ConstantAccelerationPredictor,
    ConstantVelocityPredictor,
    GroundTruthPredictor,
    Prediction,
    resample_modes,
    time_grid,
    trajectory_yaw,
)
from ffjax.world import ObstacleHistory, ObstacleTrack, histories


def _track(oid=7, *, v=12.0, a=0.0, yaw=0.4, n=120, dt=0.1):
    t = dt * np.arange(n)
    s = v * t + 0.5 * a * t ** 2
    return ObstacleTrack(oid, t, 3.0 + s * np.cos(yaw), -2.0 + s * np.sin(yaw), np.full(n, yaw), v + a * t,
                         np.full(n, a), 4.5, 1.8)


def test_time_grid_and_bad_input():
    np.testing.assert_allclose(time_grid(0.2, 4), [0.0, 0.2, 0.4, 0.6])
    with pytest.raises(ValueError, match="dt"):
        time_grid(0.0, 3)
    with pytest.raises(ValueError, match="num_steps"):
        time_grid(0.2, 0)


def test_constant_velocity_reproduces_a_straight_constant_speed_track_exactly():
    tr = _track()
    hist = histories([tr], now=3.0, duration=2.0, dt=0.1)
    pred = ConstantVelocityPredictor().predict(hist, None, dt=0.2, num_steps=26)
    truth = [tr.state_at(3.0 + t) for t in pred.t]
    np.testing.assert_allclose(pred.xy[0, 0, :, 0], [s["x"] for s in truth], atol=1e-4)
    np.testing.assert_allclose(pred.xy[0, 0, :, 1], [s["y"] for s in truth], atol=1e-4)
    np.testing.assert_allclose(pred.yaw[0, 0], 0.4, atol=1e-6)
    assert pred.xy.shape == (1, 1, 26, 2) and pred.prob.tolist() == [[1.0]]


def test_constant_acceleration_follows_a_braking_track_and_stops():
    tr = _track(v=10.0, a=-2.0, n=60)
    hist = histories([tr], now=3.0, duration=2.0, dt=0.1)
    pred = ConstantAccelerationPredictor().predict(hist, None, dt=0.1, num_steps=11)
    truth = [tr.state_at(3.0 + t) for t in pred.t[:10]]
    np.testing.assert_allclose(pred.xy[0, 0, :10, 0], [s["x"] for s in truth], atol=2e-3)
    far = ConstantAccelerationPredictor().predict(hist, None, dt=0.5, num_steps=20)
    steps = np.linalg.norm(np.diff(far.xy[0, 0], axis=0), axis=1)
    assert steps[-1] < 1e-6  # v = 4 m/s at now, a = -2: stopped after 2 s, never reverses


def test_ground_truth_returns_the_recorded_future_and_extrapolates():
    tr = _track(n=50)
    hist = histories([tr], now=3.0, duration=2.0, dt=0.1)
    pred = GroundTruthPredictor([tr]).predict(hist, None, dt=0.2, num_steps=20)  # to 6.8 s, track ends at 4.9 s
    expected_x = 3.0 + 12.0 * (3.0 + pred.t) * np.cos(0.4)
    np.testing.assert_allclose(pred.xy[0, 0, :, 0], expected_x, atol=1e-4)


def test_obstacle_not_observed_now_holds_its_last_state():
    gone = _track(oid=1, n=20)  # ends at 1.9 s
    here = _track(oid=2)
    hist = histories([gone, here], now=3.0, duration=2.0, dt=0.1)
    for predictor in (ConstantVelocityPredictor(), ConstantAccelerationPredictor(), GroundTruthPredictor([gone, here])):
        pred = predictor.predict(hist, None, dt=0.2, num_steps=10)
        assert pred.xy.shape[0] == 2
        np.testing.assert_allclose(pred.xy[0, 0], np.repeat([[gone.x[-1], gone.y[-1]]], 10, 0), atol=1e-4)


def test_history_shape_errors_name_the_field():
    hist = histories([_track()], now=3.0)
    broken = ObstacleHistory(hist.ids, hist.t, hist.xy[:, :-1], hist.yaw, hist.v, hist.valid, hist.length, hist.width)
    with pytest.raises(ValueError, match="history.xy"):
        ConstantVelocityPredictor().predict(broken, None, dt=0.2, num_steps=5)


def test_resample_modes_interpolates_and_extrapolates_with_final_velocity():
    native = np.zeros((1, 1, 60, 2))
    native[0, 0, :, 0] = 2.0 * 0.1 * np.arange(1, 61)  # 2 m/s for 6 s
    xy = resample_modes(native, np.zeros((1, 2)), 0.1, time_grid(0.2, 51))  # 10 s
    np.testing.assert_allclose(xy[0, 0, :, 0], 2.0 * time_grid(0.2, 51), atol=1e-9)


def test_trajectory_yaw_follows_a_circle_and_holds_at_standstill():
    t = np.linspace(0, 2, 21)
    xy = np.stack([10 * np.sin(0.5 * t), 10 * (1 - np.cos(0.5 * t))], -1)
    yaw = trajectory_yaw(xy[None], np.zeros(1))[0]
    np.testing.assert_allclose(yaw[1:-1], 0.5 * t[1:-1], atol=1e-3)
    still = trajectory_yaw(np.zeros((1, 5, 2)), np.array([1.2]))
    np.testing.assert_allclose(still, 1.2)


def test_prediction_top_modes_are_distinct_on_the_planner_grid():
    pred = Prediction(time_grid(0.2, 3), np.random.default_rng(0).normal(size=(2, 6, 3, 2)), np.zeros((2, 6, 3)),
                      np.full((2, 6), 1 / 6), np.ones(2), np.ones(2), np.arange(2))
    top = pred.top_modes(2)
    assert top.xy.shape == (2, 2, 3, 2)
    assert not np.allclose(top.xy[:, 0], top.xy[:, 1])
