"""``SamplingConfig.a_release_time``: a start beyond a_max (braking harder than the sampler's bound) may
release the excess linearly; 0 (the paper's) keeps every sample within a_max. JAX vs the numpy reference."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.sampling import EndGrid, FrenetStart, SamplingConfig, sample_candidates, sample_candidates_numpy


def _braking_case(a0: float, n: int = 240, seed: int = 3):
    rng = np.random.default_rng(seed)
    start = FrenetStart.create(s=0.0, ds=10.0, dds=a0, l=0.0, dl=0.0, ddl=0.0)
    T = rng.uniform(1.5, 5.0, n)
    v_end = rng.uniform(0.0, 12.0, n)
    grid = EndGrid.create(T=T, quintic_lon=np.zeros(n, bool), s_end=np.zeros(n), v_end=v_end,
                          a_end=np.zeros(n), l_end=np.zeros(n), v_desired=np.full(n, 8.0), l_desired=np.zeros(n),
                          lat_stretch=np.zeros(n, bool))
    return start, grid


def _ok_acc(config, path, start, grid):
    ours = np.asarray(sample_candidates(config, path, start, grid).ok_acc)
    ref = np.asarray(sample_candidates_numpy(config, path, start, grid)["ok_acc"])
    return ours, ref


def test_without_release_no_candidate_from_a_start_beyond_a_max_is_feasible(straight_path):
    start, grid = _braking_case(-5.0)
    ours, ref = _ok_acc(SamplingConfig(), straight_path, start, grid)
    assert not ours.any() and not ref.any()


def test_release_admits_exactly_the_candidates_under_the_shrinking_bound(straight_path):
    config = SamplingConfig(a_release_time=1.0)
    start, grid = _braking_case(-5.0)
    ours, ref = _ok_acc(config, straight_path, start, grid)
    assert 0.1 < ours.mean() < 0.9                       # both outcomes occur
    assert (ours == ref).mean() > 0.99
    # Independently: the longitudinal quartic's |s̈| against 2 + 3·max(0, 1 − t/1 s) (straight path: a = s̈)
    out = sample_candidates(config, straight_path, start, grid)
    t = config.times()
    bound = 2.0 + 3.0 * np.clip(1.0 - t / 1.0, 0.0, 1.0)
    within = np.all(np.abs(np.asarray(out.a)) <= bound + 1e-3, axis=1)
    clearly = np.all(np.abs(np.asarray(out.a)) <= bound - 1e-3, axis=1) | ~within
    assert np.array_equal(ours[clearly], within[clearly])


@pytest.mark.parametrize("a0", [-1.5, 1.5])
def test_a_start_within_a_max_is_judged_as_without_release(straight_path, a0):
    start, grid = _braking_case(a0)
    plain, _ = _ok_acc(SamplingConfig(), straight_path, start, grid)
    released, ref = _ok_acc(SamplingConfig(a_release_time=1.0), straight_path, start, grid)
    assert np.array_equal(plain, released) and np.array_equal(released, ref)
