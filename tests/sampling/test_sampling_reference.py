"""JAX sampler vs the plain-numpy per-candidate reference on a curved path.

Cross-checked for lat_jerk_target ∈ {inf (T_lat = T), 0.9, 0.5}: random starts with
non-zero l̇, l̈, and lateral durations past the grid horizon and clamped at
lat_duration_max.
"""
from __future__ import annotations

import jax
import numpy as np
import pytest

from ffjax.sampling import EndGrid, FrenetStart, SamplingConfig, sample_candidates, sample_candidates_numpy

NUM_STARTS, PER_START = 4, 300  # 1200 random candidates in all
RTOL = 1e-5
# Fields derived from velocity and acceleration directions lose float32
# accuracy as 1/v (yaw) to 1/v³ (kappa) when nearly stopped: compared where v ≥ 2 m/s.
SLOW_SENSITIVE = ("yaw", "a", "kappa")
V_COMPARE = 2.0  # m/s


def _random_case(rng: np.random.Generator):
    start = FrenetStart.create(s=rng.uniform(5, 40), ds=rng.uniform(2, 18), dds=rng.uniform(-1, 1),
                               l=rng.uniform(-2, 2), dl=rng.uniform(-0.5, 0.5),
                               ddl=rng.uniform(-0.3, 0.3))
    n = PER_START
    T = rng.uniform(1.0, 6.0, n)
    v_end = rng.uniform(0.0, 22.0, n)
    grid = EndGrid.create(
        T=T, quintic_lon=rng.random(n) < 0.4,
        s_end=float(start.s) + 0.5 * (float(start.ds) + v_end) * T * rng.uniform(0.8, 1.1, n),
        v_end=v_end, a_end=rng.uniform(-0.5, 0.5, n), l_end=rng.uniform(-4, 4, n),
        v_desired=np.full(n, 12.0), l_desired=np.zeros(n), lat_stretch=rng.random(n) < 0.8)
    return start, grid


@pytest.fixture(scope="module", params=[np.inf, 0.9, 0.5], ids=lambda j: f"lat_jerk_{j}")
def matched(curved_path, request):
    """(JAX outputs, numpy outputs) as dicts of stacked numpy arrays over all starts."""
    rng = np.random.default_rng(1234)
    config = SamplingConfig(a_max=3.0, kappa_max=0.2, l_min=-3.5, l_max=3.5,
                            lat_jerk_target=request.param, lat_duration_max=7.0)
    ours, ref = [], []
    for _ in range(NUM_STARTS):
        start, grid = _random_case(rng)
        out = sample_candidates(config, curved_path, start, grid)
        ours.append({k: np.asarray(v) for k, v in vars(out).items()})
        ref.append(sample_candidates_numpy(config, curved_path, start, grid))
    ours, ref = _concat(ours), _concat(ref)
    if np.isinf(config.lat_jerk_target):
        assert np.array_equal(ours["T_lat"], ours["T"]) and np.array_equal(ref["T_lat"], ref["T"])
    else:  # the case exercises long changes, cut at T and clamped ones
        assert (ref["T_lat"] > config.grid_horizon).mean() > 0.2
        assert np.any(ref["T_lat"] == config.lat_duration_max)
        assert (np.abs(ref["end_dl"]) > 0.1).mean() > 0.2
    return ours, ref, config


def _concat(rows):
    return {k: np.concatenate([np.atleast_1d(r[k]) for r in rows]) for k in rows[0]}


def _float_fields(ref):
    return [k for k, v in ref.items() if v.dtype != bool and k != "t"]


def _scale(ref, name):
    """Typical magnitude of a field: its samples' max |value| (end states use the
    sampled field of the same quantity, coefficients each power of t)."""
    base = name[4:] if name.startswith("end_") else name
    values = ref[base] if base in ref and ref[base].ndim == 2 and base != name else ref[name]
    axis = 0 if name.startswith("coeff") else None
    return np.nanmax(np.abs(values), axis=axis)


def test_every_float_output_matches_the_reference(matched):
    """|jax − ref| ≤ 1e-5·(|ref| + scale of the field), scale as in `_scale`."""
    ours, ref, _ = matched
    assert ours["T"].shape[0] >= 1000
    for name in _float_fields(ref):
        a, b = ours[name].astype(np.float64), ref[name]
        keep = np.isfinite(b)
        if name in SLOW_SENSITIVE:
            keep &= ref["v"] >= V_COMPARE
        elif name.startswith("end_") and name[4:] in SLOW_SENSITIVE:
            keep &= ref["end_v"] >= V_COMPARE
        assert keep.mean() > 0.9, name
        scale = _scale(ref, name)
        err = np.abs(a - b)[keep]
        bad = err > RTOL * np.abs(b[keep]) + RTOL * np.broadcast_to(scale, b.shape)[keep]
        assert not bad.any(), (f"{name}: {bad.sum()} of {bad.size} differ, max err {err.max():.3g}"
                               f" at scale {scale:.3g}")


def _margins(ref, cfg):
    """Per candidate, how far the reference is from each mask's threshold (same units)."""
    acc = np.maximum(np.abs(ref["dds"]), np.abs(ref["a"]))
    return dict(ok_acc=np.nanmin(np.abs(acc - cfg.a_max), axis=1),
                ok_speed=np.min(np.abs(ref["v"] - cfg.v_max), axis=1),
                ok_curvature=np.nanmin(np.abs(np.abs(ref["kappa"]) - cfg.kappa_max), axis=1),
                ok_forward=np.min(np.abs(ref["ds"] + cfg.reverse_tol), axis=1),
                ok_corridor=np.min(np.minimum(np.abs(ref["l"] - cfg.l_min),
                                              np.abs(ref["l"] - cfg.l_max)), axis=1),
                ok_frame=np.full(ref["T"].shape, np.inf))


def test_masks_match_the_reference_except_at_the_threshold(matched):
    ours, ref, cfg = matched
    finite = np.all(np.isfinite(ref["a"]) & np.isfinite(ref["kappa"]), axis=1)
    margins = _margins(ref, cfg)
    for name, margin in margins.items():
        differ = (ours[name] != ref[name]) & finite
        assert np.all(margin[differ] < 1e-3), (name, np.flatnonzero(differ)[:10])
        assert differ.mean() < 0.01, name
    assert 0.05 < ours["feasible"].mean() < 0.95  # the case exercises both outcomes
    assert np.all(ours["feasible"] == np.all([ours[k] for k in margins], axis=0))


def test_vmap_over_starts_matches_one_call_per_start(curved_path):
    rng = np.random.default_rng(7)
    cases = [_random_case(rng) for _ in range(3)]
    grid = cases[0][1]
    starts = FrenetStart.stack([start for start, _ in cases])
    config = SamplingConfig()
    batched = jax.vmap(sample_candidates, in_axes=(None, None, 0, None))(config, curved_path,
                                                                         starts, grid)
    assert batched.x.shape == (3, grid.size, config.num_steps)
    for b, (start, _) in enumerate(cases):
        single = sample_candidates(config, curved_path, start, grid)
        for name in ("x", "yaw", "kappa", "cost", "end_x"):  # fused differently: float32 noise
            np.testing.assert_allclose(np.asarray(getattr(batched, name))[b],
                                       np.asarray(getattr(single, name)), rtol=2e-5, atol=1e-5)
        agree = np.asarray(batched.feasible)[b] == np.asarray(single.feasible)
        assert agree.mean() > 0.99
