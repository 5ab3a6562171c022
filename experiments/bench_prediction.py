"""Inference latency of every predictor on real scenes with ≤ 16 agents (median over repeats).

    python experiments/bench_prediction.py --scenarios ../shared/scenarios --json results/bench_prediction.json

Scenes: the recorded NGSIM US-101 and inD/SinD files, sampled at several times,
the 16 obstacles nearest to the scene centre (plus the whole map, cropped to
100 m by the predictor). Each call asks for the planner's grid (dt 0.2 s,
51 steps). The machine's CPU is shared, so timings are noisy; the median is
reported with the load average before and after. QCNet caches its map encoding per map
(the map does not change between cycles), so after the warm-up call of each scene the
timings are of the steady state of a closed loop on one map; the warm-up call also traces QCNet's
inference graph (once per predictor; ``--qcnet-eager`` adds the same model run eagerly, as
``qcnet_eager``). JSON keys:
``<predictor>_median_ms``, ``<predictor>_p90_ms``, ``<predictor>_p95_ms``, ``agents_median``,
``<predictor>_cpu_median_ms`` (the thread's CPU time per call, less sensitive to load), ``threads``,
``load_before``, ``load_after`` (1-minute load average).
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import torch

from ffjax.experiment import int_at_least, write_json
from ffjax.predict import ConstantAccelerationPredictor, ConstantVelocityPredictor, QCNetPredictor
from ffjax.world import ObstacleHistory, histories, load_scenario, map_features, obstacle_tracks

REPO = Path(__file__).resolve().parents[1]
FILES = ("USA_US101-22_1_T-1.xml", "USA_US101-26_1_T-1.xml", "DEU_AachenHeckstrasse-1_30300_T-600.xml",
         "CHN_SIND-834_1052_T-1127.cr.xml")


def scenes(data: Path, max_agents: int):
    for name in FILES:
        sc = load_scenario(data / name).scenario
        tracks = [tr for tr in obstacle_tracks(sc, dt=0.1) if len(tr.t) > 1]
        mf = map_features(sc.lanelet_network)
        for now in (2.0, 3.0, 4.0):
            h = histories(tracks, now, duration=2.0, dt=0.1)
            ok = np.flatnonzero(h.valid[:, -1])
            if not len(ok):
                continue
            centre = h.xy[ok, -1].mean(axis=0)
            pick = ok[np.argsort(np.linalg.norm(h.xy[ok, -1] - centre, axis=1))[:max_agents]]
            yield ObstacleHistory(h.ids[pick], h.t, h.xy[pick], h.yaw[pick], h.v[pick], h.valid[pick],
                                  h.length[pick], h.width[pick]), mf


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenarios", type=Path, default=REPO.parent / "shared" / "scenarios")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped checkpoint")
    p.add_argument("--repeats", type=int_at_least(1), default=10)
    p.add_argument("--max-agents", type=int_at_least(1), default=16)
    p.add_argument("--threads", type=int_at_least(1), default=1)
    p.add_argument("--qcnet-eager", action="store_true", help="also time QCNet without the traced graph")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    if not args.scenarios.is_dir():
        p.error(f"scenario folder {args.scenarios} does not exist")
    torch.set_num_threads(args.threads)
    predictors = {"qcnet": QCNetPredictor.from_checkpoint(args.checkpoint), "cv": ConstantVelocityPredictor(),
                  "ca": ConstantAccelerationPredictor()}
    if args.qcnet_eager:
        predictors["qcnet_eager"] = QCNetPredictor.from_checkpoint(args.checkpoint, traced=False)
    data = list(scenes(args.scenarios, args.max_agents))
    times = {k: [] for k in predictors}
    cpu = {k: [] for k in predictors}  # this thread's CPU time: less sensitive to a loaded machine
    load_before = os.getloadavg()[0]
    for hist, mf in data:
        for name, pred in predictors.items():
            pred.predict(hist, mf, dt=0.2, num_steps=51)  # warm-up
            for _ in range(args.repeats):
                t0, c0 = time.perf_counter(), time.thread_time()
                pred.predict(hist, mf, dt=0.2, num_steps=51)
                times[name].append(1e3 * (time.perf_counter() - t0))
                cpu[name].append(1e3 * (time.thread_time() - c0))
    out = {"agents_median": float(np.median([len(h.ids) for h, _ in data])), "threads": args.threads,
           "scenes": len(data), "load_before": load_before, "load_after": os.getloadavg()[0]}
    print(f"{'predictor':<12}{'median ms':>10}{'p90 ms':>10}{'p95 ms':>10}{'cpu med':>10}   ({len(data)} scenes, "
          f"median "
          f"{out['agents_median']:.0f} agents, {args.threads} thread(s), load average {load_before:.1f} -> "
          f"{out['load_after']:.1f} on {os.cpu_count()} cores: shared CPU, noisy)")
    for name, ts in times.items():
        out[f"{name}_median_ms"], out[f"{name}_p90_ms"] = float(np.median(ts)), float(np.percentile(ts, 90))
        out[f"{name}_p95_ms"] = float(np.percentile(ts, 95))
        out[f"{name}_cpu_median_ms"] = float(np.median(cpu[name]))
        print(f"{name:<12}{out[f'{name}_median_ms']:>10.2f}{out[f'{name}_p90_ms']:>10.2f}{out[f'{name}_p95_ms']:>10.2f}"
              f"{out[f'{name}_cpu_median_ms']:>10.2f}")
    if args.json:
        write_json(args.json, out)


if __name__ == "__main__":
    main()
