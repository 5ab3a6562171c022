"""Contracts of the sampler: shapes, dtypes, compile-once, errors, tails, masks, path table."""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ffjax.sampling import (
    MASK_NAMES,
    Candidates,
    EndGrid,
    FrenetStart,
    PathTable,
    SamplingConfig,
    concat_grids,
    path_at,
    position_grid,
    sample_candidates,
    select_grid,
    velocity_keeping_grid,
)
from ffjax.sampling._sampler import _sample_jit

START = dict(s=10.0, ds=10.0, dds=0.0, l=0.0, dl=0.0, ddl=0.0)

# The documented letters of every Candidates field (N candidates, S steps).
SHAPES = {"coeff_lon": "N6", "coeff_lat": "N6", "T": "N", "T_lat": "N", "t": "S"}
SHAPES.update({k: "NS" for k in ("s", "ds", "dds", "ddds", "l", "dl", "ddl", "dddl",
                                 "x", "y", "yaw", "v", "a", "kappa")})
SHAPES.update({k: "N" for k in ("cost_jerk", "cost_time", "cost_err", "cost", "ok_acc",
                                "ok_speed", "ok_curvature", "ok_forward", "ok_corridor",
                                "ok_frame", "feasible", "end_s", "end_ds", "end_dds", "end_l",
                                "end_dl", "end_ddl", "end_x", "end_y", "end_yaw", "end_v")})


def _grid():
    return concat_grids(
        velocity_keeping_grid([6.0, 10.0, 14.0], [-3.5, 0.0, 3.5], [3.0, 5.0],
                              v_desired=10.0, l_desired=0.0),
        position_grid([60.0], [0.0], [0.0], [4.0, 6.0], v_desired=10.0, l_desired=0.0))


def test_every_field_has_its_documented_shape_and_dtype(straight_path):
    config, grid = SamplingConfig(), _grid()
    out = sample_candidates(config, straight_path, FrenetStart.create(**START), grid)
    sizes = {"N": grid.size, "S": config.num_steps, "6": 6}
    assert grid.size == 3 * 3 * 2 + 2
    assert set(SHAPES) == {f.name for f in dataclasses.fields(Candidates)}
    for name, letters in SHAPES.items():
        value = getattr(out, name)
        assert value.shape == tuple(sizes[c] for c in letters), name
        assert value.dtype == (jnp.bool_ if name.startswith(("ok_", "feasible")) else jnp.float32)
    np.testing.assert_allclose(np.asarray(out.t), np.arange(26) * 0.2, rtol=1e-6)


def test_grid_builders_order_and_sizes():
    grid = velocity_keeping_grid([1.0, 2.0], [0.0, 3.5, 7.0], [4.0], v_desired=5.0, l_desired=0.0)
    assert grid.size == 6 and not bool(jnp.any(grid.quintic_lon))
    np.testing.assert_array_equal(np.asarray(grid.v_end), [1, 2, 1, 2, 1, 2])
    np.testing.assert_array_equal(np.asarray(grid.l_end), [0, 0, 3.5, 3.5, 7, 7])
    follow = position_grid([50.0], [8.0], [0.0], [2.0, 4.0], v_desired=8.0, l_desired=0.0,
                           s_rate=8.0)
    np.testing.assert_allclose(np.asarray(follow.s_end), [66.0, 82.0])  # leader gap + v·T
    assert bool(jnp.all(follow.quintic_lon))
    assert concat_grids(grid, follow).size == 8


def test_changing_weights_and_limits_does_not_recompile(straight_path):
    start, grid = FrenetStart.create(**START), _grid()
    sample_candidates(SamplingConfig(), straight_path, start, grid)
    before = _sample_jit._cache_size()
    variants = [dict(w_jerk=0.5), dict(w_time=2.0, w_err=0.1), dict(a_max=4.0, v_max=30.0),
                dict(kappa_max=0.2, l_min=-2.0, l_max=2.0), dict(lat_jerk_target=0.9),
                dict(lat_jerk_target=0.5, lat_duration_max=7.0), dict(w_jerk=jnp.float32(0.3))]
    for change in variants:
        out = sample_candidates(SamplingConfig(**change), straight_path, start, grid)
    assert _sample_jit._cache_size() == before
    assert float(out.cost_jerk.max()) > 0  # the last variant really ran
    sample_candidates(SamplingConfig(num_steps=11), straight_path, start, grid)
    assert _sample_jit._cache_size() == before + 1  # a static grid size does recompile


def test_weights_change_the_cost_terms(straight_path):
    start, grid = FrenetStart.create(**START), _grid()
    base = sample_candidates(SamplingConfig(), straight_path, start, grid)
    heavy = sample_candidates(SamplingConfig(w_jerk=1.0, w_time=0.0), straight_path, start, grid)
    np.testing.assert_allclose(np.asarray(heavy.cost_jerk), 10 * np.asarray(base.cost_jerk),
                               rtol=1e-5)
    assert float(jnp.abs(heavy.cost_time).max()) == 0.0
    np.testing.assert_allclose(np.asarray(base.cost), np.asarray(
        base.cost_jerk + base.cost_time + base.cost_err), rtol=1e-6)


@pytest.mark.parametrize("field", ["s", "ds", "dds", "l", "dl", "ddl"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_start_raises_naming_the_field(field, bad):
    with pytest.raises(ValueError, match=f"FrenetStart: {field} is not finite"):
        FrenetStart.create(**{**START, field: bad})


def test_direct_non_finite_start_is_rejected_by_the_sampler(straight_path):
    start = FrenetStart(**{k: jnp.float32(v) for k, v in {**START, "dl": np.nan}.items()})
    with pytest.raises(ValueError, match="start.dl is not finite"):
        sample_candidates(SamplingConfig(), straight_path, start, _grid())


@pytest.mark.parametrize("T", [0.0, -1.0, np.nan, np.inf])
def test_non_positive_horizon_raises(T):
    with pytest.raises(ValueError, match="non-positive horizon|T contains NaN or inf"):
        velocity_keeping_grid([5.0], [0.0], [2.0, T], v_desired=5.0, l_desired=0.0)


def test_direct_non_positive_horizon_is_rejected_by_the_sampler(straight_path):
    grid = _grid().replace(T=jnp.zeros(20, jnp.float32))
    with pytest.raises(ValueError, match="non-positive or non-finite horizon"):
        sample_candidates(SamplingConfig(), straight_path, FrenetStart.create(**START), grid)


def test_end_grid_validation_names_the_field():
    fields = dict(T=[1.0], quintic_lon=[True], s_end=[1.0], v_end=[1.0], a_end=[0.0],
                  l_end=[0.0], v_desired=[1.0], l_desired=[0.0])
    with pytest.raises(ValueError, match="v_end contains NaN"):
        EndGrid.create(**{**fields, "v_end": [np.nan]})
    with pytest.raises(ValueError, match="common shape"):
        EndGrid.create(**{**fields, "l_end": [0.0, 1.0]})
    with pytest.raises(ValueError, match="fields must be"):
        EndGrid.create(**{k: v for k, v in fields.items() if k != "a_end"})


def test_past_T_constant_speed_and_no_lateral_motion(straight_path):
    grid = velocity_keeping_grid([14.0], [3.5], [2.0], v_desired=14.0, l_desired=3.5, a_end=0.5)
    out = sample_candidates(SamplingConfig(), straight_path, FrenetStart.create(**START), grid)
    past = np.asarray(out.t) > 2.0
    ds, s = np.asarray(out.ds)[0], np.asarray(out.s)[0]
    np.testing.assert_allclose(ds[past], float(out.end_ds[0]), rtol=1e-6)
    np.testing.assert_allclose(s[past], float(out.end_s[0]) + ds[past] * (np.asarray(out.t)[past]
                                                                           - 2.0), rtol=1e-6)
    for name in ("dds", "ddds", "dl", "ddl", "dddl"):
        assert np.all(np.asarray(getattr(out, name))[0, past] == 0.0), name
    np.testing.assert_allclose(np.asarray(out.l)[0, past], 3.5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(out.y)[0, past], 3.5, atol=1e-5)  # straight path: y = l


def test_batch_independence_changing_one_row_changes_only_that_row(curved_path):
    config, start, grid = SamplingConfig(), FrenetStart.create(**START), _grid()
    base = sample_candidates(config, curved_path, start, grid)
    changed = sample_candidates(config, curved_path, start,
                                grid.replace(l_end=grid.l_end.at[4].set(1.0)))
    for name in ("x", "y", "cost", "feasible"):
        a, b = np.asarray(getattr(base, name)), np.asarray(getattr(changed, name))
        assert not np.array_equal(a[4], b[4]) or name == "feasible"
        np.testing.assert_array_equal(np.delete(a, 4, axis=0), np.delete(b, 4, axis=0))


def test_jit_of_the_public_function_equals_the_eager_call(curved_path):
    config, start, grid = SamplingConfig(), FrenetStart.create(**START), _grid()
    eager = sample_candidates(config, curved_path, start, grid)
    jitted = jax.jit(sample_candidates)(config, curved_path, start, grid)
    np.testing.assert_allclose(np.asarray(jitted.x), np.asarray(eager.x), rtol=1e-6)


def test_each_mask_reports_its_own_violation(curved_path):
    start = FrenetStart.create(**START)
    grid = EndGrid.create(T=[3.0, 5.0, 1.0, 4.0, 5.0, 3.0], quintic_lon=[False] * 4 + [True] * 2,
                          s_end=[0, 0, 0, 0, 10.0, 40.0], v_end=[25.0, 10.0, 10.0, 10.0, 0.0, 10.0],
                          a_end=[0.0] * 6, l_end=[0.0, 0.0, 3.0, 30.0, 0.0, 0.0],
                          v_desired=[10.0] * 6, l_desired=[0.0] * 6)
    config = SamplingConfig(v_max=12.0, kappa_max=0.1, l_min=-5.0, l_max=5.0)
    out = sample_candidates(config, curved_path, start, grid)
    expect = {  # candidate → masks it must fail (others may fail too)
        0: {"ok_acc", "ok_speed"},  # 10 → 25 m/s in 3 s
        1: set(),
        2: {"ok_curvature"},  # 3 m lane change in 1 s at 10 m/s: κ ≈ 0.17 1/m
        3: {"ok_corridor", "ok_frame"},  # l = 30 m > 1/κ_ref = 25 m on the arc
        4: {"ok_forward"},  # stop 'at' the start position: must reverse
        5: set()}
    masks = ("ok_acc", "ok_speed", "ok_curvature", "ok_forward", "ok_corridor", "ok_frame")
    for i, failing in expect.items():
        got = {m for m in masks if not bool(getattr(out, m)[i])}
        assert failing <= got, (i, got)
        assert bool(out.feasible[i]) == (not got)
    assert bool(out.ok_speed[2]) and bool(out.ok_frame[2]) and bool(out.ok_corridor[2])
    assert bool(out.feasible[1]) and bool(out.feasible[5])
    finite = [np.isfinite(np.asarray(getattr(out, k))).all() for k in ("x", "yaw", "kappa", "a")]
    assert all(finite)  # infeasible is a mask, never NaN


def test_stop_candidate_stays_finite_and_stopped(straight_path):
    grid = position_grid([40.0], [0.0], [0.0], [5.0], v_desired=0.0, l_desired=0.0)
    out = sample_candidates(SamplingConfig(num_steps=36), straight_path,
                            FrenetStart.create(**{**START, "ds": 8.0}), grid)
    assert np.isfinite(np.asarray(out.kappa)).all() and np.isfinite(np.asarray(out.yaw)).all()
    np.testing.assert_allclose(np.asarray(out.s)[0, -5:], 40.0, atol=1e-4)
    np.testing.assert_allclose(np.asarray(out.v)[0, -5:], 0.0, atol=1e-4)
    assert bool(out.ok_forward[0])


def test_path_table_validation_names_the_input():
    s = np.arange(10.0)
    ok = dict(s=s, x=s, y=np.zeros(10), theta=np.zeros(10), kappa=np.zeros(10))
    cases = [({"x": s[:5]}, "equal lengths"), ({"y": np.zeros((10, 1))}, "y must be 1-D"),
             ({"kappa": np.full(10, np.nan)}, "kappa contains NaN"),
             ({"s": np.r_[s[:5], s[5:] + 0.5]}, "uniform spacing"),
             ({"theta": np.linspace(0, 9, 10)}, "pi/4")]
    for change, message in cases:
        with pytest.raises(ValueError, match=message):
            PathTable.from_arrays(**{**ok, **change})
    with pytest.raises(ValueError, match="at least 2 points"):
        PathTable.from_arrays([0.0], [0.0], [0.0], [0.0], [0.0])


def test_path_lookup_interpolates_and_extrapolates_straight():
    s = np.arange(0.0, 11.0)
    theta = np.linspace(0.0, 0.5, 11)
    table = PathTable.from_arrays(s + 5.0, s, s**2, theta, np.linspace(0.0, 1.0, 11))
    np.testing.assert_allclose(np.asarray(table.dkappa), 0.1, rtol=1e-6)
    mid = path_at(table, jnp.array([7.5]))
    np.testing.assert_allclose([float(mid.x[0]), float(mid.y[0]), float(mid.theta[0])],
                               [2.5, 6.5, 0.125], rtol=1e-6)
    past = path_at(table, jnp.array([17.0, 3.0]))  # 2 m beyond each end
    np.testing.assert_allclose(float(past.x[0]), 10 + 2 * np.cos(0.5), rtol=1e-6)
    np.testing.assert_allclose(float(past.y[0]), 100 + 2 * np.sin(0.5), rtol=1e-6)
    np.testing.assert_allclose([float(past.x[1]), float(past.y[1])], [-2.0, 0.0], atol=1e-6)
    assert float(past.kappa[0]) == 0.0 and float(past.dkappa[1]) == 0.0
    assert float(past.theta[0]) == pytest.approx(0.5)


def test_path_theta_is_interpolated_across_the_wrap():
    s = np.arange(5.0)
    theta = np.array([3.0, 3.1, -3.1, -3.0, -2.9])  # crosses ±π
    table = PathTable.from_arrays(s, s, 0 * s, theta, 0 * s)
    mid = path_at(table, jnp.array([1.5]))
    assert float(jnp.cos(mid.theta[0])) == pytest.approx(-1.0, abs=1e-3)
    assert float(mid.theta[0]) == pytest.approx(np.pi, abs=1e-3)


def test_config_rejects_bad_static_fields():
    with pytest.raises(ValueError, match="num_steps"):
        SamplingConfig(num_steps=1)
    with pytest.raises(ValueError, match="dt"):
        SamplingConfig(dt=0.0)


def test_batched_start_without_vmap_is_rejected(straight_path):
    starts = FrenetStart.stack([FrenetStart.create(**START)] * 2)
    with pytest.raises(ValueError, match="start.s must be a scalar"):
        sample_candidates(SamplingConfig(), straight_path, starts, _grid())


def test_grid_builders_trace_under_jit_and_vmap_with_the_same_grid():
    def build(v_hi, s_line, v_lead):
        keep = velocity_keeping_grid(jnp.linspace(0.0, v_hi, 3), jnp.array([-0.3, 0.0, 0.3]), (3.0, 5.0),
                                     v_desired=10.0, l_desired=0.0)
        follow = position_grid(s_line - jnp.linspace(0.0, 8.0, 2), v_lead, 0.0, (3.0, 5.0), v_desired=10.0,
                               l_desired=0.0, s_rate=v_lead)
        return concat_grids(keep, select_grid(v_lead > 0.0, follow, follow.replace(s_end=follow.s_end * 0.0)))

    eager = build(12.0, 50.0, 4.0)
    traced = jax.jit(build)(12.0, 50.0, 4.0)
    for field in ("T", "quintic_lon", "s_end", "v_end", "a_end", "l_end", "v_desired", "l_desired"):
        np.testing.assert_array_equal(np.asarray(getattr(traced, field)), np.asarray(getattr(eager, field)), field)
    assert eager.size == 3 * 3 * 2 + 2 * 2
    np.testing.assert_allclose(np.asarray(eager.s_end[-4:]), [62.0, 54.0, 70.0, 62.0])   # s_line - gap + v·T
    batch = jax.vmap(build)(jnp.array([12.0, 6.0]), jnp.array([50.0, 30.0]), jnp.array([4.0, -1.0]))
    assert batch.T.shape == (2, eager.size)
    assert np.all(np.asarray(batch.s_end[1, -4:]) == 0.0)                  # the second picked the other grid


def test_mask_names_are_the_candidates_masks():
    assert all(name in {f.name for f in dataclasses.fields(Candidates)} for name in MASK_NAMES)
    assert len(set(MASK_NAMES)) == 6
