"""The fast inference path predicts what the original model code predicted (≤ 1e-4 m, same checkpoint).

``data/qcnet_reference.npz`` was written once by the model code *before* the
inference speed-ups (commit 4492242) with ``python tests/predict/test_qcnet_reference.py --write``:
the shipped checkpoint's native-grid modes for real scenes built like
``experiments/bench_prediction.py`` does (16 obstacles nearest the scene centre,
agents entering mid-window included) plus a scene without a map and a small one.
Positions are stored relative to each obstacle's current position (float32 has
~1e-5 m resolution there, not at map coordinates of 1e3–1e4 m).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from ffjax.predict import QCNetPredictor
from ffjax.world import ObstacleHistory, histories, load_scenario, map_features, obstacle_tracks

FIXTURE = Path(__file__).resolve().parent / "data" / "qcnet_reference.npz"
# (file, now s, agents, with map)
SCENES = (("USA_US101-22_1_T-1.xml", 3.0, 16, True), ("DEU_AachenHeckstrasse-1_30300_T-600.xml", 3.0, 16, True),
          ("CHN_SIND-834_1052_T-1127.cr.xml", 4.0, 16, True), ("USA_US101-26_1_T-1.xml", 2.0, 16, False),
          ("DEU_AachenHeckstrasse-1_30300_T-600.xml", 5.0, 3, True))
TOLERANCE_M = 1e-4


def reference_scenes(scenarios_dir: Path):
    """(name, history, map features or None) of every entry of ``SCENES``."""
    cache = {}
    for i, (name, now, agents, with_map) in enumerate(SCENES):
        if name not in cache:
            sc = load_scenario(scenarios_dir / name).scenario
            cache[name] = ([tr for tr in obstacle_tracks(sc, dt=0.1) if len(tr.t) > 1],
                           map_features(sc.lanelet_network))
        tracks, mf = cache[name]
        h = histories(tracks, now, duration=2.0, dt=0.1)
        ok = np.flatnonzero(h.valid[:, -1])
        centre = h.xy[ok, -1].mean(axis=0)
        pick = ok[np.argsort(np.linalg.norm(h.xy[ok, -1] - centre, axis=1), kind="stable")[:agents]]
        hist = ObstacleHistory(h.ids[pick], h.t, h.xy[pick], h.yaw[pick], h.v[pick], h.valid[pick],
                               h.length[pick], h.width[pick])
        yield f"scene{i}", hist, (mf if with_map else None)


def native_outputs(predictor: QCNetPredictor, scenarios_dir: Path) -> dict[str, np.ndarray]:
    out = {}
    for key, hist, mf in reference_scenes(scenarios_dir):
        nat = predictor.predict_native(hist, mf)
        out[f"{key}_rows"] = nat["rows"]
        out[f"{key}_dxy"] = (nat["xy"] - nat["xy0"][:, None, None]).astype(np.float32)
        out[f"{key}_prob"] = nat["prob"].astype(np.float32)
    return out


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    assert FIXTURE.is_file(), f"missing fixture {FIXTURE}"
    with np.load(FIXTURE) as z:
        return dict(z)


def test_fixture_covers_mid_window_entries_and_no_map(reference):
    assert len([k for k in reference if k.endswith("_rows")]) == len(SCENES)
    assert reference["scene0_dxy"].shape == (16, 6, 60, 2)
    assert reference["scene4_dxy"].shape == (3, 6, 60, 2)


def test_fast_path_matches_reference(scenarios_dir, reference):
    predictor = QCNetPredictor.from_checkpoint()
    for rep in range(2):  # the second pass runs on the cached map encoding
        new = native_outputs(predictor, scenarios_dir)
        for key, ref in reference.items():
            if key.endswith("_rows"):
                np.testing.assert_array_equal(new[key], ref, err_msg=key)
            elif key.endswith("_dxy"):
                err = np.abs(new[key].astype(np.float64) - ref).max()
                assert err <= TOLERANCE_M, f"{key} (pass {rep}): max deviation {err:.2e} m"
            else:
                np.testing.assert_allclose(new[key], ref, atol=1e-5, err_msg=key)


def test_map_cache_is_keyed_by_map(scenarios_dir, reference):
    """Two different maps in turn on one predictor: each scene still matches (no stale cache)."""
    predictor = QCNetPredictor.from_checkpoint()
    scenes = list(reference_scenes(scenarios_dir))
    for key, hist, mf in scenes[:3] + scenes[:3][::-1]:
        dxy = predictor.predict_native(hist, mf)
        dxy = dxy["xy"] - dxy["xy0"][:, None, None]
        assert np.abs(dxy - reference[f"{key}_dxy"]).max() <= TOLERANCE_M, key


if __name__ == "__main__" and "--write" in sys.argv:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import torch
    from conftest import find_shared_dir  # tests/conftest.py
    torch.set_num_threads(1)
    shared = find_shared_dir()
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(FIXTURE, **native_outputs(QCNetPredictor.from_checkpoint(), shared / "scenarios"))
    print(f"wrote {FIXTURE} ({FIXTURE.stat().st_size / 1024:.0f} KB)")
