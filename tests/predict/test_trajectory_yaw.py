"""The vectorised ``trajectory_yaw`` equals the step-by-step definition (held at standstill, unwrapped)."""
from __future__ import annotations

import numpy as np

from ffjax.predict._grid import STANDSTILL_STEP, trajectory_yaw


def _step_by_step(xy: np.ndarray, yaw0: np.ndarray) -> np.ndarray:
    """The definition, one step at a time (the implementation before vectorisation)."""
    s = xy.shape[-2]
    yaw = np.empty(xy.shape[:-1])
    yaw[..., 0] = yaw0
    for k in range(1, s):
        d = xy[..., min(k + 1, s - 1), :] - xy[..., k - 1, :]
        ang = np.arctan2(d[..., 1], d[..., 0])
        prev = yaw[..., k - 1]
        ang = prev + (ang - prev + np.pi) % (2 * np.pi) - np.pi
        moving = np.linalg.norm(d, axis=-1) >= STANDSTILL_STEP * (2 if k + 1 < s else 1)
        yaw[..., k] = np.where(moving, ang, prev)
    return yaw


def test_matches_step_by_step_definition_with_standstills_and_turns():
    rng = np.random.default_rng(0)
    for _ in range(100):
        s, m = int(rng.integers(1, 40)), int(rng.integers(1, 8))
        step = rng.normal(size=(m, 6, s, 2)) * rng.choice([0.01, 0.05, 0.5, 3.0], size=(m, 6, s, 1))
        step[rng.random((m, 6, s)) < 0.3] = 0.0  # standing steps
        xy = np.cumsum(step, axis=2) + rng.normal(size=(m, 1, 1, 2)) * 1e3
        yaw0 = rng.uniform(-10, 10, size=(m, 1))  # not wrapped: the output continues from it
        np.testing.assert_allclose(trajectory_yaw(xy, yaw0), _step_by_step(xy, yaw0), rtol=0, atol=1e-9)


def test_full_turns_unwrap_continuously():
    th = np.linspace(0, 6 * np.pi, 200)
    yaw = trajectory_yaw(np.stack([np.cos(th), np.sin(th)], -1)[None], np.array([np.pi / 2]))[0]
    assert np.all(np.abs(np.diff(yaw)) < 0.2) and yaw[-1] > 6 * np.pi
