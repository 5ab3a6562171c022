"""Exact oriented-rectangle overlap by the separating-axis theorem (SAT).

Two rectangles A and B (centres, headings, half extents) are disjoint iff
one of the four edge normals (A's two axes, B's two axes) separates them.
The test works in A's frame and needs only the relative rotation
``(cos d, sin d)`` with ``d = yaw_b - yaw_a``, so no trigonometry happens per
pair: callers pass precomputed cos/sin of each heading.

Float32 safety: a gap counts as separating only when it exceeds
``CONTACT_TOLERANCE`` (callers inflate A's half extents by it, which raises
every axis' radius by at least that much). Rounding errors of a few 1e-6 m for
boxes within tens of metres therefore err on the side of "collision".
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

#: Boxes closer than this (m) count as colliding (float32 safety margin).
CONTACT_TOLERANCE = 5e-5


def separation_gap(dx, dy, cos_a, sin_a, cos_b, sin_b, half_a, half_b):
    """Largest SAT gap between rectangles A and B (> 0: disjoint), m.

    All arguments broadcast elementwise (this is the per-pair kernel).

    Args:
      dx, dy: centre of B minus centre of A, m.
      cos_a, sin_a: cos/sin of A's heading.
      cos_b, sin_b: cos/sin of B's heading.
      half_a: ``(half_length, half_width)`` of A, m.
      half_b: ``(half_length, half_width)`` of B, m.

    Returns:
      The maximum over the four axes of ``|projected offset| - projected
      radius``; positive iff an axis separates the boxes.
    """
    (a1, a2), (b1, b2) = half_a, half_b
    d1 = dx * cos_a + dy * sin_a  # offset along A's length axis
    d2 = dy * cos_a - dx * sin_a  # offset along A's width axis
    c = cos_a * cos_b + sin_a * sin_b  # cos(yaw_b - yaw_a)
    s = cos_a * sin_b - sin_a * cos_b  # sin(yaw_b - yaw_a)
    ac, as_ = jnp.abs(c), jnp.abs(s)
    gap_a1 = jnp.abs(d1) - (a1 + b1 * ac + b2 * as_)
    gap_a2 = jnp.abs(d2) - (a2 + b1 * as_ + b2 * ac)
    gap_b1 = jnp.abs(d1 * c + d2 * s) - (b1 + a1 * ac + a2 * as_)
    gap_b2 = jnp.abs(d2 * c - d1 * s) - (b2 + a1 * as_ + a2 * ac)
    return jnp.maximum(jnp.maximum(gap_a1, gap_a2), jnp.maximum(gap_b1, gap_b2))


def boxes_overlap(box_a: ArrayLike, box_b: ArrayLike, *,
                  tolerance: float = CONTACT_TOLERANCE) -> jax.Array:
    """Whether oriented rectangles overlap (touching within ``tolerance`` counts).

    Args:
      box_a, box_b: ``[..., 5]`` rectangles ``(x, y, yaw, length, width)``
        (centre in m, heading in rad, full extents in m); leading shapes
        broadcast.
      tolerance: boxes closer than this (m) count as overlapping.

    Returns:
      ``[...]`` bool.
    """
    box_a = jnp.asarray(box_a, jnp.float32)
    box_b = jnp.asarray(box_b, jnp.float32)
    for name, box in (("box_a", box_a), ("box_b", box_b)):
        if box.ndim < 1 or box.shape[-1] != 5:
            raise ValueError(f"{name} must have shape [..., 5] (x, y, yaw, length, width), got {box.shape}")
    ya, yb = box_a[..., 2], box_b[..., 2]
    gap = separation_gap(
        box_b[..., 0] - box_a[..., 0], box_b[..., 1] - box_a[..., 1],
        jnp.cos(ya), jnp.sin(ya), jnp.cos(yb), jnp.sin(yb),
        (box_a[..., 3] / 2 + tolerance, box_a[..., 4] / 2 + tolerance),
        (box_b[..., 3] / 2, box_b[..., 4] / 2))
    return gap <= 0.0
