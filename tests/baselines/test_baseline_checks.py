"""The obstacle checker's three backends agree, segment by segment, on random near-miss geometry."""
from __future__ import annotations

import numpy as np
import pytest
from _baseline_world import LANE_WIDTH, moving_obstacles

from ffjax.baselines import ObstacleChecker


def _segments(rng: np.random.Generator, n: int = 64, steps: int = 5):
    """``n`` ego segments of ``steps`` poses scattered over the obstacles' region (many touch, many miss)."""
    x0 = rng.uniform(20.0, 80.0, size=(n, 1))
    y0 = rng.uniform(-1.0, LANE_WIDTH + 1.0, size=(n, 1))
    yaw0 = rng.uniform(-0.6, 0.6, size=(n, 1))
    v = rng.uniform(0.0, 15.0, size=(n, 1))
    t = 0.1 * np.arange(steps)[None, :]
    return x0 + v * t * np.cos(yaw0), y0 + v * t * np.sin(yaw0), np.broadcast_to(yaw0, (n, steps)).copy()


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("num_modes", [1, 2])
def test_numpy_backend_matches_dc_and_batched(seed, num_modes):
    rng = np.random.default_rng(seed)
    prediction = moving_obstacles(rng, num=4, modes=2)
    x, y, yaw = _segments(rng)
    answers = {}
    for backend in ("numpy", "batched", "dc"):
        checker = ObstacleChecker(prediction, ego_length=4.508, ego_width=1.61, num_modes=num_modes,
                                  backend=backend, pad_to=64)
        answers[backend] = [checker.free(x, y, yaw, first) for first in (0, 13, 57, 58, 70)]
    for first, a, b, c in zip((0, 13, 57, 58, 70), answers["numpy"], answers["batched"], answers["dc"]):
        assert 0 < a.sum() < len(a) or first >= 57, "the geometry must mix hits and misses"
        np.testing.assert_array_equal(a, c, err_msg=f"numpy vs dc, first_step={first}")
        np.testing.assert_array_equal(a, b, err_msg=f"numpy vs batched, first_step={first}")
    assert answers["numpy"][-1].all()      # entirely past the 6 s horizon: not checked
