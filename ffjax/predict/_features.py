"""Scene samples for the model: agent histories on the model grid + nearby map pieces, and batching.

A sample is a dict of numpy arrays in a scene frame whose origin (float64) is
subtracted before the cast to float32, so large map coordinates cost no
accuracy. Invalid history steps are zeroed (the model masks them as well).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ffjax.world import LINE_MARKINGS, MapFeatures, ObstacleHistory, ObstacleTrack, histories

from ._config import QCNetConfig
from ._grid import check_history

__all__ = ["Window", "make_windows", "model_history", "scene_sample", "collate"]

CENTRE_TYPE = len(LINE_MARKINGS)
SIDE_LEFT, SIDE_RIGHT, SIDE_CENTRE = 0, 1, 2


@dataclass(frozen=True, eq=False)
class Window:
    """A training/evaluation window: history (model grid) + recorded future of M agents.

    ``future_xy [M,F,2]`` m at now + step_dt·(1..F), ``future_valid [M,F]`` bool.
    """

    history: ObstacleHistory
    future_xy: np.ndarray
    future_valid: np.ndarray


def model_history(history: ObstacleHistory, cfg: QCNetConfig) -> ObstacleHistory:
    """``history`` on the model grid (``hist_steps`` states at ``step_dt`` ending at now).

    Linear interpolation between observed steps; a grid step is valid when it
    lies within the agent's observed time span.
    """
    check_history(history)
    t_in = np.asarray(history.t, dtype=np.float64)
    t = t_in[-1] - cfg.step_dt * np.arange(cfg.hist_steps)[::-1]
    if len(t_in) >= cfg.hist_steps and np.allclose(t_in[-cfg.hist_steps:], t, atol=1e-6):
        sl = slice(len(t_in) - cfg.hist_steps, None)
        return ObstacleHistory(history.ids, t, history.xy[:, sl], history.yaw[:, sl], history.v[:, sl],
                               history.valid[:, sl], history.length, history.width)
    m = len(history.ids)
    xy, yaw, v = np.zeros((m, len(t), 2)), np.zeros((m, len(t))), np.zeros((m, len(t)))
    valid = np.zeros((m, len(t)), bool)
    for i in range(m):
        ok = np.asarray(history.valid[i], bool)
        if not ok.any():
            continue
        ts = t_in[ok]
        valid[i] = (t >= ts[0] - 1e-6) & (t <= ts[-1] + 1e-6)
        for arr, src in ((yaw, history.yaw), (v, history.v)):
            arr[i] = np.interp(t, ts, np.asarray(src[i])[ok])
        for c in (0, 1):
            xy[i, :, c] = np.interp(t, ts, np.asarray(history.xy[i, :, c])[ok])
    return ObstacleHistory(history.ids, t, xy, yaw, v, valid, history.length, history.width)


def _map_arrays(mf: MapFeatures | None, centres: np.ndarray, origin: np.ndarray, *, radius: float,
                max_polygons: int) -> dict[str, np.ndarray]:
    if mf is not None and mf.num_pieces and len(centres):
        dist = np.linalg.norm(mf.centre[:, :, None, :] - centres[None, None], axis=-1).min(axis=(1, 2))
        order = np.argsort(dist, kind="stable")
        order = order[dist[order] <= radius][:max_polygons]
        keep = np.zeros(mf.num_pieces, bool)
        keep[order] = True
        piece = np.flatnonzero(keep)
        mf = mf.subset(keep)
    else:
        mf = None
    if mf is None or mf.num_pieces == 0:
        z = np.zeros(0)
        return {"pl_pos": np.zeros((0, 2)), "pl_head": z, "pl_inter": np.zeros(0, np.int64),
                "pt_pos": np.zeros((0, 2)), "pt_head": z, "pt_mag": z, "pt_type": np.zeros(0, np.int64),
                "pt_side": np.zeros(0, np.int64), "pt_pl": np.zeros(0, np.int64),
                "pl_edges": np.zeros((2, 0), np.int64), "pl_edge_type": np.zeros(0, np.int64),
                "pl_piece": np.zeros(0, np.int64)}
    lines = np.stack([mf.left, mf.right, mf.centre], axis=1) - origin  # [L,3,Q+1,2]
    seg = lines[:, :, 1:] - lines[:, :, :-1]
    n, _, q, _ = seg.shape
    types = np.stack([mf.left_marking, mf.right_marking, np.full(n, CENTRE_TYPE)], axis=1)
    return {"pl_pos": (mf.position - origin), "pl_head": mf.orientation,
            "pl_inter": mf.is_intersection.astype(np.int64),
            "pt_pos": lines[:, :, :-1].reshape(-1, 2),
            "pt_head": np.arctan2(seg[..., 1], seg[..., 0]).reshape(-1),
            "pt_mag": np.linalg.norm(seg, axis=-1).reshape(-1),
            "pt_type": np.repeat(types, q, axis=1).reshape(-1).astype(np.int64),
            "pt_side": np.tile(np.repeat([SIDE_LEFT, SIDE_RIGHT, SIDE_CENTRE], q), n).astype(np.int64),
            "pt_pl": np.repeat(np.arange(n), 3 * q).astype(np.int64),
            "pl_edges": mf.edges.T.astype(np.int64).copy(), "pl_edge_type": mf.edge_type.astype(np.int64),
            "pl_piece": piece.astype(np.int64)}


def scene_sample(history: ObstacleHistory, map_features: MapFeatures | None, cfg: QCNetConfig, *,
                 future_xy: np.ndarray | None = None, future_valid: np.ndarray | None = None,
                 map_radius: float = 100.0, max_polygons: int = 96, dtype=np.float32) -> dict[str, np.ndarray]:
    """Model inputs of one scene (``history`` must already be on the model grid).

    Keys: ``pos [A,T,2]``, ``head [A,T]``, ``vel [A,T,2]``, ``valid [A,T]``, map keys
    (``pl_* [L]``, ``pt_* [Q]``, ``pl_edges [2,E]``; ``pl_piece [L]`` = each polygon's index in
    ``map_features``), ``origin [2]`` float64 and, when
    given, ``fut [A,F,2]``/``fut_valid [A,F]``. Map pieces within ``map_radius`` m of an
    agent's current position are kept, nearest first, at most ``max_polygons``. Float
    arrays are ``dtype`` (float64 for tight invariance tests).
    """
    valid = np.asarray(history.valid, bool)
    xy = np.asarray(history.xy, np.float64)
    now_ok = valid[:, -1]
    origin = xy[now_ok, -1].mean(axis=0) if now_ok.any() else np.zeros(2)
    pos = np.where(valid[..., None], xy - origin, 0.0)
    head = np.where(valid, np.asarray(history.yaw, np.float64), 0.0)
    speed = np.where(valid, np.asarray(history.v, np.float64), 0.0)
    out = {"pos": pos, "head": head, "valid": valid, "origin": origin,
           "vel": (speed[..., None] * np.stack([np.cos(head), np.sin(head)], -1))}
    out.update(_map_arrays(map_features, xy[now_ok, -1], origin, radius=map_radius, max_polygons=max_polygons))
    if future_xy is not None:
        fv = np.asarray(future_valid, bool)
        out["fut"] = np.where(fv[..., None], np.asarray(future_xy, np.float64) - origin, 0.0)
        out["fut_valid"] = fv
    return {k: v.astype(dtype) if k != "origin" and v.dtype.kind == "f" else v for k, v in out.items()}


def collate(samples: list[dict[str, np.ndarray]], device: str | torch.device = "cpu") -> dict[str, torch.Tensor]:
    """Concatenate scene samples into one batch with index offsets and ``agent_batch``/``pl_batch``."""
    if not samples:
        raise ValueError("collate: samples must not be empty")
    b: dict[str, list] = {}
    pl_off = 0
    for i, s in enumerate(samples):
        for key, val in s.items():
            if key == "origin":
                continue
            if key == "pt_pl":
                val = val + pl_off
            elif key == "pl_edges":
                val = val + pl_off
            b.setdefault(key, []).append(val)
        b.setdefault("agent_batch", []).append(np.full(len(s["pos"]), i, np.int64))
        b.setdefault("pl_batch", []).append(np.full(len(s["pl_pos"]), i, np.int64))
        pl_off += len(s["pl_pos"])
    out = {k: torch.from_numpy(np.concatenate(v, axis=1 if k == "pl_edges" else 0)).to(device) for k, v in b.items()}
    return out


def make_windows(tracks: list[ObstacleTrack], cfg: QCNetConfig, *, stride: float = 1.0,
                 min_history: float = 1.0, min_future_steps: int = 10, max_agents: int = 16) -> list[Window]:
    """Windows over ``tracks`` every ``stride`` s, grouped into ≤ ``max_agents`` agents each.

    A window at time *now* keeps the agents observed at now with at least
    ``min_future_steps`` future steps; groups are the nearest agents to each
    not-yet-covered agent (ids ascending), so every such agent is a target once.
    """
    if not tracks:
        return []
    hist_len = (cfg.hist_steps - 1) * cfg.step_dt
    fut_len = cfg.future_steps * cfg.step_dt
    t0, t1 = min(tr.t[0] for tr in tracks), max(tr.t[-1] for tr in tracks)
    windows = []
    for now in np.arange(t0 + min_history, t1 - min_future_steps * cfg.step_dt + 1e-9, stride):
        full = histories(tracks, now + fut_len, duration=hist_len + fut_len, dt=cfg.step_dt)
        h = cfg.hist_steps
        keep = full.valid[:, h - 1] & (full.valid[:, h:].sum(axis=1) >= min_future_steps)
        idx = np.flatnonzero(keep)
        covered = np.zeros(len(full.ids), bool)
        for focal in idx[np.argsort(full.ids[idx], kind="stable")]:
            if covered[focal]:
                continue
            d = np.linalg.norm(full.xy[idx, h - 1] - full.xy[focal, h - 1], axis=1)
            group = idx[np.argsort(d, kind="stable")[:max_agents]]
            covered[group] = True
            hist = ObstacleHistory(full.ids[group], full.t[:h], full.xy[group, :h], full.yaw[group, :h],
                                   full.v[group, :h], full.valid[group, :h], full.length[group], full.width[group])
            windows.append(Window(hist, full.xy[group, h:], full.valid[group, h:]))
    return windows
