"""check_collisions: cross-check with the drivability checker, broad phase, edge cases, contract."""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _collision_ref import contact_distance

from ffjax.collision import (
    ALL_MODES,
    CollisionConfig,
    CollisionResult,
    ObstacleWindow,
    check_collisions,
    dc_collision_free,
)
from ffjax.collision._check import _check_kernel

N, S, M, K = 8, 12, 3, 2


def _check(config, ego_x, ego_y, ego_yaw, pred_xy, pred_yaw, pred_prob, pred_length, pred_width, **kw):
    """``check_collisions`` on the positional arrays the drivability-checker adapter takes too."""
    return check_collisions(config, ego_x, ego_y, ego_yaw,
                            ObstacleWindow(pred_xy, pred_yaw, pred_prob, pred_length, pred_width), **kw)


def _random_set(rng: np.random.Generator, n=N, s=S, m=M, k=K) -> tuple:
    """Candidates and predictions crowded into a 30 m x 12 m patch so that about half the pairs collide."""
    t = np.linspace(0.0, 1.0, s)
    start = rng.uniform([-5, -4], [5, 4], (n, 1, 2))
    end = rng.uniform([5, -6], [25, 6], (n, 1, 2))
    ego = start + (end - start) * t[None, :, None] + rng.normal(0, 0.3, (n, s, 2))
    ego_yaw = rng.uniform(-0.6, 0.6, (n, 1)) + rng.normal(0, 0.05, (n, s))
    obs_start = rng.uniform([-5, -6], [30, 6], (m, 1, 1, 2))
    vel = rng.uniform([-15, -3], [15, 3], (m, k, 1, 2))
    pred_xy = obs_start + vel * t[None, None, :, None]
    pred_yaw = rng.uniform(-np.pi, np.pi, (m, k, 1)) + rng.normal(0, 0.1, (m, k, s))
    prob = rng.dirichlet(np.ones(k), m)
    length = rng.uniform(0.5, 12.0, m)
    width = rng.uniform(0.5, 3.0, m)
    arrays = (ego[..., 0], ego[..., 1], ego_yaw, pred_xy, pred_yaw, prob, length, width)
    return tuple(np.asarray(a, np.float32) for a in arrays)


def _random_config(rng: np.random.Generator) -> CollisionConfig:
    return CollisionConfig(ego_length=float(rng.uniform(3.0, 6.0)), ego_width=float(rng.uniform(1.4, 2.2)),
                           margin_lon=float(rng.choice([0.0, 0.5])), margin_lat=float(rng.choice([0.0, 0.3])),
                           num_modes=int(rng.choice([1, 2, ALL_MODES])))


def _near_touching(config, arrays, n: int, m: int) -> bool:
    """Whether candidate n comes within 1e-4 m of touching any mode of obstacle m at some step."""
    ex, ey, eyaw, pxy, pyaw, _, length, width = (a.astype(np.float64) for a in arrays)
    ego = np.stack([ex[n], ey[n], eyaw[n], np.full(S, config.ego_length + 2 * config.margin_lon),
                    np.full(S, config.ego_width + 2 * config.margin_lat)], -1)
    obs = np.concatenate([pxy[m], pyaw[m][..., None], np.full((K, S, 1), length[m]), np.full((K, S, 1), width[m])], -1)
    return bool(np.any(np.abs(contact_distance(np.broadcast_to(ego, obs.shape), obs)) < 1e-4))


def test_500_random_sets_match_drivability_checker():
    rng = np.random.default_rng(7)
    collisions = mismatches = 0
    for _ in range(500):
        config, arrays = _random_config(rng), _random_set(rng)
        jax_free = np.asarray(_check(config, *arrays).collision_free)
        dc_free = dc_collision_free(config, *arrays)
        assert not np.any(~dc_free & jax_free), "JAX missed a collision the drivability checker sees"
        for n, m in zip(*np.nonzero(dc_free != jax_free)):
            assert _near_touching(config, arrays, n, m)
            mismatches += 1
        collisions += int((~dc_free).sum())
    assert 0.2 < collisions / (500 * N * M) < 0.8
    assert mismatches <= 2
    assert _check_kernel._cache_size() >= 1


@pytest.mark.parametrize("tiers", [(1e-6,), (1 / 16, 1 / 4), (0.9,)])
def test_broad_phase_never_changes_the_result(tiers):
    """(1e-6,) forces the dense fallback, (0.9,) the compacted path, the default mixes both."""
    rng = np.random.default_rng(3)
    config = CollisionConfig(broad_phase_tiers=tiers, num_modes=2)
    exact = set()
    for _ in range(20):
        arrays = _random_set(rng, n=64, s=20, m=5, k=3)
        on = _check(config, *arrays, broad_phase=True)
        off = _check(config, *arrays, broad_phase=False)
        np.testing.assert_array_equal(on.collision_free, off.collision_free)
        np.testing.assert_array_equal(on.first_collision_step, off.first_collision_step)
        np.testing.assert_array_equal(on.min_distance, off.min_distance)
        assert int(off.exact_pairs) == 64 * 5
        exact.add(int(on.exact_pairs))
    assert max(exact) == 64 * 5 if tiers == (1e-6,) else max(exact) <= 64 * 5
    if tiers == (0.9,):
        assert min(exact) < 64 * 5


def test_broad_phase_skips_far_pairs():
    rng = np.random.default_rng(4)
    arrays = list(_random_set(rng, n=64, m=4))
    arrays[3] = arrays[3] + np.array([0.0, 500.0], np.float32)  # obstacles 0..2 far away
    arrays[3][3] -= np.array([0.0, 500.0], np.float32)  # obstacle 3 stays near ...
    arrays[1][32:] -= 500.0  # ... candidates 0..31 only
    config = CollisionConfig(broad_phase_tiers=(0.6,))
    result = _check(config, *arrays)
    assert int(result.exact_pairs) == 64 + 3 * 39  # obstacle 3 dense, the rest: one tier of ceil(0.6 * 64)
    assert np.all(np.asarray(result.collision_free)[32:])
    default = _check(CollisionConfig(), *arrays)  # tiers 1/16, 1/4 of N = 4, 16 slots
    assert int(default.exact_pairs) == 64 + 3 * 4
    np.testing.assert_array_equal(default.first_collision_step, result.first_collision_step)
    assert np.all(np.asarray(result.collision_free)[:, :3])
    assert np.all(np.asarray(result.min_distance)[:, :3] > 400)
    dense = _check(config, *arrays, broad_phase=False)
    np.testing.assert_array_equal(result.first_collision_step, dense.first_collision_step)


def test_first_collision_step_and_min_distance():
    """Ego drives along x at 1 m/step into a parked 4 x 2 box centred at x = 10."""
    x = np.arange(S, dtype=np.float32)[None, :]
    zeros = np.zeros_like(x)
    pred_xy = np.zeros((1, 1, S, 2), np.float32)
    pred_xy[..., 0] = 10.0
    config = CollisionConfig(ego_length=4.0, ego_width=2.0)
    out = _check(config, x, zeros, zeros, pred_xy, np.zeros((1, 1, S)), np.ones((1, 1)),
                           np.array([4.0]), np.array([2.0]))
    assert int(out.first_collision_step[0, 0]) == 6  # fronts meet at x = 6 (touching counts)
    assert not bool(out.collision_free[0, 0])
    assert float(out.min_distance[0, 0]) == 0.0
    far = _check(config, x - 30, zeros, zeros, pred_xy, np.zeros((1, 1, S)), np.ones((1, 1)),
                           np.array([4.0]), np.array([2.0]))
    expected = (10.0 - (S - 1 - 30)) - 2 * np.hypot(2.0, 1.0)
    assert int(far.first_collision_step[0, 0]) == S and bool(far.collision_free[0, 0])
    np.testing.assert_allclose(float(far.min_distance[0, 0]), expected, rtol=1e-5)


def test_margins_and_mode_selection():
    """Obstacle mode 0 (p=0.3) crosses the ego lane, mode 1 (p=0.7) passes 3 m to the side."""
    x = np.linspace(0.0, 20.0, S, dtype=np.float32)[None]
    zeros = np.zeros_like(x)
    pred_xy = np.zeros((1, 2, S, 2), np.float32)
    pred_xy[0, 0, :, 0] = 10.0
    pred_xy[0, 1, :, 0], pred_xy[0, 1, :, 1] = x[0], 3.0
    args = (x, zeros, zeros, pred_xy, np.zeros((1, 2, S)), np.array([[0.3, 0.7]]), np.array([4.0]), np.array([1.0]))
    free = lambda **kw: bool(_check(CollisionConfig(ego_width=2.0, **kw), *args).collision_free[0, 0])  # noqa: E731
    assert free(num_modes=1)  # top-1 is the side mode
    assert not free(num_modes=2) and not free()  # the crossing mode counts
    assert not free(num_modes=1, margin_lat=1.6)  # 3 m - 0.5 - 1.0 - 1.6 < 0
    assert free(num_modes=1, margin_lat=1.4, margin_lon=5.0)


def test_config_changes_do_not_recompile():
    rng = np.random.default_rng(5)
    arrays = _random_set(rng)
    _check(CollisionConfig(), *arrays)
    before = _check_kernel._cache_size()
    for kw in ({"num_modes": 1}, {"margin_lon": 0.7}, {"ego_length": 5.1, "margin_lat": 0.2}):
        _check(CollisionConfig(**kw), *arrays)
    assert _check_kernel._cache_size() == before


def test_no_obstacles():
    ex = np.zeros((5, S), np.float32)
    out = _check(CollisionConfig(), ex, ex, ex, np.zeros((0, K, S, 2)), np.zeros((0, K, S)),
                           np.zeros((0, K)), np.zeros(0), np.zeros(0))
    assert out.collision_free.shape == out.first_collision_step.shape == out.min_distance.shape == (5, 0)
    assert out.first_collision_step.dtype == jnp.int32


def test_nan_prediction_names_the_obstacle():
    arrays = list(_random_set(np.random.default_rng(6)))
    arrays[3][2, 1, 4, 0] = np.nan
    with pytest.raises(ValueError, match=r"pred_xy.*obstacle index\(es\) \[2\]"):
        _check(CollisionConfig(), *arrays)
    arrays = list(_random_set(np.random.default_rng(6)))
    arrays[4][1, 0, 0] = np.inf
    with pytest.raises(ValueError, match=r"pred_yaw.*\[1\]"):
        _check(CollisionConfig(), *arrays)


def test_zero_size_obstacle_is_a_point():
    x = np.zeros((1, S), np.float32)
    pred = np.zeros((2, 1, S, 2), np.float32)
    pred[0, 0, :, 0] = 2.0  # inside the 4.508 m ego box
    pred[1, 0, :, 0] = 2.4  # just outside
    args = (x, x, x, pred, np.zeros((2, 1, S)), np.ones((2, 1)), np.zeros(2), np.zeros(2))
    jax_free = np.asarray(_check(CollisionConfig(), *args).collision_free)
    np.testing.assert_array_equal(jax_free, [[False, True]])
    np.testing.assert_array_equal(dc_collision_free(CollisionConfig(), *args), jax_free)


def test_identical_poses_collide():
    rng = np.random.default_rng(8)
    ex, ey, eyaw = (rng.normal(0, 50, (4, S)).astype(np.float32) for _ in range(3))
    pred_xy = np.stack([ex, ey], -1)[:, None]  # obstacle m sits exactly on candidate m
    out = _check(CollisionConfig(), ex, ey, eyaw, pred_xy, eyaw[:, None], np.ones((4, 1)),
                           np.full(4, 4.508), np.full(4, 1.61))
    assert np.all(np.diag(np.asarray(out.first_collision_step)) == 0)


def test_non_finite_ego_counts_as_collision():
    arrays = list(_random_set(np.random.default_rng(9)))
    arrays[0][2, 5] = np.nan
    out = _check(CollisionConfig(), *arrays)
    assert not np.any(np.asarray(out.collision_free)[2])
    assert np.all(np.asarray(out.first_collision_step)[2] <= 5)
    assert not np.any(dc_collision_free(CollisionConfig(), *arrays)[2])


@pytest.mark.parametrize("index, bad, message", [
    (0, np.zeros(N), r"ego_x must have shape \[N,S\]"),
    (1, np.zeros((N, S + 1)), r"ego_y must have shape \[N,S\]"),
    (3, np.zeros((M, K, S, 3)), r"pred_xy must have shape \[M,K,S,2\]"),
    (4, np.zeros((M, K, S - 1)), r"pred_yaw must have shape \[M,K,S\]"),
    (5, np.zeros((M, K + 1)), r"pred_prob must have shape \[M,K\]"),
    (7, np.zeros(M + 1), r"pred_width must have shape \[M\]"),
    (6, -np.ones(M), r"pred_length is negative"),
])
def test_shape_contract_errors(index, bad, message):
    arrays = list(_random_set(np.random.default_rng(10)))
    arrays[index] = bad
    with pytest.raises(ValueError, match=message):
        _check(CollisionConfig(), *arrays)


def test_bad_config():
    arrays = _random_set(np.random.default_rng(11))
    with pytest.raises(ValueError, match="num_modes"):
        _check(CollisionConfig(num_modes=0), *arrays)
    with pytest.raises(ValueError, match="margin_lat"):
        _check(CollisionConfig(margin_lat=-2.0), *arrays)
    with pytest.raises(ValueError, match="broad_phase_tiers"):
        _check(CollisionConfig(broad_phase_tiers=(0.0,)), *arrays)
    with pytest.raises(TypeError, match="CollisionConfig"):
        _check(dataclasses.asdict(CollisionConfig()), *arrays)


def test_result_contract_and_jit_inside_caller():
    arrays = _random_set(np.random.default_rng(12))
    out = _check(CollisionConfig(), *arrays)
    assert isinstance(out, CollisionResult)
    assert out.collision_free.shape == (N, M) and out.collision_free.dtype == jnp.bool_
    assert out.first_collision_step.dtype == jnp.int32 and out.min_distance.dtype == jnp.float32
    assert np.all(np.asarray(out.first_collision_step) <= S)
    traced = jax.jit(lambda cfg, *a: _check(cfg, *a))(CollisionConfig(), *arrays)
    np.testing.assert_array_equal(traced.first_collision_step, out.first_collision_step)


def test_obstacles_must_be_an_obstacle_window():
    ex, ey, eyaw, *obstacles = _random_set(np.random.default_rng(13))
    with pytest.raises(TypeError, match="ObstacleWindow"):
        check_collisions(CollisionConfig(), ex, ey, eyaw, tuple(obstacles))
