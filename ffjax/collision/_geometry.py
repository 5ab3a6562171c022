"""Pose helpers: reference-point shift, headings from positions, mode selection."""
from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

#: Steps shorter than this (m) count as standstill in :func:`heading_from_positions`.
STANDSTILL_STEP = 1e-3


def rear_axle_to_center(x: ArrayLike, y: ArrayLike, yaw: ArrayLike,
                        distance: ArrayLike) -> tuple[jax.Array, jax.Array]:
    """Shift rear-axle positions forward to the footprint centre.

    Args:
      x, y: rear-axle position, m, any (broadcastable) shape, e.g. ``[N,S]``.
      yaw: heading, rad, same shape.
      distance: rear axle to footprint centre along the heading, m (scalar or
        broadcastable), e.g. ``length / 2 - rear_overhang``.

    Returns:
      ``(x_center, y_center)``, m, the broadcast shape of the inputs.
    """
    yaw = jnp.asarray(yaw, jnp.float32)
    return (jnp.asarray(x, jnp.float32) + distance * jnp.cos(yaw),
            jnp.asarray(y, jnp.float32) + distance * jnp.sin(yaw))


def heading_from_positions(xy: ArrayLike, *, min_step: float = STANDSTILL_STEP) -> jax.Array:
    """Yaw from consecutive positions, for predictors that give no yaw.

    Step ``i`` takes the direction of the segment ``i -> i+1``; the last step
    holds the last segment's heading. Segments shorter than ``min_step`` (m)
    are standstill and repeat the previous heading; standstill before the
    first moving segment takes that segment's heading; a track that never
    moves gets yaw 0.

    Args:
      xy: ``[..., S, 2]`` positions, m (e.g. ``[M,K,S,2]``).
      min_step: standstill threshold, m.

    Returns:
      ``[..., S]`` float32 yaw, rad, in ``(-pi, pi]``.
    """
    xy = jnp.asarray(xy, jnp.float32)
    if xy.ndim < 2 or xy.shape[-1] != 2:
        raise ValueError(f"xy must have shape [..., S, 2], got {xy.shape}")
    num_steps = xy.shape[-2]
    if num_steps < 2:
        return jnp.zeros(xy.shape[:-1], jnp.float32)
    seg = jnp.diff(xy, axis=-2)  # [..., S-1, 2]
    moving = jnp.hypot(seg[..., 0], seg[..., 1]) >= min_step
    raw = jnp.arctan2(seg[..., 1], seg[..., 0])
    idx = jnp.arange(num_steps - 1)
    last_moving = jax.lax.cummax(jnp.where(moving, idx, -1), axis=moving.ndim - 1)
    first_moving = jnp.argmax(moving, axis=-1)[..., None]
    source = jnp.where(last_moving >= 0, last_moving, first_moving)
    yaw = jnp.take_along_axis(raw, source, axis=-1)
    yaw = jnp.where(jnp.any(moving, axis=-1, keepdims=True), yaw, 0.0)
    return jnp.concatenate([yaw, yaw[..., -1:]], axis=-1)


def select_modes(prob: ArrayLike, num_modes: ArrayLike) -> jax.Array:
    """Which modes count: each obstacle's ``num_modes`` most probable ones.

    Args:
      prob: ``[M,K]`` mode probabilities.
      num_modes: scalar int (traced); values >= K select all modes, values
        < 1 are treated as 1.

    Returns:
      ``[M,K]`` bool; ties in probability go to the lower mode index.
    """
    prob = jnp.asarray(prob, jnp.float32)
    k = jnp.arange(prob.shape[-1])
    p_other, p_self = prob[..., None, :], prob[..., :, None]  # [M,1,K'], [M,K,1]
    ahead = (p_other > p_self) | ((p_other == p_self) & (k[None, :] < k[:, None]))
    rank = jnp.sum(ahead, axis=-1)  # [M,K]
    return rank < jnp.maximum(num_modes, 1)
