"""Benchmark ffjax.collision.check_collisions against the drivability checker.

Scene: a straight 3-lane highway (lanes at y = -3.5, 0, 3.5 m). Candidates
are smooth lane-keep / lane-change trajectories of an ego starting at x = 0,
20 m/s, with 10..30 m/s target speeds; M obstacles (the first M of one fixed
seeded set, the same for every N) drive on random lanes from 40 m behind to
120 m ahead of the ego, K = 2 modes (keep lane 0.7 / change lane and brake
0.3). S = 25 steps of 0.2 s. All inputs come from seeded numpy Generators.

For each (N, M) the JAX checker (public API, broad phase on and off) is timed
as the median of ``--repeats`` calls after a warm-up call; the drivability
checker (``dc_collision_free``: a Python loop over candidates building
TimeVariantCollisionObjects) is timed on the first ``--dc-candidates``
candidates of the same inputs and reported per candidate. Timings on a shared
CPU are noisy.

JSON keys (flat): ``candidates_per_s_n{N}_m{M}`` (median), ``candidates_per_s_best_n{N}_m{M}``
(fastest call), ``box_pairs_per_s_n{N}_m{M}`` (N*M*K*S / median time),
``candidates_per_s_nobroad_n{N}_m{M}``, ``dc_candidates_per_s_n{N}_m{M}``,
``ratio_n{N}_m{M}`` (JAX / DC candidates per second), ``exact_pair_fraction_n{N}_m{M}``,
``dc_mismatches_n{N}_m{M}`` (collision_free disagreements on the DC subset).
``--far-fraction F`` moves that fraction of the obstacles out of reach (a
sparse scene, where the broad phase has work to save).
"""
from __future__ import annotations

import argparse
import os
import time

import jax
import numpy as np

from ffjax.collision import CollisionConfig, ObstacleWindow, check_collisions, dc_collision_free, heading_from_positions
from ffjax.experiment import write_csv, write_json

DT, NUM_STEPS, NUM_MODES, LANES = 0.2, 25, 2, np.array([-3.5, 0.0, 3.5])


def make_candidates(rng: np.random.Generator, num_cand: int) -> tuple[np.ndarray, np.ndarray]:
    """Ego lane-keep / lane-change candidates: centre x, y ``[N,S]``, m."""
    t = np.arange(NUM_STEPS) * DT
    v_target = rng.uniform(10.0, 30.0, (num_cand, 1))
    horizon = rng.uniform(2.0, 5.0, (num_cand, 1))
    tau = np.minimum(t / horizon, 1.0)
    smooth = tau**3 * (10 - 15 * tau + 6 * tau**2)  # quintic 0 -> 1 over the horizon
    speed = 20.0 + (v_target - 20.0) * smooth
    ego_x = np.concatenate([np.zeros((num_cand, 1)), np.cumsum(0.5 * (speed[:, 1:] + speed[:, :-1]) * DT, 1)], 1)
    ego_y = (rng.choice(LANES, (num_cand, 1)) + rng.normal(0, 0.3, (num_cand, 1))) * smooth
    return ego_x, ego_y


def make_predictions(rng: np.random.Generator, num_obs: int) -> tuple[np.ndarray, ...]:
    """Obstacles on random lanes: ``xy [M,K,S,2]``, ``prob [M,K]``, ``length, width [M]``."""
    t = np.arange(NUM_STEPS) * DT
    lane = rng.choice(LANES, (num_obs, 1))
    x0 = rng.uniform(-40.0, 120.0, (num_obs, 1))
    v = rng.uniform(15.0, 28.0, (num_obs, 1))
    keep = np.stack([x0 + v * t, np.broadcast_to(lane, (num_obs, NUM_STEPS))], -1)
    shift = np.where(lane > 0, -3.5, 3.5) * np.minimum(t / 3.0, 1.0)
    other = np.stack([x0 + (v - 1.0) * t - 0.5 * np.minimum(t, 2.0) ** 2, lane + shift], -1)
    pred_xy = np.stack([keep, other], 1)  # [M,K,S,2]
    prob = np.tile([0.7, 0.3], (num_obs, 1))
    return pred_xy, prob, rng.uniform(4.0, 5.5, num_obs), rng.uniform(1.7, 2.1, num_obs)


def make_scene(seed: int, num_cand: int, num_obs: int, *, far_fraction: float = 0.0) -> tuple:
    """All arrays for one (N, M): obstacles are the first M of a fixed set, so N does not change them.

    ``far_fraction`` of the obstacles (the last ones) are moved 150 m + 60 m * i
    further ahead, out of reach of every candidate (a sparse scene).
    """
    ego_x, ego_y = make_candidates(np.random.default_rng([seed, 0]), num_cand)
    pred_xy, prob, length, width = (a[:num_obs] for a in make_predictions(np.random.default_rng([seed, 1]), 64))
    num_far = int(round(far_fraction * num_obs))
    if num_far:
        pred_xy = pred_xy.copy()
        pred_xy[num_obs - num_far:, ..., 0] += 150.0 + 60.0 * np.arange(num_far)[:, None, None]
    ego_yaw = np.asarray(heading_from_positions(np.stack([ego_x, ego_y], -1)))
    pred_yaw = np.asarray(heading_from_positions(pred_xy))
    return tuple(np.asarray(a, np.float32) for a in
                 (ego_x, ego_y, ego_yaw, pred_xy, pred_yaw, prob, length, width))


def _timings(fn, repeats: int) -> tuple[float, float]:
    """(median, best) seconds of ``repeats`` calls after one warm-up (compile) call."""
    jax.block_until_ready(fn())
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return float(np.median(times)), float(np.min(times))


def bench_one(config, num_cand: int, num_obs: int, *, repeats: int, dc_candidates: int, seed: int,
              far_fraction: float) -> dict:
    scene = make_scene(seed, num_cand, num_obs, far_fraction=far_fraction)
    scene_dev = [jax.device_put(a) for a in scene]
    ego_dev, obstacles_dev = scene_dev[:3], ObstacleWindow(*scene_dev[3:])
    t_broad, t_best = _timings(lambda: check_collisions(config, *ego_dev, obstacles_dev), repeats)
    t_dense, _ = _timings(lambda: check_collisions(config, *ego_dev, obstacles_dev, broad_phase=False), repeats)
    result = check_collisions(config, *ego_dev, obstacles_dev)
    sub = dc_candidates
    dc_args = (scene[0][:sub], scene[1][:sub], scene[2][:sub]) + scene[3:]
    start = time.perf_counter()
    dc_free = dc_collision_free(config, *dc_args)
    t_dc = (time.perf_counter() - start) / sub
    mismatches = int(np.sum(dc_free != np.asarray(result.collision_free)[:sub]))
    return {
        "candidates_per_s": num_cand / t_broad,
        "candidates_per_s_best": num_cand / t_best,
        "box_pairs_per_s": num_cand * num_obs * NUM_MODES * NUM_STEPS / t_broad,
        "candidates_per_s_nobroad": num_cand / t_dense,
        "dc_candidates_per_s": 1.0 / t_dc,
        "ratio": num_cand / t_broad * t_dc,
        "exact_pair_fraction": float(result.exact_pairs) / (num_cand * num_obs),
        "dc_mismatches": mismatches,
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, nargs="+", default=[1024, 4096, 16384])
    parser.add_argument("--m", type=int, nargs="+", default=[1, 4, 8, 16])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--dc-candidates", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--far-fraction", type=float, default=0.0,
                        help="fraction of obstacles moved out of reach (sparse scene); 0 = crowded highway")
    parser.add_argument("--csv", type=str, default=None, help="also write the table as CSV")
    parser.add_argument("--json", type=str, default=None, help="write flat summary keys as JSON")
    args = parser.parse_args(argv)
    config = CollisionConfig(num_modes=NUM_MODES)
    load = {"loadavg_1min": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    rows = []
    for num_cand in args.n:
        for num_obs in args.m:
            stats = bench_one(config, num_cand, num_obs, repeats=args.repeats,
                              dc_candidates=min(args.dc_candidates, num_cand), seed=args.seed,
                              far_fraction=args.far_fraction)
            rows.append({"N": num_cand, "M": num_obs, **stats})
    header = ("N", "M", "cand/s", "cand/s best", "box pairs/s", "cand/s nobroad", "DC cand/s", "ratio",
              "exact frac", "DC mism")
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}, K={NUM_MODES}, S={NUM_STEPS}, "
          f"far fraction {args.far_fraction}, median of {args.repeats} (shared CPU: timings are noisy), "
          f"load average {load['loadavg_1min']:.1f} -> {os.getloadavg()[0]:.1f} on {load['cpu_count']} cores; "
          "ratio = JAX / drivability checker, both timed in this run")
    print(" | ".join(f"{h:>12}" for h in header))
    for r in rows:
        print(" | ".join(f"{v:>12}" for v in (
            r["N"], r["M"], f"{r['candidates_per_s']:.3e}", f"{r['candidates_per_s_best']:.3e}",
            f"{r['box_pairs_per_s']:.3e}",
            f"{r['candidates_per_s_nobroad']:.3e}", f"{r['dc_candidates_per_s']:.3e}", f"{r['ratio']:.0f}",
            f"{r['exact_pair_fraction']:.3f}", r["dc_mismatches"])))
    if args.csv:
        write_csv(args.csv, rows)
    summary = {**load, "loadavg_1min_end": os.getloadavg()[0],
               **{f"{key}_n{r['N']}_m{r['M']}": r[key] for r in rows for key in r if key not in ("N", "M")}}
    if args.json:
        write_json(args.json, summary)
    return summary


if __name__ == "__main__":
    main()
