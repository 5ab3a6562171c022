"""Jerk-limited speed changes: the time-optimal profile from (v0, a0) to (v1, 0) under |jerk| ≤ J, |a| ≤ A.

Three phases (an S-curve): the acceleration moves at jerk ±J from a0 to the peak a_p (|a_p| ≤ A), stays
there, then returns to 0 at jerk ∓J; after that the speed stays v1. The quartic/quintic families reach the
same speed change with a jerk that peaks at the seam (6Δv/T² for a rest-to-rest quartic against the
profile's J), so a re-plan from a braking state could only release the brake abruptly or not at all.
Elementwise ``jnp``: every argument broadcasts.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class RampProfile:
    """Phase durations (s), the jerks of phases 1 and 3 (m/s³), the peak acceleration (m/s²) and the start."""

    t1: jax.Array
    t2: jax.Array
    t3: jax.Array
    j1: jax.Array
    j3: jax.Array
    a_peak: jax.Array
    v0: jax.Array
    a0: jax.Array


def ramp_profile(v0, a0, v1, jerk, acc) -> RampProfile:
    """The profile from speed ``v0`` (m/s) and acceleration ``a0`` (m/s²) to speed ``v1`` at zero
    acceleration, jerk limit ``jerk`` > 0, acceleration limit ``acc`` > 0.

    Direction σ = +1 when v1 lies above the speed the ego reaches by bringing a0 to 0 at full jerk
    (v0 + a0·|a0|/(2J)), else −1. In that direction the peak is min(sqrt(J·(v1 − v0)·σ + a0²/2), A); a start
    beyond the limit (σ·a0 > A) first returns to it. The plateau lasts whatever speed change the two jerk
    phases leave."""
    settle = v0 + a0 * jnp.abs(a0) / (2.0 * jerk)
    sigma = jnp.where(v1 >= settle, 1.0, -1.0)
    a0s, dv = sigma * a0, sigma * (v1 - v0)
    peak = jnp.minimum(jnp.sqrt(jnp.maximum(jerk * dv + 0.5 * a0s * a0s, 0.0)), acc)
    t1 = jnp.abs(peak - a0s) / jerk
    t3 = peak / jerk
    dv13 = 0.5 * (a0s + peak) * t1 + 0.5 * peak * t3
    t2 = jnp.where(peak > 0, jnp.maximum(dv - dv13, 0.0) / jnp.where(peak > 0, peak, 1.0), 0.0)
    return RampProfile(t1=t1, t2=t2, t3=t3, j1=sigma * jnp.sign(peak - a0s) * jerk, j3=-sigma * jerk,
                       a_peak=sigma * peak, v0=v0, a0=a0)


def _advance(s, v, a, j, tau):
    return (s + tau * (v + tau * (0.5 * a + tau * j / 6.0)), v + tau * (a + 0.5 * tau * j), a + tau * j)


def ramp_state(profile: RampProfile, s0, t):
    """(s, ṡ, s̈, s‴) of the profile at times ``t`` (s from its start at arclength ``s0``)."""
    p = profile
    s1, v1, a1 = _advance(s0, p.v0, p.a0, p.j1, p.t1)
    s2, v2, a2 = _advance(s1, v1, a1, 0.0, p.t2)
    s3, v3, _ = _advance(s2, v2, a2, p.j3, p.t3)
    e1, e2, e3 = p.t1, p.t1 + p.t2, p.t1 + p.t2 + p.t3
    phase = jnp.where(t < e1, 0, jnp.where(t < e2, 1, jnp.where(t < e3, 2, 3)))
    pick = lambda *xs: jnp.select([phase == k for k in range(3)], list(xs[:3]), xs[3])  # noqa: E731
    s_b, v_b = pick(s0, s1, s2, s3), pick(p.v0, v1, v2, v3)
    a_b = pick(p.a0, a1, a2, jnp.zeros_like(a2))
    j = pick(p.j1, jnp.zeros_like(p.j1), p.j3, jnp.zeros_like(p.j3))
    tau = t - pick(jnp.zeros_like(e1), e1, e2, e3)
    s, v, a = _advance(s_b, v_b, a_b, j, tau)
    return s, v, a, jnp.broadcast_to(j, jnp.shape(tau))


def ramp_jerk_integral(profile: RampProfile, T):
    """∫₀ᵀ s‴² dt of the profile, m²/s⁵: J² times the time spent in the jerk phases before T."""
    p = profile
    e1, e2, e3 = p.t1, p.t1 + p.t2, p.t1 + p.t2 + p.t3
    return p.j1 ** 2 * jnp.minimum(T, e1) + p.j3 ** 2 * jnp.clip(jnp.minimum(T, e3) - e2, 0.0, None)


def ramp_stop_distance(v0, a0, jerk, acc):
    """Distance (m) the profile from (``v0``, ``a0``) to rest at ``jerk`` and cap ``acc`` covers (to its end)."""
    p = ramp_profile(v0, a0, 0.0, jerk, acc)
    s, _, _, _ = ramp_state(p, 0.0, p.t1 + p.t2 + p.t3)
    return s


def ramp_stop_acc(v0, a0, distance, jerk, acc_max, iterations: int = 24):
    """The least acceleration cap (m/s², at most ``acc_max``) whose stop at ``jerk`` from (``v0``, ``a0``)
    comes to rest within ``distance`` m (``acc_max`` where none does): bisection, the stop's length falling as
    the cap rises. Elementwise."""
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in (v0, a0, distance, jerk, acc_max)))
    lo, hi = jnp.full(shape, 0.05), jnp.broadcast_to(jnp.asarray(acc_max, jnp.float32), shape)

    def step(_, bounds):
        lo, hi = bounds
        mid = 0.5 * (lo + hi)
        fits = ramp_stop_distance(v0, a0, jerk, mid) <= distance
        return jnp.where(fits, lo, mid), jnp.where(fits, mid, hi)

    return jax.lax.fori_loop(0, iterations, step, (lo, hi))[1]
