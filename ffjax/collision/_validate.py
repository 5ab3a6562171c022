"""Input checks of :func:`check_collisions`, run outside jit."""
from __future__ import annotations

import jax.core
import jax.numpy as jnp
import numpy as np

from ffjax.collision._types import CollisionConfig, ObstacleWindow


def _concrete(value):
    """``value`` as a numpy array, or None when it is a tracer (checked later by no one)."""
    if isinstance(value, jax.core.Tracer):
        return None
    return np.asarray(value)


def _check_shape(name: str, array, expected: tuple, letters: str) -> None:
    if array.ndim != len(expected) or any(e is not None and a != e for a, e in zip(array.shape, expected)):
        want = ", ".join("?" if e is None else str(e) for e in expected)
        raise ValueError(f"{name} must have shape {letters} = [{want}], got {tuple(array.shape)}")


def _check_config(config: CollisionConfig) -> None:
    if not isinstance(config, CollisionConfig):
        raise TypeError(f"config must be a CollisionConfig, got {type(config).__name__}")
    length = _concrete(config.ego_length + 2 * config.margin_lon)
    width = _concrete(config.ego_width + 2 * config.margin_lat)
    modes = _concrete(config.num_modes)
    if length is not None and not (np.isfinite(length) and length > 0):
        raise ValueError(f"config: ego_length + 2 * margin_lon must be positive and finite, got {length}")
    if width is not None and not (np.isfinite(width) and width > 0):
        raise ValueError(f"config: ego_width + 2 * margin_lat must be positive and finite, got {width}")
    if modes is not None and modes < 1:
        raise ValueError(f"config: num_modes must be >= 1, got {modes}")
    tiers = config.broad_phase_tiers
    if not isinstance(tiers, tuple) or not all(0.0 < t <= 1.0 for t in tiers):
        raise ValueError(f"config: broad_phase_tiers must be a tuple of fractions in (0, 1], got {tiers!r}")
    if not 0.0 <= config.broad_phase_busy <= 1.0:
        raise ValueError(f"config: broad_phase_busy must be in [0, 1], got {config.broad_phase_busy}")


def _check_predictions(pred_xy, pred_yaw, pred_prob, pred_length, pred_width) -> None:
    """Non-finite or negative values raise, naming the obstacle indices."""
    checks = (("pred_xy", pred_xy, (1, 2, 3)), ("pred_yaw", pred_yaw, (1, 2)),
              ("pred_prob", pred_prob, (1,)), ("pred_length", pred_length, ()),
              ("pred_width", pred_width, ()))
    for name, array, axes in checks:
        values = _concrete(array)
        if values is None or values.size == 0:
            continue
        bad = ~np.isfinite(values)
        if axes:
            bad = bad.any(axis=axes)
        if bad.any():
            raise ValueError(f"{name} has NaN/inf for obstacle index(es) {np.flatnonzero(bad).tolist()}")
        if name in ("pred_length", "pred_width", "pred_prob"):
            negative = (values < 0).any(axis=axes) if axes else values < 0
            if negative.any():
                raise ValueError(f"{name} is negative for obstacle index(es) {np.flatnonzero(negative).tolist()}")


def validate_inputs(config, ego_x, ego_y, ego_yaw, obstacles: ObstacleWindow):
    """Check shapes (letters N, S, M, K) and values; return the float32 ego arrays and obstacle window."""
    _check_config(config)
    if not isinstance(obstacles, ObstacleWindow):
        raise TypeError(f"obstacles must be an ObstacleWindow, got {type(obstacles).__name__}")
    pred_xy, pred_yaw, pred_prob, pred_length, pred_width = (
        obstacles.xy, obstacles.yaw, obstacles.prob, obstacles.length, obstacles.width)
    ego_x, ego_y, ego_yaw, pred_xy, pred_yaw, pred_prob, pred_length, pred_width = (
        jnp.asarray(a, jnp.float32) for a in
        (ego_x, ego_y, ego_yaw, pred_xy, pred_yaw, pred_prob, pred_length, pred_width))
    if ego_x.ndim != 2:
        raise ValueError(f"ego_x must have shape [N,S], got {tuple(ego_x.shape)}")
    num_cand, num_steps = ego_x.shape
    _check_shape("ego_y", ego_y, (num_cand, num_steps), "[N,S]")
    _check_shape("ego_yaw", ego_yaw, (num_cand, num_steps), "[N,S]")
    if pred_xy.ndim != 4:
        raise ValueError(f"pred_xy must have shape [M,K,S,2], got {tuple(pred_xy.shape)}")
    num_obs, num_modes = pred_xy.shape[:2]
    _check_shape("pred_xy", pred_xy, (num_obs, num_modes, num_steps, 2), "[M,K,S,2]")
    _check_shape("pred_yaw", pred_yaw, (num_obs, num_modes, num_steps), "[M,K,S]")
    _check_shape("pred_prob", pred_prob, (num_obs, num_modes), "[M,K]")
    _check_shape("pred_length", pred_length, (num_obs,), "[M]")
    _check_shape("pred_width", pred_width, (num_obs,), "[M]")
    if num_modes == 0 and num_obs > 0:
        raise ValueError("pred_xy has K = 0 modes; every obstacle needs at least one mode")
    _check_predictions(pred_xy, pred_yaw, pred_prob, pred_length, pred_width)
    return ego_x, ego_y, ego_yaw, ObstacleWindow(pred_xy, pred_yaw, pred_prob, pred_length, pred_width)
