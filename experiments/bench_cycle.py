"""Per-cycle latency of the FFStreams++ planner (median / p95 after warm-up) with the stage breakdown.

    python experiments/bench_cycle.py [--cycles 200] [--per-stream 2000] [--csv PATH] [--json PATH]
    python experiments/bench_cycle.py --roofline [--repeats 20] [--json PATH]

States: the paper's highway and intersection set-ups on the built-in maps, the ego at random places and
speeds, 4 obstacles with 2 prediction modes each (probabilities 0.6 / 0.4; the second mode drifts
sideways). Two planner configurations: the default and one whose level-1 streams sample at least
``--per-stream`` candidates each; each dense row also reports its median as a ratio to the default's on the
same scenario (``ratio_vs_default``). Timings are wall clock on this machine; the load average (1 min) is
printed and written (``loadavg_1min`` before, ``loadavg_1min_end`` after).

``--roofline``: the dense configuration's level-1 kernel of one overtake cycle, split into its stages
(sampling, braking tail, masks, collision; each compiled alone on the previous stage's outputs) and fused:
FLOPs and bytes per candidate from XLA's cost analysis of each compiled function, the median time, and the
achieved FLOP/s and bytes/s as shares of this machine's peak measured in the same run (a 2048² float32
matmul, a 64 MiB copy, the fastest of ``--repeats`` calls each). XLA counts a loop's body once, so the
fused kernel (a ``lax.map`` over blocks of candidates) is costed as one block times the number of blocks.
Two counts from shapes alone sit next to XLA's: ``io B/cand``, the compulsory traffic (every array argument
read once, every output written once: what a stage would move if its intermediates never left the caches;
XLA's ``B/cand`` counts every fusion's operands and results), and, for the collision stage, the FLOPs of
testing every (candidate, obstacle, mode, step) exactly, counted in the source (``SAT_FLOPS_PER_PAIR_STEP``).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ffjax.collision import ObstacleWindow
from ffjax.experiment import write_csv, write_json
from ffjax.interface import WorldView
from ffjax.planner import (
    FFStreamsPlanner,
    LevelGrid,
    LevelParams,
    PlannerConfig,
    StreamContext,
    level_stages,
    prediction_window,
)
from ffjax.predict import Prediction
from ffjax.sampling import FrenetStart, PathTable
from ffjax.sim import make_episode
from ffjax.world import CartesianState, paper_setup, project, to_frenet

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


def level_inputs(config: PlannerConfig, name: str, seed: int):
    """The level-1 call of one ``states`` cycle, built like the planner builds it (route padded to the planner's
    512-point bucket, the root start, its stream context, the t = 0 prediction window)."""
    view, pred = states(name, 1, seed)[0]
    route = view.lanes.path
    pad = -len(route.s) % 512
    extra = route.ds * np.arange(1, pad + 1)
    path = PathTable.from_arrays(np.r_[route.s, route.s[-1] + extra],
                                 np.r_[route.x, route.x[-1] + extra * np.cos(route.theta[-1])],
                                 np.r_[route.y, route.y[-1] + extra * np.sin(route.theta[-1])],
                                 np.r_[route.theta, np.full(pad, route.theta[-1])], np.r_[route.kappa, np.zeros(pad)])
    st = to_frenet(route, view.ego)
    stack = lambda item: jax.tree.map(lambda a: np.asarray(a)[None], item)  # noqa: E731
    start = stack(FrenetStart(*(np.float32(getattr(st, k)) for k in ("s", "ds", "dds", "l", "dl", "ddl"))))
    ctx = stack(StreamContext.create(s0=float(st.s), v0=float(st.ds), lane_l=0.0, left_l=3.5, has_left=True,
                                     v_desired=view.v_desired, leader_s=float(st.s) + 30.0, leader_v=5.0,
                                     has_leader=True))
    top = pred.top_modes(config.collision.num_modes)
    xy, yaw = prediction_window(top, 0, config.sampling.num_steps + config.brake_steps)
    window = ObstacleWindow(xy, yaw, top.prob.astype(np.float32), top.length.astype(np.float32),
                            top.width.astype(np.float32))
    params = LevelParams.of(config, 2.3, start.s.shape[0])
    return (config.sampling, config.collision, path, start, ctx, window, window, params)


def _median_times(fn, args, repeats: int) -> tuple[float, float]:
    """Median (wall, process CPU) seconds of ``repeats`` calls after one untimed call. On a shared machine the
    CPU time (all of this process's threads) is the steadier measure of the work done."""
    jax.block_until_ready(fn(*args))
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        jax.block_until_ready(fn(*args))
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu))


def machine_peak(repeats: int) -> tuple[float, float]:
    """(FLOP/s of a 2048² float32 matmul, bytes/s of copying a 64 MiB float32 array), measured now: the
    fastest of ``repeats`` calls each (a peak is what the machine can do; on a shared machine the median
    measures the other load)."""
    n = 2048
    a = jnp.ones((n, n), jnp.float32)
    matmul = jax.jit(lambda u, v: u @ v)
    jax.block_until_ready(matmul(a, a))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(matmul(a, a))
        times.append(time.perf_counter() - t0)
    flops = 2.0 * n ** 3 / min(times)
    big = jnp.ones(16 * 2 ** 20, jnp.float32)
    copy = jax.jit(lambda u: u + 1.0, donate_argnums=0)   # one read and one write per element, in place (no
    big = jax.block_until_ready(copy(big))                # fresh pages to fault in on every call)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        big = jax.block_until_ready(copy(big))
        times.append(time.perf_counter() - t0)
    bandwidth = 2.0 * big.nbytes / min(times)
    return flops, bandwidth


def _cost(fn, args) -> tuple[float, float]:
    """(FLOPs, bytes accessed) of one call, by XLA's cost analysis of the compiled function."""
    analysis = fn.lower(*args).compile().cost_analysis()
    if isinstance(analysis, (list, tuple)):
        analysis = analysis[0]
    return float(analysis.get("flops", 0.0)), float(analysis.get("bytes accessed", 0.0))


def _io_bytes(fn, args) -> float:
    """Compulsory bytes of one call, from shapes: every array argument read once and every output written once
    (what a stage moves if none of its intermediates leave the caches)."""
    leaves = jax.tree.leaves(args) + jax.tree.leaves(jax.eval_shape(fn, *args))
    return float(sum(np.dtype(a.dtype).itemsize * int(np.prod(a.shape)) for a in leaves if hasattr(a, "shape")))


#: Floating-point operations per (candidate, obstacle, mode, step) of the collision stage, counted in
#: ``ffjax.collision``'s source: the broad phase's centre distance (dx, dy, dx² + dy²: 5) and the exact SAT
#: gap (offsets along A's axes 6, relative rotation 6 + 2 abs, four axis gaps 6 + 6 + 9 + 9, three max, the
#: centre offsets 2: 49) plus the hit test and the first-step min (3).
SAT_FLOPS_PER_PAIR_STEP = 5 + 49 + 3


def roofline(config: PlannerConfig, name: str, seed: int, repeats: int) -> list[dict]:
    """Per stage of the fused level kernel: FLOPs and bytes per candidate, time, achieved FLOP/s and bytes/s
    as shares of the machine peak measured in the same run."""
    args = level_inputs(config, name, seed)
    level = config.levels[0]
    stages = level_stages(*args, level=level, streams=config.registry, brake_steps=config.brake_steps)
    num_cand = level.size * len(config.registry)
    peak_flops, peak_bytes = machine_peak(repeats)
    print(f"machine peak (this run): {peak_flops / 1e9:.1f} GFLOP/s (2048² f32 matmul), "
          f"{peak_bytes / 1e9:.1f} GB/s (64 MiB copy)")
    rows = []
    for stage in stages:
        flops, nbytes = (stage.cost_repeats * c for c in _cost(stage.cost_fn, stage.cost_args))
        seconds, cpu = _median_times(stage.fn, stage.args, repeats)
        rows.append({"stage": stage.name, "flops_per_cand": flops / num_cand, "bytes_per_cand": nbytes / num_cand,
                     "io_bytes_per_cand": _io_bytes(stage.fn, stage.args) / num_cand,
                     "ms": 1e3 * seconds, "cpu_ms": 1e3 * cpu, "cand_per_s": num_cand / seconds,
                     "flops_share": flops / seconds / peak_flops, "bytes_share": nbytes / seconds / peak_bytes,
                     "intensity": flops / max(nbytes, 1.0)})
    parts = sum(r["ms"] for r in rows[:-1])
    parts_cpu = sum(r["cpu_ms"] for r in rows[:-1])
    print(f"{name}, level 1 of {num_cand} candidates (B=1, S={config.sampling.num_steps}, E={config.brake_steps}, "
          f"M={args[5].xy.shape[0]}, K={args[5].xy.shape[1]}); median of {repeats}")
    print(f"{'stage':14s} {'FLOP/cand':>10s} {'B/cand':>9s} {'io B/cand':>9s} {'FLOP/B':>7s} {'ms':>8s} {'cpu ms':>8s} "
          f"{'M cand/s':>9s} {'% peak FLOP':>11s} {'% peak B/s':>10s}")
    for r in rows:
        print(f"{r['stage']:14s} {r['flops_per_cand']:10.0f} {r['bytes_per_cand']:9.0f} {r['io_bytes_per_cand']:9.0f} "
              f"{r['intensity']:7.2f} {r['ms']:8.2f} {r['cpu_ms']:8.2f} {r['cand_per_s'] / 1e6:9.2f} "
              f"{100 * r['flops_share']:11.1f} {100 * r['bytes_share']:10.1f}")
    m, k, steps = args[5].xy.shape[:3]
    sat = SAT_FLOPS_PER_PAIR_STEP * m * k * steps
    collision = next(r for r in rows if r["stage"] == "collision")
    print(f"cross-check, collision FLOP/cand counted from the source: {sat} if every pair were tested exactly "
          f"({SAT_FLOPS_PER_PAIR_STEP} per candidate, obstacle, mode and step), {5 * m * k * steps} broad phase alone; "
          f"XLA's count {collision['flops_per_cand']:.0f}")
    for r in rows:
        r["collision_dense_flops_per_cand"] = float(sat)
    print(f"fused / sum of stages alone: {rows[-1]['ms'] / parts:.2f} wall ({rows[-1]['ms']:.2f} vs {parts:.2f} ms), "
          f"{rows[-1]['cpu_ms'] / parts_cpu:.2f} CPU ({rows[-1]['cpu_ms']:.2f} vs {parts_cpu:.2f} ms)")
    for r in rows:
        r.update(peak_gflops=peak_flops / 1e9, peak_gbytes_per_s=peak_bytes / 1e9,
                 fused_vs_parts=rows[-1]["ms"] / parts, fused_vs_parts_cpu=rows[-1]["cpu_ms"] / parts_cpu)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cycles", type=int, default=200)
    parser.add_argument("--per-stream", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--csv", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--roofline", action="store_true", help="the level kernel's roofline table instead")
    parser.add_argument("--repeats", type=int, default=20, help="timed calls per stage (--roofline)")
    args = parser.parse_args()
    load = {"loadavg_1min": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    if args.roofline:
        print(f"load average {load['loadavg_1min']:.1f} on {load['cpu_count']} cores")
        rows = roofline(dense_config(args.per_stream), "overtake", args.seed, args.repeats)
        load["loadavg_1min_end"] = os.getloadavg()[0]
        print(f"load average at the end {load['loadavg_1min_end']:.1f}")
        if args.csv:
            write_csv(args.csv, rows)
        if args.json:
            write_json(args.json, {**load, **{f"{k}_{r['stage'].replace(' ', '_')}": v for r in rows
                                              for k, v in r.items() if k != "stage"}})
        return
    configs = {"default": PlannerConfig(), f"dense{args.per_stream}": dense_config(args.per_stream)}
    rows = []
    print(f"load average {load['loadavg_1min']:.1f} on {load['cpu_count']} cores; {args.cycles} cycles per cell")
    header = (f"{'config':12s} {'scenario':10s} {'per stream':>10s} {'cand/cycle':>10s} {'median ms':>9s} "
              f"{'p95 ms':>7s} {'L1 share':>8s} " + " ".join(f"{s[2:]:>10s}" for s in STAGES[:-1]))
    print(header)
    for cname, cfg in configs.items():
        for scenario in ("overtake", "left_turn"):
            r = bench(cfg, scenario, args.cycles, args.seed)
            reference = next((q for q in rows if q["config"] == "default" and q["scenario"] == scenario), None)
            if reference is not None:
                r["ratio_vs_default"] = r["median_ms"] / reference["median_ms"]
            rows.append({"config": cname, "scenario": scenario, **r})
            print(f"{cname:12s} {scenario:10s} {r['per_stream_level1']:10d} {r['candidates_median']:10.0f} "
                  f"{r['median_ms']:9.2f} {r['p95_ms']:7.2f} {r['level1_share']:8.0%} "
                  + " ".join(f"{r[f'{s[2:]}_median_ms']:10.2f}" for s in STAGES[:-1]))
    load["loadavg_1min_end"] = os.getloadavg()[0]
    print("dense / default median: " + ", ".join(f"{r['scenario']} {r['ratio_vs_default']:.2f}" for r in rows
                                                 if "ratio_vs_default" in r)
          + f"; load average at the end {load['loadavg_1min_end']:.1f}")
    if args.csv:
        write_csv(args.csv, rows)
    if args.json:
        flat = {f"{k}_{r['config']}_{r['scenario']}": v for r in rows for k, v in r.items()
                if k not in ("config", "scenario")}
        write_json(args.json, {**load, **flat})


if __name__ == "__main__":
    main()
