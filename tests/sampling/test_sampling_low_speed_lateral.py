"""The low-speed lateral mode (``SamplingConfig.lat_spatial_speed``): below it a candidate's lateral motion is a
quintic in the distance driven. From a near-standstill start with a lateral correction still settling (the state
USA_Peach-3_3 planned from 0.2 s after a start from rest: ṡ = 0.0136 m/s, l̇/ṡ = 0.24) every time-quintic
candidate that drives off had |κ| of 4-300 1/m in its first step; the spatial ones stay within κ_max.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ffjax.sampling import EndGrid, FrenetStart, SamplingConfig, sample_candidates, sample_candidates_numpy

SPATIAL = SamplingConfig(kappa_max=1.0, lat_spatial_speed=1.0, a_release_time=1.0)
TIME_ONLY = dataclasses.replace(SPATIAL, lat_spatial_speed=0.0)
PEACH = dict(s=5.49, ds=0.0136, dds=0.136, l=0.211, dl=0.00328, ddl=0.0328)


def _drive_off(start: FrenetStart, l_ends=(-0.2, 0.1, 0.211, 0.4, 1.0), v_ends=(0.0, 0.5, 1.0, 2.0, 4.0),
               horizons=(3.0, 4.0, 5.0)) -> EndGrid:
    """A follow-like grid: quartic speed changes to v_ends over each horizon, to each l_end."""
    T, v, l = (a.ravel() for a in np.meshgrid(horizons, v_ends, l_ends, indexing="ij"))
    n = T.size
    return EndGrid.create(T=T, quintic_lon=np.zeros(n, bool), s_end=np.zeros(n), v_end=v, a_end=np.zeros(n),
                          l_end=l, v_desired=np.full(n, 4.0), l_desired=np.zeros(n), lat_stretch=np.zeros(n, bool))


def test_a_time_quintic_cannot_drive_off_with_a_lateral_correction_but_a_spatial_one_can(straight_path):
    start = FrenetStart.create(**PEACH)
    grid = _drive_off(start)
    moving = np.asarray(grid.v_end) > 0
    before = sample_candidates(TIME_ONLY, straight_path, start, grid)
    after = sample_candidates(SPATIAL, straight_path, start, grid)
    ok = np.asarray(after.ok_curvature)[moving]
    print("time quintics within kappa_max", np.asarray(before.ok_curvature)[moving].mean(), "spatial", ok.mean())
    assert np.asarray(before.ok_curvature)[moving].mean() < 0.1
    assert ok.mean() > 0.8
    kappa = np.abs(np.asarray(after.kappa))[moving][ok]
    assert kappa.max() <= 1.0
    # it reaches its lateral end at T, at rest, and holds it after
    end_l = np.asarray(after.end_l)
    assert np.allclose(end_l, np.asarray(grid.l_end), atol=1e-4)
    assert np.allclose(np.asarray(after.end_dl), 0.0, atol=1e-5) and np.asarray(after.T_lat).tolist() == \
        np.asarray(grid.T).tolist()


def test_the_samples_are_the_time_derivatives_of_each_other(straight_path):
    """l̇, l̈, l‴ against central differences of l, l̇, l̈ on the grid (an independent check of the chain rule)."""
    start = FrenetStart.create(**PEACH)
    grid = _drive_off(start, l_ends=(1.0,), v_ends=(4.0,), horizons=(5.0,))
    out = sample_candidates(SPATIAL, straight_path, start, grid)
    dt = SPATIAL.dt
    for f, df in (("l", "dl"), ("dl", "ddl"), ("ddl", "dddl")):
        x, dx = np.asarray(getattr(out, f))[0], np.asarray(getattr(out, df))[0]
        inner = slice(2, int(5.0 / dt) - 2)        # away from t = 0 and the end at T
        numeric = (x[inner.start + 1:inner.stop + 1] - x[inner.start - 1:inner.stop - 1]) / (2 * dt)
        assert np.allclose(numeric, dx[inner], atol=0.05 * np.abs(dx).max() + 1e-6), f    # O(dt²) of a 0.2 s grid


def test_a_sideways_move_without_driving_is_infeasible_and_standing_still_is_not(straight_path):
    start = FrenetStart.create(s=5.0, ds=0.0, dds=0.0, l=0.2, dl=0.0, ddl=0.0)
    grid = _drive_off(start, l_ends=(0.2, 0.5), v_ends=(0.0,), horizons=(3.0,))
    out = sample_candidates(SPATIAL, straight_path, start, grid)
    assert np.asarray(out.ok_curvature).tolist() == [True, False]
    assert np.allclose(np.asarray(out.l)[0], 0.2) and np.allclose(np.asarray(out.s)[0], 5.0)


def test_above_the_threshold_the_candidates_are_the_time_quintics(curved_path):
    start = FrenetStart.create(s=10.0, ds=1.5, dds=0.3, l=0.4, dl=0.1, ddl=-0.05)
    grid = _drive_off(start)
    spatial = sample_candidates(SPATIAL, curved_path, start, grid)
    timed = sample_candidates(TIME_ONLY, curved_path, start, grid)
    for name in ("l", "dl", "kappa", "cost", "coeff_lat", "end_l", "ok_curvature"):
        assert np.array_equal(np.asarray(getattr(spatial, name)), np.asarray(getattr(timed, name))), name


@pytest.mark.parametrize("ds", [0.0, 0.0136, 0.4, 0.95])
def test_the_spatial_mode_matches_the_numpy_reference(curved_path, ds):
    rng = np.random.default_rng(int(ds * 1e4))
    start = FrenetStart.create(s=8.0, ds=ds, dds=rng.uniform(0, 0.5), l=rng.uniform(-1, 1),
                               dl=ds * rng.uniform(-0.3, 0.3), ddl=rng.uniform(-0.05, 0.05))
    n = 120
    T = rng.uniform(2.0, 5.0, n)
    v_end = rng.uniform(0.0, 6.0, n)
    grid = EndGrid.create(T=T, quintic_lon=rng.random(n) < 0.3,
                          s_end=float(start.s) + 0.5 * (ds + v_end) * T * rng.uniform(0.9, 1.1, n), v_end=v_end,
                          a_end=np.zeros(n), l_end=rng.uniform(-1.5, 1.5, n), v_desired=np.full(n, 4.0),
                          l_desired=np.zeros(n), lat_stretch=rng.random(n) < 0.5)
    ours = sample_candidates(SPATIAL, curved_path, start, grid)
    ref = sample_candidates_numpy(SPATIAL, curved_path, start, grid)
    for name in ("l", "dl", "ddl", "dddl", "end_l", "end_dl", "coeff_lat", "cost_jerk", "cost"):
        a, b = np.asarray(getattr(ours, name), float), ref[name]
        scale = np.abs(b).max() + 1e-3
        assert np.allclose(a, b, rtol=1e-4, atol=1e-4 * scale), name
    fast = np.asarray(ours.v) > 0.5
    k_ours, k_ref = np.asarray(ours.kappa), ref["kappa"]
    assert np.allclose(k_ours[fast], k_ref[fast], rtol=1e-3, atol=1e-3)
    agree = np.asarray(ours.ok_curvature) == ref["ok_curvature"]
    assert agree.mean() > 0.97     # float32 vs float64 at the bound
