"""Benchmark ffjax.baselines: primitive generation/loading and one planning cycle on the paper's set-ups.

For each primitive set (the shared 167 / 524 XMLs and the generated 21 x 17 set), each search variant
(GBFS, weighted A* w=3) and each of the paper's three set-ups on the built-in maps (left turn, straight,
overtake), it plans once from the set-up's start: with no obstacles, and (overtake) with the slow front
car as a static obstacle 35 m ahead. Times are wall-clock seconds from one run on a machine that may be
shared with other work, so treat them as rough; the first cycle of a new obstacle count includes the
JAX compile of the batched collision checker (run once before timing here).

Usage: python experiments/bench_baseline.py [--shared ../shared] [--budget 1.0] [--expansions 3000]
                                            [--json out.json] [--csv out.csv]

JSON keys (flat; SET in p167, p524, gen2071; ALG in gbfs, wastar; CASE in left_turn, straight, overtake,
overtake_blocked):
  generate_s_GRID             generation time of a grid without the cache (GRID in g6x7, g11x7, g21x17)
  count_GRID                  primitives after filtering
  load_s_SET / count_SET      XML loading time and count
  goal_CASE_SET_ALG           1 if the goal was reached, 0 otherwise
  search_s_CASE_SET_ALG       search wall time, s
  expansions_CASE_SET_ALG     nodes expanded
  expansions_per_s_CASE_SET_ALG
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

from ffjax.baselines import (BaselineConfig, MotionPrimitivePlanner, PrimitiveGrid, SearchConfig,
                             generate_primitives, load_primitives)
from ffjax.planner import WorldView
from ffjax.predict import Prediction
from ffjax.world import CartesianState, lane_geometry, paper_setup, project

FILES = {"p167": "V_0.0_20.0_Vstep_4.0_SA_-1.066_1.066_SAstep_0.18_T_0.5_Model_BMW_320i.xml",
         "p524": "V_0.0_20.0_Vstep_2.0_SA_-1.066_1.066_SAstep_0.18_T_0.5_Model_BMW_320i.xml"}
GRIDS = {"g6x7": PrimitiveGrid(num_v=6, num_steer=7), "g11x7": PrimitiveGrid(num_v=11, num_steer=7),
         "g21x17": PrimitiveGrid()}
ALGORITHMS = {"gbfs": SearchConfig(algorithm="gbfs"), "wastar": SearchConfig(algorithm="wastar", weight=3.0)}


def _view(name: str) -> tuple[WorldView, Prediction | None, str]:
    setup = paper_setup(name)
    lanes = lane_geometry(setup.loaded.scenario.lanelet_network, setup.route)
    x, y, yaw = setup.ego_start
    v0 = float(np.mean(setup.speed_range))
    view = WorldView(time=0.0, ego=CartesianState(x, y, yaw, v0), lanes=lanes, goal=setup.goal,
                     scenario=setup.loaded)
    return view, None, name


def _blocked_overtake() -> tuple[WorldView, Prediction, str]:
    view, _, _ = _view("overtake")
    path = view.lanes.path
    s0, _ = project(path, view.ego.x, view.ego.y)
    k = int(np.searchsorted(path.s, float(s0) + 35.0))
    t = np.arange(0.0, 5.0 + 1e-9, 0.1)
    xy = np.tile([path.x[k], path.y[k]], (1, 1, len(t), 1))
    pred = Prediction(t, xy, np.full((1, 1, len(t)), path.theta[k]), np.ones((1, 1)), np.array([4.1148]),
                      np.array([2.5603]), np.array([1]))
    return view, pred, "overtake_blocked"


def bench_primitives(shared: Path) -> tuple[dict, dict]:
    out, sets = {}, {}
    for key, grid in GRIDS.items():
        t0 = time.perf_counter()
        prims = generate_primitives.__wrapped__(grid)
        out[f"generate_s_{key}"], out[f"count_{key}"] = time.perf_counter() - t0, len(prims)
    for key, name in FILES.items():
        path = shared / "motion_primitives" / name
        if not path.is_file():
            continue
        t0 = time.perf_counter()
        sets[key] = load_primitives(path)
        out[f"load_s_{key}"], out[f"count_{key}"] = time.perf_counter() - t0, len(sets[key])
    gen = generate_primitives(PrimitiveGrid())
    sets[f"gen{len(gen)}"] = gen
    return out, sets


def bench_planning(sets: dict, args: argparse.Namespace) -> tuple[dict, list[dict]]:
    out, rows = {}, []
    cases = [_view("left_turn"), _view("straight"), _view("overtake"), _blocked_overtake()]
    for set_key, prims in sets.items():
        for alg, search in ALGORITHMS.items():
            search = SearchConfig(algorithm=search.algorithm, weight=search.weight, time_budget=args.budget,
                                  max_expansions=args.expansions)
            planner = MotionPrimitivePlanner(BaselineConfig(primitives=prims, search=search))
            for view, pred, case in cases:
                if pred is not None:
                    planner.plan(view, pred)              # warm-up: jit compile of this obstacle count
                plan = planner.plan(view, pred)
                d = plan.diagnostics
                tag = f"{case}_{set_key}_{alg}"
                out[f"goal_{tag}"] = int(d["status"] == "goal")
                out[f"search_s_{tag}"] = d["time_search"]
                out[f"expansions_{tag}"] = d["expansions"]
                out[f"expansions_per_s_{tag}"] = d["expansions"] / max(d["time_search"], 1e-9)
                rows.append(dict(case=case, set=set_key, algorithm=alg, status=d["status"],
                                 decision=plan.decision.value, expansions=d["expansions"], depth=d["depth"],
                                 search_s=round(d["time_search"], 4), plan_s=round(plan.trajectory.t[-1], 1)))
    return out, rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared")
    parser.add_argument("--budget", type=float, default=1.0, help="search time budget per cycle, s")
    parser.add_argument("--expansions", type=int, default=3000, help="expansion budget per cycle")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--csv", type=Path)
    args = parser.parse_args()
    summary, sets = bench_primitives(args.shared)
    planning, rows = bench_planning(sets, args)
    summary.update(planning)
    print("primitive sets:")
    for key in [k for k in summary if k.startswith("count_")]:
        grid = key[len("count_"):]
        timing = summary.get(f"generate_s_{grid}", summary.get(f"load_s_{grid}", float("nan")))
        print(f"  {grid:8s} {summary[key]:5d} primitives  {timing:.3f} s")
    header = ["case", "set", "algorithm", "status", "decision", "expansions", "depth", "search_s", "plan_s"]
    print(f"one planning cycle (budget {args.budget} s / {args.expansions} expansions):")
    print("  " + " ".join(f"{h:>16s}" for h in header))
    for row in rows:
        print("  " + " ".join(f"{str(row[h]):>16s}" for h in header))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1, sort_keys=True))
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=header)
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
