"""Exact rectangle test vs the drivability checker on >= 100,000 random pairs."""
from __future__ import annotations

import numpy as np
import pytest
from _collision_ref import contact_distance, sat_gap
from commonroad_dc import pycrcc

from ffjax.collision import CONTACT_TOLERANCE, boxes_overlap

NUM_PAIRS = 120_000
NEAR_TOUCHING = 1e-4  # m: pairs this close to touching may disagree (float32 vs float64)


def _random_pairs(rng: np.random.Generator, num: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes ``[num,5]`` with random sizes/yaws, B placed near contact along a random ray."""
    def sizes(shape):
        length = np.where(rng.random(shape) < 0.05, 0.0, rng.uniform(0.2, 18.0, shape))
        width = np.where(rng.random(shape) < 0.05, 0.0, rng.uniform(0.1, 3.5, shape))
        return length, width
    la, wa = sizes(num)
    lb, wb = sizes(num)
    box_a = np.stack([rng.uniform(-60, 60, num), rng.uniform(-60, 60, num),
                      rng.uniform(-np.pi, np.pi, num), la, wa], -1)
    yaw_b = rng.uniform(-np.pi, np.pi, num)
    ray = rng.uniform(-np.pi, np.pi, num)
    direction = np.stack([np.cos(ray), np.sin(ray)], -1)

    def at(t):
        xy = box_a[:, :2] + t[:, None] * direction
        return np.stack([xy[:, 0], xy[:, 1], yaw_b, lb, wb], -1)

    lo, hi = np.zeros(num), np.full(num, 40.0)  # the overlap set along the ray is an interval [0, t*]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = sat_gap(box_a, at(mid)) <= 0
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    scale = rng.choice([1e-5, 1e-4, 1e-3, 1e-2, 0.3, 3.0], num)
    offset = rng.normal(0.0, 1.0, num) * scale
    return box_a.astype(np.float32), at(np.maximum(lo + offset, 0.0)).astype(np.float32)


def _dc_overlap(box_a: np.ndarray, box_b: np.ndarray) -> np.ndarray:
    rect = pycrcc.RectOBB
    return np.array([rect(a[3] / 2, a[4] / 2, a[2], a[0], a[1]).collide(rect(b[3] / 2, b[4] / 2, b[2], b[0], b[1]))
                     for a, b in zip(box_a.astype(np.float64).tolist(), box_b.astype(np.float64).tolist())])


@pytest.fixture(scope="module")
def pairs():
    box_a, box_b = _random_pairs(np.random.default_rng(1234), NUM_PAIRS)
    return box_a, box_b, _dc_overlap(box_a, box_b), np.asarray(boxes_overlap(box_a, box_b))


def test_pairs_are_concentrated_near_contact(pairs):
    box_a, box_b, dc, _ = pairs
    dist = contact_distance(box_a.astype(np.float64), box_b.astype(np.float64))
    assert np.mean(np.abs(dist) < 0.1) > 0.5
    assert 0.2 < dc.mean() < 0.8


def test_no_collision_missed(pairs):
    """Zero pairs where the drivability checker sees a collision and JAX does not."""
    _, _, dc, jax_hit = pairs
    assert not np.any(dc & ~jax_hit), np.flatnonzero(dc & ~jax_hit)[:10]


def test_equal_apart_from_near_touching(pairs):
    box_a, box_b, dc, jax_hit = pairs
    dist = contact_distance(box_a.astype(np.float64), box_b.astype(np.float64))
    far = np.abs(dist) >= NEAR_TOUCHING
    assert far.sum() > 0.6 * NUM_PAIRS
    assert np.array_equal(dc[far], jax_hit[far])


def test_tolerance_counts_touching_as_collision():
    a = np.array([0.0, 0.0, 0.0, 4.0, 2.0], np.float32)
    gap = CONTACT_TOLERANCE / 2
    touching = np.array([4.0 + gap, 0.0, 0.0, 4.0, 2.0], np.float32)
    apart = np.array([4.0 + 10 * CONTACT_TOLERANCE, 0.0, 0.0, 4.0, 2.0], np.float32)
    assert bool(boxes_overlap(a, touching))
    assert not bool(boxes_overlap(a, apart))


def test_rotated_corner_case():
    """A 45-degree box whose corner pokes into an axis-aligned one (only B's axes matter)."""
    a = np.array([0.0, 0.0, 0.0, 2.0, 2.0], np.float32)
    b_in = np.array([1.0 + np.sqrt(2) - 0.01, 0.0, np.pi / 4, 2.0, 2.0], np.float32)
    b_out = np.array([1.0 + np.sqrt(2) + 0.01, 0.0, np.pi / 4, 2.0, 2.0], np.float32)
    assert bool(boxes_overlap(a, b_in)) and not bool(boxes_overlap(a, b_out))


def test_bad_box_shape():
    with pytest.raises(ValueError, match="box_b"):
        boxes_overlap(np.zeros(5), np.zeros(4))
