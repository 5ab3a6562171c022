"""Jerk-limited speed changes (``EndGrid.ramp_lon``, ``ramp_grid``): the JAX closed form against the numpy
reference's bisection, and the profile's defining properties recomputed from the samples."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.sampling import EndGrid, FrenetStart, SamplingConfig, ramp_grid, sample_candidates, sample_candidates_numpy

DT = 0.2


def _random_ramps(rng: np.random.Generator, n: int = 200):
    start = FrenetStart.create(s=rng.uniform(5, 30), ds=rng.uniform(0, 14), dds=rng.uniform(-3, 2),
                               l=rng.uniform(-0.5, 0.5), dl=0.0, ddl=0.0)
    grid = EndGrid.create(T=rng.choice([2.0, 3.0, 5.0], n), quintic_lon=np.zeros(n, bool), s_end=np.zeros(n),
                          v_end=rng.uniform(0, 15, n), a_end=np.zeros(n), l_end=rng.uniform(-0.6, 0.6, n),
                          v_desired=np.full(n, 10.0), l_desired=np.zeros(n), lat_stretch=np.zeros(n, bool),
                          ramp_lon=np.ones(n, bool), ramp_jerk=rng.uniform(0.4, 3.0, n),
                          ramp_acc=rng.uniform(0.8, 6.0, n))
    return start, grid


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ramp_matches_the_reference_bisection(straight_path, seed):
    config = SamplingConfig(num_steps=26, a_max=4.0, a_release_time=1.0)
    start, grid = _random_ramps(np.random.default_rng(seed))
    ours = {k: np.asarray(v) for k, v in vars(sample_candidates(config, straight_path, start, grid)).items()}
    ref = sample_candidates_numpy(config, straight_path, start, grid)
    for key, tol in (("s", 2e-3), ("ds", 1e-3), ("dds", 1e-3), ("end_s", 2e-3), ("end_ds", 1e-3),
                     ("end_dds", 1e-3), ("cost_jerk", 1e-3), ("cost", 1e-3)):
        scale = 1.0 + np.abs(ref[key])
        assert np.max(np.abs(ours[key] - ref[key]) / scale) < tol, key
    assert (ours["feasible"] == ref["feasible"]).mean() > 0.99
    assert 0 < ours["feasible"].sum() < len(ours["feasible"])     # both outcomes occur


def test_ramp_profile_properties(straight_path):
    """From each start: |jerk| ≤ J and |a| ≤ max(min(A, a_max), |a0|) on the samples, the target speed held once
    reached, and the profile time-optimal in the sense that the jerk is ±J until the acceleration plateau or the
    end (checked: the speed is reached no later than the bound (|Δv| + a0²/J)/A + 2A/J)."""
    a_max = 4.0
    config = SamplingConfig(num_steps=101, dt=0.1, a_max=a_max)
    rng = np.random.default_rng(7)
    for _ in range(20):
        v0, a0 = rng.uniform(0, 14), rng.uniform(-2, 2)
        start = FrenetStart.create(s=0.0, ds=v0, dds=a0, l=0.0, dl=0.0, ddl=0.0)
        v1, jerk, acc = rng.uniform(0, 14, 8), rng.uniform(0.5, 2.0), rng.uniform(1.0, 5.0)
        out = sample_candidates(config, straight_path, start,
                                ramp_grid(v1, [0.0], [5.0], jerk=jerk, acc=acc, v_desired=10.0, l_desired=0.0))
        ds, dds = np.asarray(out.ds), np.asarray(out.dds)
        fd_jerk = np.abs(np.diff(dds, axis=1)) / config.dt
        assert fd_jerk.max() <= jerk * (1 + 1e-3) + 1e-4
        assert np.abs(dds).max() <= max(min(acc, a_max - 1e-3), abs(a0)) + 1e-4
        cap = min(acc, a_max - 1e-3)
        bound = (np.abs(v1 - v0) + a0 * a0 / jerk) / cap + 2 * cap / jerk + 2 * abs(a0) / jerk
        for k in range(len(v1)):
            reached = np.flatnonzero(np.abs(ds[k] - v1[k]) < 1e-3)
            if bound[k] < 9.0:
                assert reached.size and config.dt * reached[0] <= bound[k] + config.dt
                assert np.all(np.abs(ds[k, reached[0]:] - v1[k]) < 2e-3)


def test_a_stop_ends_at_rest_and_never_reverses(straight_path):
    config = SamplingConfig(num_steps=51, a_max=5.0)
    start = FrenetStart.create(s=0.0, ds=9.0, dds=0.0, l=0.0, dl=0.0, ddl=0.0)
    out = sample_candidates(config, straight_path, start,
                            ramp_grid([0.0], [0.0], [5.0], jerk=1.9, acc=4.5, v_desired=10.0, l_desired=0.0))
    ds = np.asarray(out.ds[0])
    assert ds.min() > -1e-4 and abs(ds[-1]) < 1e-4 and bool(out.ok_forward[0])
    # From rest acceleration to rest the speed is point-symmetric about the middle: distance = v0/2 · duration,
    # with the peak min(sqrt(J·v0), A) (here 4.14 < 4.5: no plateau).
    jerk, acc, v0 = 1.9, 4.5, 9.0
    peak = min(np.sqrt(jerk * v0), acc)
    duration = 2 * peak / jerk + max(v0 - peak * peak / jerk, 0.0) / peak
    distance = 0.5 * v0 * duration
    assert abs(float(out.s[0, -1]) - distance) < 1e-2


def test_polynomial_candidates_are_unchanged_by_the_ramp_fields(straight_path):
    """A grid without ramp candidates samples exactly as before: the optional fields default to off."""
    config = SamplingConfig()
    start = FrenetStart.create(s=0.0, ds=8.0, dds=0.5, l=0.2, dl=0.0, ddl=0.0)
    fields = dict(T=[3.0, 5.0], quintic_lon=[False, True], s_end=[0.0, 45.0], v_end=[10.0, 9.0], a_end=[0.0, 0.0],
                  l_end=[0.0, 0.5], v_desired=[10.0, 10.0], l_desired=[0.0, 0.0])
    plain = sample_candidates(config, straight_path, start, EndGrid.create(**fields))
    explicit = sample_candidates(config, straight_path, start,
                                 EndGrid.create(**fields, ramp_lon=[False, False], ramp_jerk=[9.0, 0.1],
                                                ramp_acc=[0.2, 7.0]))
    for key in ("s", "ds", "dds", "x", "y", "cost", "end_s"):
        assert np.array_equal(np.asarray(getattr(plain, key)), np.asarray(getattr(explicit, key))), key


def test_ramp_limits_must_be_positive():
    fields = dict(T=[3.0], quintic_lon=[False], s_end=[0.0], v_end=[1.0], a_end=[0.0], l_end=[0.0],
                  v_desired=[1.0], l_desired=[0.0], ramp_lon=[True], ramp_acc=[1.0])
    with pytest.raises(ValueError, match="ramp_jerk"):
        EndGrid.create(**fields, ramp_jerk=[0.0])
