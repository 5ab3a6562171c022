"""Benchmark ffjax.sampling: candidates per second of the full sampler vs the numpy reference.

One call = polynomials + Frenet samples + Frenet→Cartesian + constraint masks + cost J for N
candidates on S time steps (default 25: t = 0..4.8 s, dt 0.2 s), on a synthetic curved reference
path (straight, clothoid, arc of radius 25 m, clothoid, straight; ds = 0.5 m). Half the candidates
are quartic velocity keeping, half quintic position targets; horizons 2-5 s, lateral targets
±3.5 m. Each N is jit-compiled once, warmed up, then timed `--repeats` times (median, with
`block_until_ready`). The numpy reference (`sample_candidates_numpy`, a per-candidate loop) is
timed on the first `--ref-subset` candidates and extrapolated per candidate to N (it is linear in
N). Timings are wall-clock on a machine that may be shared with other work: treat them as noisy.

`--tune-malloc` (glibc only) raises malloc's trim/mmap thresholds first, so the ~6 MB of
output buffers per call at N = 4096 are reused instead of being returned to the OS and
page-faulted back in (about 1 ms of system time per call on this machine); off by default.

Usage: python experiments/bench_sampling.py [--sizes 256 1024 4096 16384 65536] [--steps 25]
           [--repeats 20] [--ref-subset 256] [--seed 0] [--tune-malloc]
           [--csv out.csv] [--json out.json]

JSON keys (flat; N in the sizes):
  candidates_per_s_nN       N / median seconds per call
  median_ms_nN, p10_ms_nN, p90_ms_nN   call time percentiles, ms
  speedup_vs_numpy_nN       numpy reference time (extrapolated) / median JAX time
  numpy_us_per_candidate    reference time per candidate, µs
  num_steps, repeats, cpu_count, loadavg_1min, malloc_tuned   context of the run
"""
from __future__ import annotations

import argparse
import ctypes
import os
import time

import jax
import numpy as np

from ffjax.experiment import write_csv, write_json
from ffjax.sampling import (
    FrenetStart,
    PathTable,
    SamplingConfig,
    concat_grids,
    position_grid,
    sample_candidates,
    sample_candidates_numpy,
    velocity_keeping_grid,
)


def curved_path(length: float = 400.0, ds: float = 0.5) -> PathTable:
    fine = np.linspace(0.0, length, int(length / 0.01) + 1)
    kappa = np.interp(fine, [0, 20, 50, 90, 120, length], [0, 0, 1 / 25, 1 / 25, 0, 0])
    step = np.diff(fine)
    theta = np.concatenate([[0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * step)])
    x = np.concatenate([[0], np.cumsum(0.5 * (np.cos(theta[1:]) + np.cos(theta[:-1])) * step)])
    y = np.concatenate([[0], np.cumsum(0.5 * (np.sin(theta[1:]) + np.sin(theta[:-1])) * step)])
    s = np.arange(0.0, length + 1e-9, ds)
    return PathTable.from_arrays(s, *(np.interp(s, fine, f) for f in (x, y, theta, kappa)))


def grid_of_size(n: int, start_s: float, rng: np.random.Generator):
    """N = n candidates: n/2 velocity keeping and n/2 position targets (16 lateral × 4 horizons)."""
    per_axis = max(1, n // 128)
    lateral, horizons = np.linspace(-3.5, 3.5, 16), np.array([2.0, 3.0, 4.0, 5.0])
    keep = velocity_keeping_grid(np.sort(rng.uniform(0.0, 20.0, per_axis)), lateral, horizons,
                                 v_desired=12.0, l_desired=0.0)
    target = position_grid(start_s + np.sort(rng.uniform(20.0, 60.0, per_axis)), [0.0], lateral,
                           horizons, v_desired=12.0, l_desired=0.0)
    grid = concat_grids(keep, target)
    if grid.size != n:
        raise ValueError(f"size {n} is not a multiple of 128 (got {grid.size})")
    return grid


def time_jax(config, path, start, grid, repeats: int) -> np.ndarray:
    jax.block_until_ready(sample_candidates(config, path, start, grid))  # compile
    for _ in range(3):
        jax.block_until_ready(sample_candidates(config, path, start, grid))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(sample_candidates(config, path, start, grid))
        times.append(time.perf_counter() - t0)
    return np.array(times)


def time_numpy(config, path, start, grid, subset: int) -> float:
    """Seconds per candidate of the numpy reference, on the first `subset` candidates."""
    part = jax.tree.map(lambda a: a[:subset], grid)
    t0 = time.perf_counter()
    sample_candidates_numpy(config, path, start, part)
    return (time.perf_counter() - t0) / part.size


def tune_malloc() -> bool:
    """glibc mallopt: keep freed buffers in the heap (M_TRIM_THRESHOLD, M_MMAP_THRESHOLD)."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3
    return bool(libc.mallopt(m_trim_threshold, 1 << 30) and libc.mallopt(m_mmap_threshold, 32 << 20))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 1024, 4096, 16384, 65536])
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--ref-subset", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tune-malloc", action="store_true")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    load_start = os.getloadavg()[0]
    malloc_tuned = tune_malloc() if args.tune_malloc else False
    rng = np.random.default_rng(args.seed)
    config, path = SamplingConfig(num_steps=args.steps), curved_path()
    start = FrenetStart.create(s=10.0, ds=10.0, dds=0.0, l=0.5, dl=0.2, ddl=0.0)
    per_candidate_np = time_numpy(config, path, start, grid_of_size(256, 10.0, rng),
                                  args.ref_subset)
    rows = []
    for n in args.sizes:
        times = time_jax(config, path, start, grid_of_size(n, 10.0, rng), args.repeats)
        median = float(np.median(times))
        rows.append(dict(N=n, median_ms=1e3 * median, p10_ms=1e3 * np.percentile(times, 10),
                         p90_ms=1e3 * np.percentile(times, 90), candidates_per_s=n / median,
                         numpy_ms=1e3 * per_candidate_np * n,
                         speedup_vs_numpy=per_candidate_np * n / median))

    print(f"sampling benchmark: S={args.steps}, median of {args.repeats} calls, "
          f"numpy reference {1e6 * per_candidate_np:.0f} us/candidate "
          f"(timed on {args.ref_subset}, extrapolated), loadavg {load_start:.2f} -> {os.getloadavg()[0]:.2f}, "
          f"malloc tuned: {malloc_tuned}")
    print(f"{'N':>7} {'median ms':>10} {'p10-p90 ms':>15} {'cand/s':>12} {'numpy ms':>10} "
          f"{'speedup':>8}")
    for r in rows:
        print(f"{r['N']:>7} {r['median_ms']:>10.3f} {r['p10_ms']:>7.3f}-{r['p90_ms']:<7.3f} "
              f"{r['candidates_per_s']:>12.3e} {r['numpy_ms']:>10.1f} "
              f"{r['speedup_vs_numpy']:>8.0f}")
    if args.csv:
        write_csv(args.csv, rows)
    if args.json:
        summary = dict(numpy_us_per_candidate=1e6 * per_candidate_np, num_steps=args.steps,
                       repeats=args.repeats, cpu_count=os.cpu_count(),
                       loadavg_1min=load_start, loadavg_1min_end=os.getloadavg()[0], malloc_tuned=int(malloc_tuned))
        for r in rows:
            for key in ("candidates_per_s", "median_ms", "p10_ms", "p90_ms", "speedup_vs_numpy"):
                summary[f"{key}_n{r['N']}"] = r[key]
        write_json(args.json, summary)


if __name__ == "__main__":
    main()
