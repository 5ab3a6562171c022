"""Float64 numpy geometry used only by the collision tests (ground-truth helpers)."""
from __future__ import annotations

import numpy as np


def corners(box: np.ndarray) -> np.ndarray:
    """``[..., 5]`` boxes (x, y, yaw, length, width) -> ``[..., 4, 2]`` corners (counter-clockwise)."""
    x, y, yaw, length, width = np.moveaxis(box, -1, 0)
    c, s = np.cos(yaw), np.sin(yaw)
    sx = np.array([1, -1, -1, 1]) * 0.5
    sy = np.array([1, 1, -1, -1]) * 0.5
    lx = length[..., None] * sx
    ly = width[..., None] * sy
    return np.stack([x[..., None] + lx * c[..., None] - ly * s[..., None],
                     y[..., None] + lx * s[..., None] + ly * c[..., None]], -1)


def sat_gap(box_a: np.ndarray, box_b: np.ndarray) -> np.ndarray:
    """Max over the four edge normals of the separation (> 0: disjoint; < 0: -penetration depth)."""
    ca, cb = corners(box_a), corners(box_b)
    gaps = []
    for yaw in (box_a[..., 2], box_b[..., 2]):
        for axis in (np.stack([np.cos(yaw), np.sin(yaw)], -1), np.stack([-np.sin(yaw), np.cos(yaw)], -1)):
            pa = np.einsum("...ij,...j->...i", ca, axis)
            pb = np.einsum("...ij,...j->...i", cb, axis)
            gaps.append(np.maximum(pb.min(-1) - pa.max(-1), pa.min(-1) - pb.max(-1)))
    return np.max(gaps, axis=0)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, -1), 1e-300)
    t = np.clip(np.sum((p - a) * ab, -1) / denom, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def contact_distance(box_a: np.ndarray, box_b: np.ndarray) -> np.ndarray:
    """Signed distance to touching, m: Euclidean distance if disjoint, -penetration depth if overlapping."""
    ca, cb = corners(box_a), corners(box_b)
    best = np.full(box_a.shape[:-1], np.inf)
    for p_set, q_set in ((ca, cb), (cb, ca)):
        for i in range(4):
            for j in range(4):
                d = _point_segment_distance(p_set[..., i, :], q_set[..., j, :], q_set[..., (j + 1) % 4, :])
                best = np.minimum(best, d)
    gap = sat_gap(box_a, box_b)
    return np.where(gap > 0, best, gap)
