"""Synthetic scenes for the predictor tests (no data needed)."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.predict import QCNetConfig
from ffjax.world import MapFeatures, ObstacleHistory

# A very small model for invariance and overfitting tests (fast on 2 shared CPU cores).
MICRO = QCNetConfig(hidden=16, heads=2, head_dim=8, bands=4, hist_steps=11, future_steps=30, time_span=4,
                    t2m_steps=8, anchor_stride=5, dropout=0.0)


def straight_map(n_lanes: int = 2, length: float = 60.0, *, segments: int = 5, piece: float = 20.0) -> MapFeatures:
    """Parallel straight lanes along +x (3.5 m wide), split into ``piece``-m pieces, with a lane graph."""
    centre, left, right, lid = [], [], [], []
    edges, types = [], []
    n_pieces = int(length // piece)
    for lane in range(n_lanes):
        y = 3.5 * lane
        for i in range(n_pieces):
            x = np.linspace(i * piece, (i + 1) * piece, segments + 1)
            centre.append(np.stack([x, np.full_like(x, y)], 1))
            left.append(np.stack([x, np.full_like(x, y + 1.75)], 1))
            right.append(np.stack([x, np.full_like(x, y - 1.75)], 1))
            lid.append(lane)
            k = lane * n_pieces + i
            if i:
                edges += [(k - 1, k), (k, k - 1)]
                types += [1, 2]
            if lane:
                edges += [(k - n_pieces, k), (k, k - n_pieces)]
                types += [4, 3]
    n = len(lid)
    return MapFeatures(np.array(lid), np.array(centre), np.array(left), np.array(right), np.ones(n, np.int64),
                       np.ones(n, np.int64), np.zeros(n, bool), np.array(edges).reshape(-1, 2),
                       np.array(types, dtype=np.int64))


def random_history(rng: np.random.Generator, m: int, h: int, *, dt: float = 0.1) -> ObstacleHistory:
    """``m`` agents driving roughly along +x with small curvature, all valid."""
    t = dt * np.arange(h) - dt * (h - 1)
    x0, y0 = rng.uniform(0, 40, m), rng.uniform(-1, 5, m)
    v = rng.uniform(3, 12, m)
    omega = rng.uniform(-0.1, 0.1, m)
    yaw = omega[:, None] * (t[None] - t[0])
    xy = np.stack([x0[:, None] + np.cumsum(v[:, None] * np.cos(yaw) * dt, 1),
                   y0[:, None] + np.cumsum(v[:, None] * np.sin(yaw) * dt, 1)], -1)
    return ObstacleHistory(np.arange(m), t, xy, yaw, np.repeat(v[:, None], h, 1), np.ones((m, h), bool),
                           np.full(m, 4.5), np.full(m, 1.8))


def transform_history(hist: ObstacleHistory, phi: float, shift: np.ndarray) -> ObstacleHistory:
    rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    return ObstacleHistory(hist.ids, hist.t, hist.xy @ rot.T + shift, hist.yaw + phi, hist.v, hist.valid,
                           hist.length, hist.width)


def transform_map(mf: MapFeatures, phi: float, shift: np.ndarray) -> MapFeatures:
    rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    return MapFeatures(mf.lanelet_id, mf.centre @ rot.T + shift, mf.left @ rot.T + shift, mf.right @ rot.T + shift,
                       mf.left_marking, mf.right_marking, mf.is_intersection, mf.edges, mf.edge_type)


@pytest.fixture
def micro_config() -> QCNetConfig:
    return MICRO


@pytest.fixture
def scene_tools():
    """Namespace of the synthetic-scene helpers above."""
    class Tools:
        pass
    tools = Tools()
    for fn in (straight_map, random_history, transform_history, transform_map):
        setattr(tools, fn.__name__, staticmethod(fn))
    return tools


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """One intra-op thread: on a shared 2-core machine OpenMP spinning makes 2 threads far slower."""
    import torch
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
