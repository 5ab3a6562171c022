"""Pose helpers: rear axle -> centre, headings from positions, top-k modes."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.collision import heading_from_positions, rear_axle_to_center, select_modes


def test_rear_axle_to_center_moves_along_heading():
    x, y = rear_axle_to_center(np.array([0.0, 1.0]), np.array([0.0, 2.0]), np.array([0.0, np.pi / 2]), 1.5)
    np.testing.assert_allclose(np.stack([x, y], -1), [[1.5, 0.0], [1.0, 3.5]], atol=1e-6)


def test_heading_of_a_circle_arc():
    """Constant-speed arc: segment headings are the chord directions, the last one is held."""
    angle = np.linspace(0.0, np.pi / 2, 10)
    xy = np.stack([np.sin(angle), 1.0 - np.cos(angle)], -1) * 20.0
    yaw = np.asarray(heading_from_positions(xy))
    expected = 0.5 * (angle[:-1] + angle[1:])
    np.testing.assert_allclose(yaw[:-1], expected, atol=1e-5)
    assert yaw[-1] == yaw[-2]


def test_standstill_repeats_previous_heading():
    xy = np.array([[0, 0], [1, 1], [1, 1], [1, 1], [1, 2], [1, 2]], np.float32)
    yaw = np.asarray(heading_from_positions(xy))
    np.testing.assert_allclose(yaw, [np.pi / 4, np.pi / 4, np.pi / 4, np.pi / 2, np.pi / 2, np.pi / 2], atol=1e-6)


def test_leading_standstill_takes_first_motion_and_parked_is_zero():
    xy = np.zeros((2, 5, 2), np.float32)
    xy[0, 3:, 1] = [-1.0, -2.0]  # waits, then drives in -y
    yaw = np.asarray(heading_from_positions(xy))
    np.testing.assert_allclose(yaw[0], -np.pi / 2, atol=1e-6)
    np.testing.assert_array_equal(yaw[1], 0.0)


def test_heading_batch_shape_and_errors():
    xy = np.random.default_rng(0).normal(size=(3, 2, 25, 2))
    assert heading_from_positions(xy).shape == (3, 2, 25)
    assert heading_from_positions(xy[..., :1, :]).shape == (3, 2, 1)
    with pytest.raises(ValueError, match=r"\[\.\.\., S, 2\]"):
        heading_from_positions(np.zeros((4, 3)))


def test_select_modes_top_k_with_ties():
    prob = np.array([[0.2, 0.5, 0.3], [0.4, 0.2, 0.4]])
    np.testing.assert_array_equal(select_modes(prob, 1), [[False, True, False], [True, False, False]])
    np.testing.assert_array_equal(select_modes(prob, 2), [[False, True, True], [True, False, True]])
    assert np.all(select_modes(prob, 99))
