"""Benchmark ffjax.baselines: primitive generation/loading and one planning cycle on the paper's set-ups.

For each primitive set (the shared 167 / 524 XMLs and the generated 21 x 17 set), each search variant
(GBFS, weighted A* w=3) and each of the paper's three set-ups on the built-in maps (left turn, straight,
overtake), it plans once from the set-up's start: with no obstacles, and (overtake) with the slow front
car as a static obstacle 35 m ahead. Times are wall-clock seconds from one run on a machine that may be
shared with other work, so treat them as rough; the first cycle of a new obstacle count includes the
JAX compile of the batched collision checker (run once before timing here).

A closed-loop section then replans every 0.2 s (executing 0.2 s of each plan) on the three set-ups, the
overtake one with the front car driving at 4 m/s along the ego lane (its exact future is the prediction),
until the goal is reached, a collision (drivability checker), or the set-up's time limit (or the end of
the goal's time window, whichever is first).

Usage: python experiments/bench_baseline.py [--shared ../shared] [--budget 30.0] [--expansions 10000]
                                            [--loop-set p167] [--json out.json] [--csv out.csv]

JSON keys (flat; SET in p167, p524, gen2071; ALG in gbfs, wastar; CASE in left_turn, straight, overtake,
overtake_blocked):
  generate_s_GRID             generation time of a grid without the cache (GRID in g6x7, g11x7, g21x17)
  count_GRID                  primitives after filtering
  load_s_SET / count_SET      XML loading time and count
  goal_CASE_SET_ALG           1 if the goal was reached, 0 otherwise
  search_s_CASE_SET_ALG       search wall time, s
  expansions_CASE_SET_ALG     nodes expanded
  expansions_per_s_CASE_SET_ALG
  loop_success_NAME / loop_collision_NAME   closed loop (NAME in left_turn, straight, overtake): 1 or 0
  loop_time_s_NAME                          simulated time until the end of the episode, s
  loop_cycle_median_s_NAME / loop_cycle_max_s_NAME   planning time per cycle (first cycle, with the jit
                                                     compile, excluded from the median)
  loop_fallbacks_NAME                       cycles that returned the braking fallback
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from commonroad.scenario.state import KSState

from ffjax.baselines import (
    BaselineConfig,
    GoalTest,
    MotionPrimitivePlanner,
    PrimitiveGrid,
    SearchConfig,
    generate_primitives,
    load_primitives,
)
from ffjax.collision import ALL_MODES, CollisionConfig, dc_collision_free
from ffjax.experiment import int_at_least, number_above, write_csv, write_json
from ffjax.interface import WorldView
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


def _front_car(path, s_start: float, t_now: float, *, horizon: float = 5.0, speed: float = 4.0) -> Prediction:
    """The front car at arclength ``s_start + speed * t`` on ``path`` (its exact future from ``t_now``)."""
    t = np.arange(0.0, horizon + 1e-9, 0.1)
    s = s_start + speed * (t_now + t)
    xy = np.stack([np.interp(s, path.s, path.x), np.interp(s, path.s, path.y)], axis=-1)[None, None]
    yaw = np.interp(s, path.s, path.theta)[None, None]
    return Prediction(t, xy, yaw, np.ones((1, 1)), np.array([4.1148]), np.array([2.5603]), np.array([1]))


def closed_loop(planner: MotionPrimitivePlanner, name: str) -> dict:
    """Replan every 0.2 s from the set-up's start until goal, collision or time limit."""
    view, _, _ = _view(name)
    setup = paper_setup(name)
    s_front = float(project(view.lanes.path, view.ego.x, view.ego.y)[0]) + 35.0
    planner.reset()
    cycles, fallbacks, success, collision = [], 0, False, False
    t_end = min(setup.time_limit, GoalTest(setup.goal).last_step * 0.1)     # after that the goal is unreachable
    while view.time < t_end and not (success or collision):
        pred = _front_car(view.lanes.path, s_front, view.time) if name == "overtake" else None
        plan = planner.plan(view, pred)
        cycles.append(plan.diagnostics["time_total"])
        fallbacks += plan.is_fallback
        tr = plan.trajectory
        last = min(2, len(tr) - 1)             # a plan may end at the goal before 0.2 s
        for k in range(1, last + 1):
            state = KSState(position=np.array([tr.x[k], tr.y[k]]), orientation=tr.yaw[k], velocity=tr.v[k],
                            steering_angle=0.0, time_step=int(round(view.time / 0.1)) + k)
            success |= bool(setup.goal.is_reached(state))
        if pred is not None:
            n = last + 1
            free = dc_collision_free(CollisionConfig(num_modes=ALL_MODES), tr.x[None, :n], tr.y[None, :n],
                                     tr.yaw[None, :n], pred.xy[:, :, :n], pred.yaw[:, :, :n], pred.prob,
                                     pred.length, pred.width)
            collision = not bool(free.all())
        ego = CartesianState(tr.x[last], tr.y[last], tr.yaw[last], tr.v[last], tr.a[last], tr.kappa[last])
        view = WorldView(time=view.time + 0.2, ego=ego, lanes=view.lanes, goal=view.goal, scenario=view.scenario)
    rest = cycles[1:] or cycles
    return {f"loop_success_{name}": int(success), f"loop_collision_{name}": int(collision),
            f"loop_time_s_{name}": round(view.time, 1), f"loop_cycle_median_s_{name}": float(np.median(rest)),
            f"loop_cycle_max_s_{name}": float(np.max(cycles)), f"loop_fallbacks_{name}": fallbacks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--shared", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared")
    parser.add_argument("--budget", type=number_above(0), default=SearchConfig().time_budget,
                        help="wall-clock guard per search, s")
    parser.add_argument("--expansions", type=int_at_least(1), default=SearchConfig().max_expansions,
                        help="expansion budget per search (the one that binds)")
    parser.add_argument("--loop-set", default="p167", help="primitive set of the closed-loop section")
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
    search = SearchConfig(time_budget=args.budget, max_expansions=args.expansions)
    loop_planner = MotionPrimitivePlanner(BaselineConfig(primitives=sets[args.loop_set], search=search))
    print(f"closed loop (0.2 s cycles, set {args.loop_set}, GBFS):")
    for name in ("left_turn", "straight", "overtake"):
        row = closed_loop(loop_planner, name)
        summary.update(row)
        print("  " + f"{name:10s} " + " ".join(f"{k.split('_' + name)[0][5:]}={v}" for k, v in row.items()))
    if args.json:
        write_json(args.json, summary)
    if args.csv:
        write_csv(args.csv, rows, header)


if __name__ == "__main__":
    main()
