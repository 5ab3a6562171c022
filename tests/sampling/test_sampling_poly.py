"""Closed-form kernels: polynomial boundary conditions, jerk integrals, fast math."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ffjax.sampling import (
    EndGrid,
    FrenetStart,
    SamplingConfig,
    evaluate,
    jerk_integral,
    quartic_coefficients,
    quintic_coefficients,
    sample_candidates,
)
from ffjax.sampling._fastmath import atan2, sincos_small

finite = dict(allow_nan=False, allow_infinity=False)


def test_quintic_meets_its_six_boundary_conditions():
    x0, v0, a0, x1, v1, a1, T = 2.0, 3.0, -0.5, 40.0, 7.0, 0.25, 4.0
    f32 = jnp.float32
    c = quintic_coefficients((f32(x0), f32(v0), f32(a0)), (f32(x1), f32(v1), f32(a1)), f32(T))
    assert c.shape == (6,)
    at0, atT = evaluate(c, jnp.float32(0.0)), evaluate(c, jnp.float32(T))
    np.testing.assert_allclose([float(v) for v in at0[:3]], [x0, v0, a0], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose([float(v) for v in atT[:3]], [x1, v1, a1], rtol=1e-6, atol=2e-5)


def test_quartic_meets_its_five_boundary_conditions_and_has_no_t5_term():
    f32 = jnp.float32
    c = quartic_coefficients((f32(1.0), f32(10.0), f32(1.0)), (f32(14.0), f32(-0.5)), f32(3.0))
    assert float(c[5]) == 0.0
    x, dx, ddx, _ = evaluate(c, jnp.float32(3.0))
    np.testing.assert_allclose([float(v) for v in evaluate(c, jnp.float32(0.0))[:3]],
                               [1.0, 10.0, 1.0], rtol=1e-6)
    np.testing.assert_allclose([float(dx), float(ddx)], [14.0, -0.5], rtol=1e-6, atol=1e-5)


def test_evaluate_derivatives_match_numpy_polyder():
    rng = np.random.default_rng(0)
    c = rng.normal(size=6)
    t = np.linspace(0.0, 5.0, 26)
    ours = evaluate(jnp.asarray(c, jnp.float32), jnp.asarray(t, jnp.float32))
    for m in range(4):
        ref = np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyder(c, m))
        np.testing.assert_allclose(np.asarray(ours[m]), ref, rtol=1e-5,
                                   atol=1e-5 * np.abs(ref).max())


@pytest.mark.parametrize("d, T", [(3.5, 5.0), (3.5, 3.0), (-2.0, 4.0)])
def test_rest_to_rest_lane_change_has_the_minimum_jerk_integral(d, T):
    """∫₀ᵀ l‴² dt = 720·d²/T⁵ for the rest-to-rest quintic (the minimum-jerk profile)."""
    c = quintic_coefficients((0.0, 0.0, 0.0), (jnp.float32(d), 0.0, 0.0), jnp.float32(T))
    np.testing.assert_allclose(float(jerk_integral(c, jnp.float32(T))), 720 * d**2 / T**5,
                               rtol=1e-5)


def test_jerk_integral_matches_gauss_legendre_quadrature():
    rng = np.random.default_rng(1)
    nodes, weights = np.polynomial.legendre.leggauss(5)
    for _ in range(20):
        c, T = rng.normal(size=6), rng.uniform(0.5, 6.0)
        tq = 0.5 * T * (nodes + 1)
        jerk = np.polynomial.polynomial.polyval(tq, np.polynomial.polynomial.polyder(c, 3))
        ref = 0.5 * T * np.sum(weights * jerk**2)
        ours = float(jerk_integral(jnp.asarray(c, jnp.float32), jnp.float32(T)))
        np.testing.assert_allclose(ours, ref, rtol=1e-5)


def test_constant_speed_straight_candidate_has_zero_jerk_cost(straight_path):
    start = FrenetStart.create(s=5.0, ds=12.0, dds=0.0, l=0.0, dl=0.0, ddl=0.0)
    grid = EndGrid.create(T=[5.0, 4.0], quintic_lon=[False, True], s_end=[0.0, 5.0 + 48.0],
                          v_end=[12.0, 12.0], a_end=[0.0, 0.0], l_end=[0.0, 0.0],
                          v_desired=[12.0, 12.0], l_desired=[0.0, 0.0])
    out = sample_candidates(SamplingConfig(), straight_path, start, grid)
    np.testing.assert_allclose(np.asarray(out.cost_jerk), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(out.ddds), 0.0, atol=1e-5)
    np.testing.assert_allclose(np.asarray(out.v), 12.0, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(out.cost), np.asarray(out.cost_time), atol=1e-9)
    assert bool(np.all(out.feasible))


@settings(max_examples=40, deadline=None)
@given(s0=st.floats(0.0, 50.0, **finite), v0=st.floats(0.0, 30.0, **finite),
       a0=st.floats(-3.0, 3.0, **finite), l0=st.floats(-4.0, 4.0, **finite),
       dl0=st.floats(-2.0, 2.0, **finite), ddl0=st.floats(-2.0, 2.0, **finite),
       travel=st.floats(0.0, 150.0, **finite), v1=st.floats(0.0, 30.0, **finite),
       a1=st.floats(-2.0, 2.0, **finite), l1=st.floats(-4.0, 4.0, **finite),
       T=st.floats(0.5, 8.0, **finite), quintic=st.booleans())
def test_boundary_conditions_hold_at_zero_and_at_T(straight_path, s0, v0, a0, l0, dl0, ddl0,
                                                   travel, v1, a1, l1, T, quintic):
    """Through the full sampler: t = 0 matches the start, the end state at T the targets.

    Tolerance 1e-4, relative to max(1, the largest |value| of that derivative
    along the candidate): float32 cancellation in s̈(T) grows with the peak s̈.
    """
    start = FrenetStart.create(s=s0, ds=v0, dds=a0, l=l0, dl=dl0, ddl=ddl0)
    grid = EndGrid.create(T=[T], quintic_lon=[quintic], s_end=[s0 + travel], v_end=[v1],
                          a_end=[a1], l_end=[l1], v_desired=[v1], l_desired=[l1])
    out = sample_candidates(SamplingConfig(num_steps=81, dt=0.1), straight_path, start, grid)
    checks = [("s", 0, s0), ("ds", 0, v0), ("dds", 0, a0), ("l", 0, l0), ("dl", 0, dl0),
              ("ddl", 0, ddl0), ("ds", None, v1), ("dds", None, a1), ("l", None, l1),
              ("dl", None, 0.0), ("ddl", None, 0.0)]
    if quintic:
        checks.append(("s", None, s0 + travel))
    for field, k, want in checks:
        got = getattr(out, field)[0, 0] if k == 0 else getattr(out, f"end_{field}")[0]
        scale = max(1.0, float(np.max(np.abs(getattr(out, field)[0]))), abs(want))
        assert abs(float(got) - want) <= 1e-4 * scale, (field, k, float(got), want)


def test_atan2_matches_numpy_everywhere():
    rng = np.random.default_rng(2)
    y, x = rng.normal(size=(2, 100_000)) * rng.choice([1e-3, 1.0, 1e3], size=(2, 100_000))
    ours = np.asarray(atan2(jnp.asarray(y, jnp.float32), jnp.asarray(x, jnp.float32)))
    ref = np.arctan2(*(v.astype(np.float32).astype(np.float64) for v in (y, x)))
    assert np.max(np.abs(ours - ref)) < 5e-7
    assert float(atan2(jnp.float32(0.0), jnp.float32(0.0))) == 0.0


def test_sincos_small_matches_numpy_up_to_pi_over_4():
    phi = np.linspace(-np.pi / 4, np.pi / 4, 10_001).astype(np.float32)
    s, c = sincos_small(jnp.asarray(phi))
    np.testing.assert_allclose(np.asarray(s), np.sin(phi.astype(np.float64)), atol=2e-7)
    np.testing.assert_allclose(np.asarray(c), np.cos(phi.astype(np.float64)), atol=2e-7)


def test_derivative_basis_product_equals_horner_evaluation():
    from ffjax.sampling._sampler import _derivative_basis

    t = np.arange(26) * 0.2
    c = np.random.default_rng(3).normal(size=6).astype(np.float32)
    product = c @ _derivative_basis(t)
    horner = evaluate(jnp.asarray(c), jnp.asarray(t, jnp.float32))
    for m in range(4):
        np.testing.assert_allclose(product[26 * m:26 * (m + 1)], np.asarray(horner[m]),
                                   rtol=1e-5, atol=1e-5 * np.abs(np.asarray(horner[m])).max())
