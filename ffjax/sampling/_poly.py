"""Closed-form quartic/quintic polynomials: coefficients, Horner evaluation, jerk integral.

A polynomial is its coefficient array ``[..., 6]`` (c0..c5, ascending powers of
t, s); a quartic has c5 = 0. Works elementwise on any leading shape.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp


def quintic_coefficients(initial, final, T) -> jax.Array:
    """Quintic with (x, x′, x″) = ``initial`` at t = 0 and ``final`` at t = T.

    ``initial = (x0, v0, a0)`` and ``final = (x1, v1, a1)`` are triples of
    arrays broadcasting with ``T`` (s). Closed form (no linear solve): the
    residuals h, dv, da of the end conditions left by the quadratic part
    c0 + c1 t + c2 t² fix c3, c4, c5. Returns ``[..., 6]``.
    """
    (x0, v0, a0), (x1, v1, a1) = initial, final
    c2 = 0.5 * a0
    h = (x1 - x0) - T * (v0 + T * c2)  # x1 − x0 first: exact-ish for large absolute x
    dv = (v1 - (v0 + 2.0 * c2 * T)) * T
    da = (a1 - a0) * T * T
    inv = 1.0 / T
    inv3 = inv * inv * inv
    c3 = (10.0 * h - 4.0 * dv + 0.5 * da) * inv3
    c4 = (-15.0 * h + 7.0 * dv - da) * inv3 * inv
    c5 = (6.0 * h - 3.0 * dv + 0.5 * da) * inv3 * inv * inv
    return jnp.stack(jnp.broadcast_arrays(x0, v0, c2, c3, c4, c5), axis=-1)


def quartic_coefficients(initial, final, T) -> jax.Array:
    """Quartic with (x, x′, x″) = ``initial`` at t = 0 and (x′, x″) = ``final`` at t = T.

    ``initial = (x0, v0, a0)``, ``final = (v1, a1)``; returns ``[..., 6]`` with c5 = 0.
    """
    (x0, v0, a0), (v1, a1) = initial, final
    c2 = 0.5 * a0
    dv = (v1 - (v0 + a0 * T)) * T
    da = (a1 - a0) * T * T
    inv = 1.0 / T
    c3 = (3.0 * dv - da) * (inv * inv * inv) / 3.0
    c4 = (da - 2.0 * dv) * (inv * inv * inv * inv) / 4.0
    x0, v0, c2, c3, c4 = jnp.broadcast_arrays(x0, v0, c2, c3, c4)
    return jnp.stack((x0, v0, c2, c3, c4, jnp.zeros_like(c4)), axis=-1)


def evaluate(coeff: jax.Array, t: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """x, x′, x″, x‴ at times ``t`` by Horner's rule.

    ``coeff [..., 6]`` broadcasts against ``t`` after dropping its last axis,
    e.g. coeff ``[6]`` with t ``[S]`` gives four ``[S]`` arrays.
    """
    c0, c1, c2, c3, c4, c5 = (coeff[..., k] for k in range(6))
    x = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))))
    dx = c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * (5.0 * c5))))
    ddx = 2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * (20.0 * c5)))
    dddx = 6.0 * c3 + t * (24.0 * c4 + t * (60.0 * c5))
    return x, dx, ddx, dddx


def jerk_integral(coeff: jax.Array, T: jax.Array) -> jax.Array:
    """Exact ∫₀ᵀ x‴(t)² dt for ``coeff [..., 6]``, shape ``[...]``, units of x² / s⁵.

    With x‴ = a + b t + c t² (a = 6c3, b = 24c4, c = 60c5):
    ∫ = a²T + abT² + (b² + 2ac)T³/3 + bcT⁴/2 + c²T⁵/5, evaluated by Horner in T.
    """
    a, b, c = 6.0 * coeff[..., 3], 24.0 * coeff[..., 4], 60.0 * coeff[..., 5]
    return T * (a * a + T * (a * b + T * ((b * b + 2.0 * a * c) / 3.0
                                          + T * (0.5 * b * c + T * (c * c / 5.0)))))
