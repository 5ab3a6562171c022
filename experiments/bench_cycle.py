"""Per-cycle latency of the FFStreams++ planner (median / p95 after warm-up) with the stage breakdown.

    python experiments/bench_cycle.py [--cycles 200] [--per-stream 2000] [--csv PATH] [--json PATH]

States: the paper's highway and intersection set-ups on the built-in maps, the ego at random places and
speeds, 4 obstacles with 2 prediction modes each (probabilities 0.6 / 0.4; the second mode drifts
sideways). Two planner configurations: the default and one whose level-1 streams sample at least
``--per-stream`` candidates each. Timings are wall clock on this machine; see the load average printed.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from ffjax.experiment import write_csv, write_json
from ffjax.interface import WorldView
from ffjax.planner import FFStreamsPlanner, LevelGrid, PlannerConfig
from ffjax.predict import Prediction
from ffjax.sim import make_episode
from ffjax.world import CartesianState, paper_setup, project

STAGES = ("t_prediction", "t_sampling_collision", "t_certify", "t_grounding", "t_search", "t_total")


def _two_mode(poses, speeds, rng, steps=61, dt=0.2) -> Prediction:
    t = dt * np.arange(steps)
    m = len(poses)
    xy = np.zeros((m, 2, steps, 2))
    yaw = np.zeros((m, 2, steps))
    for i, ((x, y, th), v) in enumerate(zip(poses, speeds)):
        for k, drift in enumerate((0.0, rng.uniform(-0.4, 0.4))):
            heading = th + drift * t / t[-1]
            xy[i, k, :, 0] = x + np.cumsum(np.r_[0, v * np.cos(heading[:-1]) * dt])
            xy[i, k, :, 1] = y + np.cumsum(np.r_[0, v * np.sin(heading[:-1]) * dt])
            yaw[i, k] = heading
    prob = np.tile([0.6, 0.4], (m, 1))
    return Prediction(t, xy, yaw, prob, np.full(m, 4.6), np.full(m, 1.9), np.arange(m))


def states(name: str, count: int, seed: int):
    """(view, prediction) pairs: the ego somewhere on the route, four obstacles around it."""
    rng = np.random.default_rng(seed)
    setup = paper_setup(name)
    episode = make_episode(setup, seed)
    lanes = episode.lanes
    s_start = float(project(lanes.path, *setup.ego_start[:2])[0])
    out = []
    for _ in range(count):
        s0 = s_start + (rng.uniform(0, 120) if name == "overtake" else rng.uniform(0, 12))
        x, y, th, kappa, _ = lanes.path.interpolate(s0)
        ego = CartesianState(float(x), float(y), float(th), float(rng.uniform(8, 14)), 0.0, float(kappa))
        poses, speeds = [], []
        for _ in range(4):
            side = rng.choice([0.0, 3.6, -3.6]) if name == "overtake" else rng.uniform(-8, 8)
            ox, oy, oth, _, _ = lanes.path.interpolate(s0 + rng.uniform(-40, 60))
            poses.append((float(ox - side * np.sin(oth)), float(oy + side * np.cos(oth)), float(oth)))
            speeds.append(float(rng.uniform(2, 16)))
        view = WorldView(time=0.0, ego=ego, lanes=lanes, conflict_s=episode.conflict_s, v_desired=episode.v_desired,
                         goal=setup.goal, scenario=setup.loaded)
        out.append((view, _two_mode(poses, speeds, rng)))
    return out


def dense_config(per_stream: int) -> PlannerConfig:
    """Level 1 with at least ``per_stream`` candidates per stream (20 speeds x 5 lateral x T in 0.2 s steps)."""
    n_t = max(1, int(np.ceil(per_stream / 100)))
    horizons = tuple(np.round(np.linspace(5.0 - 0.2 * (n_t - 1), 5.0, n_t), 1))
    level1 = LevelGrid(n_speeds=20, n_lateral=5, horizons=horizons, lateral_spread=0.5, top_k=3)
    base = PlannerConfig()
    return dataclasses.replace(base, levels=(level1,) + base.levels[1:])


def bench(config: PlannerConfig, name: str, cycles: int, seed: int) -> dict:
    planner = FFStreamsPlanner(config)
    data = states(name, cycles, seed)
    planner.warmup(*data[0])
    for view, pred in data[:5]:
        planner.plan(view, pred)                      # every level's kernels are warm
    records = []
    for view, pred in data:
        t0 = time.perf_counter()
        plan = planner.plan(view, pred)
        d = plan.diagnostics
        records.append({**{k: d[k] for k in STAGES}, "wall": time.perf_counter() - t0, "level": d["level"],
                        "candidates": sum(v for k, v in d.items() if k.startswith("candidates_"))})
    wall = np.array([r["wall"] for r in records]) * 1e3
    out = {"median_ms": float(np.median(wall)), "p95_ms": float(np.percentile(wall, 95)),
           "candidates_median": float(np.median([r["candidates"] for r in records])),
           "level1_share": float(np.mean([r["level"] == 1 for r in records])),
           "per_stream_level1": config.levels[0].size}
    for k in STAGES[:-1]:
        out[f"{k[2:]}_median_ms"] = float(np.median([r[k] for r in records]) * 1e3)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cycles", type=int, default=200)
    parser.add_argument("--per-stream", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--csv", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    configs = {"default": PlannerConfig(), f"dense{args.per_stream}": dense_config(args.per_stream)}
    rows = []
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; {args.cycles} cycles per cell")
    header = (f"{'config':12s} {'scenario':10s} {'per stream':>10s} {'cand/cycle':>10s} {'median ms':>9s} {'p95 ms':>7s} "
              f"{'L1 share':>8s} " + " ".join(f"{s[2:]:>10s}" for s in STAGES[:-1]))
    print(header)
    for cname, cfg in configs.items():
        for scenario in ("overtake", "left_turn"):
            r = bench(cfg, scenario, args.cycles, args.seed)
            rows.append({"config": cname, "scenario": scenario, **r})
            print(f"{cname:12s} {scenario:10s} {r['per_stream_level1']:10d} {r['candidates_median']:10.0f} "
                  f"{r['median_ms']:9.2f} {r['p95_ms']:7.2f} {r['level1_share']:8.0%} "
                  + " ".join(f"{r[f'{s[2:]}_median_ms']:10.2f}" for s in STAGES[:-1]))
    if args.csv:
        write_csv(args.csv, rows)
    if args.json:
        flat = {f"{k}_{r['config']}_{r['scenario']}": v for r in rows for k, v in r.items()
                if k not in ("config", "scenario")}
        write_json(args.json, flat)


if __name__ == "__main__":
    main()
