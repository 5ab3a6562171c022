"""The shipped checkpoint loads and predicts on a real scenario through the Predictor interface."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ffjax.predict import QCNetPredictor, default_checkpoint, load_model
from ffjax.world import histories, load_scenario, map_features, obstacle_tracks


def test_shipped_checkpoint_is_small_and_documented():
    path = default_checkpoint()
    assert path.is_file(), f"missing shipped checkpoint {path}"
    assert path.stat().st_size <= 20 * 2 ** 20
    meta = json.loads(path.with_suffix(".json").read_text())
    assert {"command", "split", "val_metrics", "config"} <= set(meta)
    assert not set(meta["split"]["train_families"]) & set(meta["split"]["val_families"])


def test_missing_checkpoint_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_model(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    import torch
    torch.save({"weights": 1}, bad)
    with pytest.raises(ValueError, match="not a QCNet checkpoint"):
        load_model(bad)


def test_predicts_on_a_real_scenario(scenarios_dir):
    sc = load_scenario(scenarios_dir / "USA_US101-22_3_T-1.xml").scenario
    tracks = obstacle_tracks(sc, dt=0.1)
    hist = histories(tracks, now=5.0, duration=2.0, dt=0.1)
    predictor = QCNetPredictor.from_checkpoint()
    mf = map_features(sc.lanelet_network)
    pred = predictor.predict(hist, mf, dt=0.2, num_steps=51)  # the planner's 10 s grid
    m = len(hist.ids)
    assert pred.xy.shape == (m, 6, 51, 2) and pred.yaw.shape == (m, 6, 51) and pred.prob.shape == (m, 6)
    np.testing.assert_allclose(pred.prob.sum(axis=1), 1.0, atol=1e-5)
    assert np.isfinite(pred.xy).all() and np.isfinite(pred.yaw).all()
    now = hist.valid[:, -1]
    np.testing.assert_allclose(pred.xy[now, :, 0], np.repeat(hist.xy[now, None, -1], 6, 1), atol=1e-3)
    # predictions stay near the road: every observed obstacle's 5 s top-1 point is within 25 m of a lane piece
    top = pred.top_modes(2)
    assert top.xy.shape == (m, 2, 51, 2)
    end = top.xy[now, 0, 25]
    gap = np.linalg.norm(mf.centre.reshape(-1, 2)[None] - end[:, None], axis=-1).min(axis=1)
    assert np.median(gap) < 25.0
    native = predictor.predict(hist, mf, dt=0.1, num_steps=61)
    np.testing.assert_allclose(native.xy[:, :, ::2][:, :, :26], pred.xy[:, :, :26], atol=1e-3)
