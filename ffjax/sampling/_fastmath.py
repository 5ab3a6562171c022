"""Polynomial elementary functions that XLA:CPU vectorizes.

XLA:CPU lowers ``jnp.sin``/``cos``/``arctan2`` to code that is about 5-10× slower
than a few fused multiply-adds; in the sampler they were half the run time.
These replacements are accurate to float32 rounding on their stated domains
(tested against numpy in float64).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

_TAN_PI_8 = 0.41421356237309503
_PI = 3.141592653589793
_CEPHES_ATAN = (8.05374449538e-2, -1.38776856032e-1, 1.99777106478e-1, -3.33329491539e-1)

#: |φ| bound of `sincos_small`; `PathTable` enforces it per segment.
SMALL_ANGLE = _PI / 4


def atan2(y: jax.Array, x: jax.Array) -> jax.Array:
    """Elementwise atan2(y, x) in [−π, π], max error ≈ 3e-7 rad; atan2(0, 0) = 0.

    Octant reduction to r = min/max ∈ [0, 1], then r > tan(π/8) maps to
    (r − 1)/(r + 1), and the Cephes ``atanf`` polynomial on |z| ≤ tan(π/8).
    """
    ax, ay = jnp.abs(x), jnp.abs(y)
    hi = jnp.maximum(ax, ay)
    r = jnp.minimum(ax, ay) / jnp.where(hi > 0, hi, 1.0)
    big = r > _TAN_PI_8
    z = jnp.where(big, (r - 1.0) / (r + 1.0), r)
    z2 = z * z
    c0, c1, c2, c3 = _CEPHES_ATAN
    p = (((c0 * z2 + c1) * z2 + c2) * z2 + c3) * z2 * z + z
    a = jnp.where(big, p + 0.25 * _PI, p)
    a = jnp.where(ay > ax, 0.5 * _PI - a, a)
    a = jnp.where(x < 0, _PI - a, a)
    return jnp.where(y < 0, -a, a)


def sincos_small(phi: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(sin φ, cos φ) for |φ| ≤ π/4 by Taylor series (error < 2e-9 before rounding)."""
    p2 = phi * phi
    s = phi * (1.0 + p2 * (-1.0 / 6 + p2 * (1.0 / 120 + p2 * (-1.0 / 5040 + p2 / 362880))))
    c = 1.0 + p2 * (-0.5 + p2 * (1.0 / 24 + p2 * (-1.0 / 720 + p2 * (1.0 / 40320
                                                                  - p2 / 3628800))))
    return s, c

