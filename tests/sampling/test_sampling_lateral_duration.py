"""Lane changes longer than the longitudinal horizon: T_lat from SamplingConfig.lat_jerk_target."""
from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly

from ffjax.sampling import (
    EndGrid,
    FrenetStart,
    SamplingConfig,
    position_grid,
    sample_candidates,
    sample_candidates_numpy,
    velocity_keeping_grid,
)

AT_REST = dict(s=10.0, ds=15.0, dds=0.0, l=0.0, dl=0.0, ddl=0.0)
LANE = 3.6  # m
HORIZONS = [2.0, 3.0, 4.0, 5.0]


def _lane_change_grid():
    """Changes of ±LANE and a lane keep at each horizon (2 to 5 s)."""
    return velocity_keeping_grid([15.0], [-LANE, 0.0, LANE], HORIZONS, v_desired=15.0, l_desired=0.0,
                                 lat_stretch=True)


def _third_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """x‴ by the third finite difference, in float64 (a B-spline average of x‴: never above its max)."""
    return np.diff(x.astype(np.float64), n=3, axis=-1) / dt**3


def _lateral_jerk_integral(d: float, T) -> np.ndarray:
    """∫₀ᵀ l‴² dt of the rest-to-rest quintic over d: 720·d²/T⁵."""
    return 720.0 * d * d / np.asarray(T, np.float64) ** 5


def test_jerk_target_bounds_the_sampled_lateral_jerk(straight_path):
    target, grid = 0.8, _lane_change_grid()
    start = FrenetStart.create(**AT_REST)
    slow = sample_candidates(SamplingConfig(lat_jerk_target=target), straight_path, start, grid)
    today = sample_candidates(SamplingConfig(), straight_path, start, grid)
    change = np.abs(np.asarray(grid.l_end)) > 0
    T_lat = np.asarray(slow.T_lat)
    np.testing.assert_allclose(T_lat[change], np.cbrt(270.0), rtol=1e-6)  # ≈ 6.46 s > grid horizon
    assert np.all(T_lat[~change] == np.asarray(grid.T)[~change])  # a lane keep keeps T_lat = T
    jerk = np.abs(np.asarray(slow.dddl))[change]
    assert jerk.max() <= target * (1 + 1e-5)
    assert jerk.max() >= target * (1 - 1e-4)  # the peak (at t = 0) is the target itself
    fd = np.abs(_third_difference(np.asarray(slow.l)[change], slow.t[1].item()))
    assert 0.5 < fd.max() <= target + 5e-3
    # Today (T_lat = T ≤ 5 s) every change is above 1.7 m/s³: the bound above can fail.
    assert np.abs(_third_difference(np.asarray(today.l)[change], 0.2)).max() > 1.7
    assert np.abs(np.asarray(today.dddl))[change].max() >= 60 * LANE / 5.0**3 * (1 - 1e-5)
    # Jerk cost: the longitudinal part is unchanged, the lateral one is over [0, T_lat].
    extra = np.asarray(slow.cost_jerk, np.float64) - np.asarray(today.cost_jerk, np.float64)
    T = np.asarray(grid.T)[change]
    np.testing.assert_allclose(extra[change] / 0.1, _lateral_jerk_integral(LANE, T_lat[change])
                               - _lateral_jerk_integral(LANE, T), rtol=1e-4)
    assert np.all(extra[~change] == 0.0)


def _random_start(rng) -> FrenetStart:
    return FrenetStart.create(s=rng.uniform(5, 40), ds=rng.uniform(4, 18), dds=rng.uniform(-1, 1),
                              l=rng.uniform(-2, 2), dl=rng.uniform(-0.6, 0.6), ddl=rng.uniform(-0.4, 0.4))


def _random_grid(rng, n: int = 120) -> EndGrid:
    """Random candidates, a fifth of them not allowed to stretch their lateral duration."""
    return EndGrid.create(T=rng.uniform(1.0, 6.0, n), quintic_lon=np.zeros(n, bool), s_end=np.zeros(n),
                          v_end=rng.uniform(4.0, 20.0, n), a_end=np.zeros(n), l_end=rng.uniform(-5, 5, n),
                          v_desired=np.full(n, 12.0), l_desired=np.zeros(n), lat_stretch=rng.random(n) < 0.8)


@pytest.mark.parametrize("target", [0.5, 0.9, np.inf])
def test_T_lat_formula_and_end_state_at_T_on_the_lateral_quintic(curved_path, target):
    rng = np.random.default_rng(int(17 + 10 * min(target, 9.0)))
    config = SamplingConfig(num_steps=46, lat_jerk_target=target)  # a 9 s grid sees T_lat pass
    for _ in range(2):
        start, grid = _random_start(rng), _random_grid(rng)
        out = sample_candidates(config, curved_path, start, grid)
        T, T_lat = np.asarray(grid.T, np.float64), np.asarray(out.T_lat, np.float64)
        dist = np.abs(np.asarray(grid.l_end, np.float64) - float(start.l))
        expect = np.maximum(T, np.minimum(np.cbrt(60 * dist / target), config.lat_duration_max))
        expect = np.where(np.asarray(grid.lat_stretch), expect, T)          # a quick candidate keeps T
        np.testing.assert_allclose(T_lat, expect, rtol=1e-6)
        assert np.all(out.T_lat >= out.T)
        if np.isinf(target):
            assert np.array_equal(out.T_lat, out.T)
        else:
            assert (T_lat > config.grid_horizon - 4.0).mean() > 0.3  # many pass the 5 s horizon
        t = np.asarray(out.t, np.float64)
        for i in range(grid.size):
            c = np.asarray(out.coeff_lat[i], np.float64)
            at_T = [npoly.polyval(T[i], npoly.polyder(c, m)) for m in range(3)]
            np.testing.assert_allclose([out.end_l[i], out.end_dl[i], out.end_ddl[i]], at_T,
                                       rtol=1e-5, atol=1e-4)  # float32 cancellation near 0
            at_T_lat = [npoly.polyval(T_lat[i], npoly.polyder(c, m)) for m in range(3)]
            np.testing.assert_allclose(at_T_lat, [grid.l_end[i], 0.0, 0.0], atol=2e-4)
            on = t <= T_lat[i]
            np.testing.assert_allclose(out.l[i, on], npoly.polyval(t[on], c), rtol=1e-5, atol=1e-5)
            assert np.all(out.l[i, ~on] == grid.l_end[i])
            for name in ("dl", "ddl", "dddl"):
                assert np.all(np.asarray(getattr(out, name))[i, ~on] == 0.0), name
        if not np.isinf(target):  # cut mid-way: the next cycle starts from a moving l
            mid = (T_lat > T + 1.0) & (dist > 1.0)
            assert mid.any() and np.all(np.abs(np.asarray(out.end_dl)[mid]) > 1e-3)


def test_lateral_motion_continues_past_T_and_stops_at_T_lat(straight_path):
    grid = velocity_keeping_grid([15.0], [LANE], [3.0], v_desired=15.0, l_desired=LANE, lat_stretch=True)
    config = SamplingConfig(num_steps=46, lat_jerk_target=0.9)  # T_lat = cbrt(240) ≈ 6.21 s
    out = sample_candidates(config, straight_path, FrenetStart.create(**AT_REST), grid)
    t, T_lat = np.asarray(out.t), float(out.T_lat[0])
    assert T_lat == pytest.approx(np.cbrt(240.0), rel=1e-6)
    between, past = (t > 3.0) & (t <= T_lat), t > T_lat
    assert np.all(np.asarray(out.dl)[0, between] > 0)  # still moving over after T
    assert np.all(np.asarray(out.l)[0, past] == np.float32(LANE))
    np.testing.assert_allclose(np.asarray(out.ds)[0, t > 3.0], 15.0, rtol=1e-6)  # longitudinal tail at T
    np.testing.assert_allclose(np.asarray(out.y)[0], np.asarray(out.l)[0], atol=1e-5)  # straight: y = l
    assert 0.0 < float(out.end_l[0]) < LANE / 2 and float(out.end_dl[0]) > 0.0


def test_duration_is_clamped_but_never_below_T(straight_path):
    grid = EndGrid.create(T=[3.0, 10.0, 3.0], quintic_lon=[False] * 3, s_end=[0.0] * 3, v_end=[15.0] * 3,
                          a_end=[0.0] * 3, l_end=[LANE, LANE, 0.0], v_desired=[15.0] * 3, l_desired=[0.0] * 3,
                          lat_stretch=[True] * 3)
    start = FrenetStart.create(**AT_REST)
    out = sample_candidates(SamplingConfig(lat_jerk_target=0.01), straight_path, start, grid)
    np.testing.assert_array_equal(np.asarray(out.T_lat), [8.0, 10.0, 3.0])  # cbrt(21600) ≈ 27.8 s → 8 s
    short = sample_candidates(SamplingConfig(lat_jerk_target=0.01, lat_duration_max=7.0), straight_path,
                              start, grid)
    np.testing.assert_array_equal(np.asarray(short.T_lat), [7.0, 10.0, 3.0])


def test_finite_target_clamped_to_T_equals_the_default_exactly(curved_path):
    """T_lat == T through the finite-target path (lat_duration_max below every T) gives the
    default's arrays bit for bit."""
    rng = np.random.default_rng(5)
    start, grid = _random_start(rng), _random_grid(rng)
    default = sample_candidates(SamplingConfig(), curved_path, start, grid)
    clamped = sample_candidates(SamplingConfig(lat_jerk_target=0.5, lat_duration_max=0.5), curved_path,
                                start, grid)
    for name, value in vars(default).items():
        np.testing.assert_array_equal(np.asarray(getattr(clamped, name)), np.asarray(value), name)
    assert np.array_equal(default.T_lat, default.T)


@pytest.mark.parametrize("change", [dict(lat_jerk_target=0.0), dict(lat_jerk_target=-1.0),
                                    dict(lat_jerk_target=np.nan), dict(lat_duration_max=0.0),
                                    dict(lat_duration_max=np.nan)])
def test_bad_lateral_duration_fields_raise_naming_the_field(straight_path, change):
    config, start = SamplingConfig(**change), FrenetStart.create(**AT_REST)
    name = next(iter(change))
    with pytest.raises(ValueError, match=f"SamplingConfig: {name} must be > 0"):
        sample_candidates(config, straight_path, start, _lane_change_grid())
    with pytest.raises(ValueError, match=f"SamplingConfig: {name} must be > 0"):
        sample_candidates_numpy(config, straight_path, start, _lane_change_grid())


def test_curvature_bound_is_waived_only_below_kappa_min_speed(straight_path):
    """A stop whose small lateral correction is still settling: κ of the Frenet trajectory grows without
    bound as the speed vanishes (v²κ stays small). The curvature mask rejects it unless speeds below
    ``kappa_min_speed`` are exempt; the numpy reference agrees."""
    start = FrenetStart.create(s=10.0, ds=1.4, dds=-0.5, l=0.27, dl=0.03, ddl=0.0)
    grid = position_grid([11.5], 0.0, [0.3], [4.0], v_desired=3.0, l_desired=0.3)
    for min_speed, accepted in ((0.0, False), (1.0, True)):
        config = SamplingConfig(kappa_min_speed=min_speed)
        out = sample_candidates(config, straight_path, start, grid)
        ref = sample_candidates_numpy(config, straight_path, start, grid)
        assert bool(out.ok_curvature[0]) is accepted and bool(ref["ok_curvature"][0]) is accepted
        if accepted:
            fast = np.asarray(out.v[0]) >= min_speed
            assert np.all(np.abs(np.asarray(out.kappa[0])[fast]) <= config.kappa_max)
