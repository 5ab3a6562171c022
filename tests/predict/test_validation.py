"""Prediction and history validation: refusals name the field; one bad agent never poisons the others."""
from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest

from ffjax.predict import (
    ConstantAccelerationPredictor,
    ConstantVelocityPredictor,
    Prediction,
    QCNetPredictor,
    checked_history,
    time_grid,
)
from ffjax.world import HistoryError, HistoryWarning, InputError, ObstacleHistory, PredictionError


def _prediction(t, *, m=1, length=4.5, width=1.8, xy_fill=0.0):
    s = len(t)
    return Prediction(np.asarray(t, float), np.full((m, 1, s, 2), xy_fill), np.zeros((m, 1, s)), np.ones((m, 1)),
                      np.full(m, length), np.full(m, width), np.arange(m) + 10)


T = time_grid(0.2, 11)


def test_valid_prediction_and_error_types():
    pred = _prediction(T)
    assert pred.dt == pytest.approx(0.2)
    assert issubclass(PredictionError, InputError) and issubclass(InputError, ValueError)


@pytest.mark.parametrize("t,match", [
    (np.r_[0.0, np.full(10, np.nan)], r"Prediction\.t\[1\] = nan: must be finite"),
    (T + 1.0, r"Prediction\.t\[0\] = 1: must be 0"),
    (np.r_[T[:5], T[5:] + 0.1], r"Prediction\.t: not uniform: step 4"),
    (np.zeros(11), r"Prediction\.t\[1\] - t\[0\] = 0: time step must be positive"),
    (T[:1], r"Prediction\.t: 1 obstacles need at least 2 time steps, got 1"),
    (T[:0], r"Prediction\.t: 1 obstacles need at least 2 time steps, got 0"),
])
def test_bad_time_grid_is_refused(t, match):
    with pytest.raises(PredictionError, match=match):
        _prediction(t)


def test_time_grid_without_obstacles_may_be_short():
    assert Prediction.empty(T[:1]).num_obstacles == 0
    assert Prediction.empty(T[:0]).num_obstacles == 0


@pytest.mark.parametrize("field,kw", [("length", dict(length=-4.5)), ("width", dict(width=-1.8)),
                                      ("length", dict(length=0.0)), ("width", dict(width=0.0))])
def test_sizes_must_be_positive(field, kw):
    match = rf"Prediction\.{field}\[0\] = -?[0-9.]+: must be > 0 m \(obstacle id 10\)"
    with pytest.raises(PredictionError, match=match):
        _prediction(T, **kw)


def test_non_finite_values_name_row_and_id():
    with pytest.raises(PredictionError, match=r"Prediction\.xy: NaN or inf for obstacle row 0 \(id 10\)"):
        _prediction(T, xy_fill=np.inf)


# -- histories ----------------------------------------------------------------------------------------

def _history(m=3, h=21, dt=0.1, speed=10.0):
    """``m`` agents driving along +x at ``speed``, 4 m apart laterally, observed at every step."""
    t = -dt * np.arange(h)[::-1]
    x = speed * (t - t[0])
    xy = np.stack([np.broadcast_to(x, (m, h)), np.broadcast_to(4.0 * np.arange(m)[:, None], (m, h))], -1)
    return ObstacleHistory(ids=np.arange(m) + 100, t=t, xy=xy.copy(), yaw=np.zeros((m, h)), v=np.full((m, h), speed),
                           valid=np.ones((m, h), bool), length=np.full(m, 4.5), width=np.full(m, 1.8))


def test_clean_history_is_returned_as_is():
    hist = _history()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert checked_history(hist) is hist


@pytest.mark.parametrize("field,step", [("xy", 7), ("yaw", 20), ("v", 0)])
def test_one_bad_step_is_dropped_with_a_warning_naming_the_agent(field, step):
    hist = _history()
    values = getattr(hist, field).copy()
    values[1, step] = np.nan
    bad = replace(hist, **{field: values})
    with pytest.warns(HistoryWarning, match=rf"history agent id 101 \(row 1\): NaN/inf {field} at steps \[{step}\]"):
        clean = checked_history(bad)
    assert not clean.valid[1, step] and clean.valid.sum() == hist.valid.sum() - 1
    assert np.isfinite(clean.xy).all() and np.isfinite(clean.yaw).all() and np.isfinite(clean.v).all()
    np.testing.assert_array_equal(clean.xy[[0, 2]], hist.xy[[0, 2]])


def test_nan_at_invalid_steps_is_zeroed_silently():
    hist = _history()
    xy, valid = hist.xy.copy(), hist.valid.copy()
    xy[0, :5], valid[0, :5] = np.nan, False
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        clean = checked_history(replace(hist, xy=xy, valid=valid))
    assert np.isfinite(clean.xy).all() and not clean.valid[0, :5].any()


@pytest.mark.parametrize("predictor", [ConstantVelocityPredictor(), ConstantAccelerationPredictor()])
def test_kinematic_predictors_keep_the_other_agents_identical(predictor):
    hist = _history()
    good = predictor.predict(hist, None, dt=0.2, num_steps=11)
    xy = hist.xy.copy()
    xy[1, -1] = np.nan                                        # the agent's current state is NaN
    with pytest.warns(HistoryWarning, match="agent id 101"):
        bad = predictor.predict(replace(hist, xy=xy), None, dt=0.2, num_steps=11)
    np.testing.assert_array_equal(bad.xy[[0, 2]], good.xy[[0, 2]])
    # the bad agent holds its last finite observed state (0.1 s ago): still in the prediction, finite
    np.testing.assert_allclose(bad.xy[1, 0], np.broadcast_to(hist.xy[1, -2], bad.xy[1, 0].shape), atol=1e-4)


def test_qcnet_nan_agent_does_not_poison_the_others(micro_config, scene_tools):
    import torch

    from ffjax.predict import QCNet
    torch.manual_seed(0)
    predictor = QCNetPredictor(QCNet(micro_config))
    hist = _history(m=3, h=21)
    xy = hist.xy.copy()
    xy[1, 10, 0] = np.nan                                     # one NaN in one agent's past
    with pytest.warns(HistoryWarning, match=r"agent id 101 \(row 1\): NaN/inf xy at steps \[10\]"):
        pred = predictor.predict(replace(hist, xy=xy), scene_tools.straight_map(3), dt=0.2, num_steps=11)
    assert np.isfinite(pred.xy).all()                         # was: all agents NaN, PredictionError blaming xy


def test_history_shape_and_size_errors_name_the_field():
    hist = _history()
    with pytest.raises(HistoryError, match=r"history\.yaw: expected shape \(3, 21\)"):
        checked_history(replace(hist, yaw=hist.yaw[:, :-1]))
    with pytest.raises(HistoryError, match=r"history\.length\[2\] = nan: agent id 102: must be finite and > 0"):
        checked_history(replace(hist, length=np.array([4.5, 4.5, np.nan])))
    with pytest.raises(HistoryError, match=r"history\.width\[0\] = -1\.8: agent id 100"):
        checked_history(replace(hist, width=np.array([-1.8, 1.8, 1.8])))
    t = hist.t.copy()
    t[3] = np.inf
    with pytest.raises(HistoryError, match=r"history\.t\[3\] = inf: must be finite"):
        ConstantVelocityPredictor().predict(replace(hist, t=t), None, dt=0.2, num_steps=11)
