"""Benchmark ffjax.search: grounding and search time on layered random driving problems, against ENHSP.

For each size (configurations, 4 obstacles by default) it generates problems until ``--seeds`` of them
are solvable, grounds each once and runs weighted A* (h_FF, w = 1 and 3), EHC (h_FF) and optimal A*
(h_max); ENHSP (``-planner opt-hrmax``, JVM start included) runs on the first ``--enhsp-seeds`` of them.
Times are medians over the problems, in milliseconds of wall time (and process CPU time) on a machine
that may be shared, so treat them as rough.

Usage: python experiments/bench_search.py [--sizes 10 50 200 1000] [--seeds 20] [--json out.json] [--csv out.csv]

JSON keys (flat; ``N`` = configurations, ``A`` in wastar1, wastar3, ehc, astar_max):
  ground_ms_cN                 median grounding time
  search_ms_cN_A               median search time
  ground_search_ms_cN_A        median ground + search time
  ground_search_cpu_ms_cN_A    the same in process CPU time (less sensitive to other load on the machine)
  expansions_cN_A              median expansions
  cost_ratio_cN_A              median plan cost / optimal cost (solvable problems)
  operators_cN                 median number of ground operators after pruning
  solved_fraction_cN           fraction of generated problems with a plan (only those are timed)
  enhsp_wall_ms_cN             median ENHSP wall time (absent when skipped)
  enhsp_cost_match_cN          fraction of ENHSP runs whose optimal cost equals our A*/h_max cost (1e-5)
  loadavg_1min, loadavg_1min_end, cpu_count   the machine's load before and after the timed runs
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import statistics
import time

from ffjax.experiment import int_at_least, number_above, write_json
from ffjax.search import enhsp_available, ground, layered_driving_problem, run_enhsp, solve

SETTINGS = {"wastar1": dict(algorithm="wastar", heuristic="ff", weight=1.0),
            "wastar3": dict(algorithm="wastar", heuristic="ff", weight=3.0),
            "ehc": dict(algorithm="ehc", heuristic="ff", weight=1.0),
            "astar_max": dict(algorithm="astar", heuristic="max")}


def _median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan


def _run_one(problem, args: argparse.Namespace, with_enhsp: bool) -> dict:
    """Ground once, run every setting, optionally ENHSP: wall/CPU times (ms), expansions, costs."""
    t0, c0 = time.perf_counter(), time.process_time()
    task = ground(problem)
    row = {"ground_ms": (time.perf_counter() - t0) * 1e3, "ground_cpu": (time.process_time() - c0) * 1e3,
           "operators": len(task.operators)}
    for name, kw in SETTINGS.items():
        c0 = time.process_time()
        res = solve(task, **kw)
        row[name] = {"search_ms": res.time_search * 1e3, "cpu_ms": (time.process_time() - c0) * 1e3,
                     "expansions": res.expansions, "cost": res.cost}
    if with_enhsp:
        theirs = run_enhsp(problem, timeout=args.enhsp_timeout)
        row["enhsp_ms"] = theirs.wall_time * 1e3
        row["enhsp_match"] = theirs.status == "solved" and abs(theirs.cost - row["astar_max"]["cost"]) <= 1e-5
    return row


def bench_size(n_confs: int, args: argparse.Namespace) -> dict[str, float]:
    """All figures for one size over ``args.seeds`` solvable problems (keys as in the module docstring)."""
    rows, tried = [], 0
    while len(rows) < args.seeds and tried < 20 * args.seeds:
        problem = layered_driving_problem(n_confs, args.obstacles, seed=tried, goal=args.goal,
                                          p_checked=args.p_checked).problem
        tried += 1
        if solve(ground(problem), algorithm="astar", heuristic="max").status != "solved":
            continue  # unsolvable problems end at once (h = inf) and would only flatter the medians
        with_enhsp = args.enhsp and len(rows) < args.enhsp_seeds and n_confs <= args.enhsp_max_confs
        rows.append(_run_one(problem, args, with_enhsp))
    out = {"ground_ms": _median([r["ground_ms"] for r in rows]), "operators": _median([r["operators"] for r in rows]),
           "solved_fraction": len(rows) / tried}
    for name in SETTINGS:
        out[f"search_ms_{name}"] = _median([r[name]["search_ms"] for r in rows])
        out[f"ground_search_ms_{name}"] = _median([r["ground_ms"] + r[name]["search_ms"] for r in rows])
        out[f"ground_search_cpu_ms_{name}"] = _median([r["ground_cpu"] + r[name]["cpu_ms"] for r in rows])
        out[f"expansions_{name}"] = _median([r[name]["expansions"] for r in rows])
        out[f"cost_ratio_{name}"] = _median([r[name]["cost"] / r["astar_max"]["cost"] for r in rows
                                             if r["astar_max"]["cost"] > 0])
    enhsp = [r for r in rows if "enhsp_ms" in r]
    if enhsp:
        out["enhsp_wall_ms"] = _median([r["enhsp_ms"] for r in enhsp])
        out["enhsp_cost_match"] = sum(r["enhsp_match"] for r in enhsp) / len(enhsp)
    return out


def _table(summary: dict[int, dict[str, float]]) -> str:
    head = (f"{'confs':>6} {'ops':>5} {'solved':>6} {'ground':>7} "
            + " ".join(f"{'g+s ' + k:>17}" for k in SETTINGS)
            + f" {'exp wA*1':>8} {'cost wA*3':>9} {'cost EHC':>8} {'ENHSP':>8} {'match':>5}")
    lines = [head, "-" * len(head)]
    for n, row in summary.items():
        cells = " ".join(f"{row['ground_search_ms_' + k]:>8.2f}/{row['ground_search_cpu_ms_' + k]:<8.2f}"
                         for k in SETTINGS)
        lines.append(f"{n:>6} {row['operators']:>5.0f} {row['solved_fraction']:>6.2f} {row['ground_ms']:>7.2f} "
                     f"{cells} {row['expansions_wastar1']:>8.0f} {row['cost_ratio_wastar3']:>9.3f}"
                     f" {row['cost_ratio_ehc']:>8.3f} {row.get('enhsp_wall_ms', math.nan):>8.0f}"
                     f" {row.get('enhsp_cost_match', math.nan):>5.2f}")
    return "\n".join(lines) + ("\n(median ms; g+s = ground + search, wall/process-CPU; cost = median plan cost / "
                              "optimal cost; ENHSP = median wall ms incl. JVM start; match = fraction of equal "
                              "optimal costs)")


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int_at_least(1), nargs="+", default=[10, 50, 200, 1000])
    parser.add_argument("--obstacles", type=int_at_least(0), default=4)
    parser.add_argument("--seeds", type=int_at_least(1), default=20,
                        help="solvable problems per size (median over them)")
    parser.add_argument("--goal", choices=["target", "moved", "done"], default="target",
                        help="target: reach a given last-layer conf (multi-step); moved/done: as the planner asks")
    parser.add_argument("--p-checked", type=float, default=0.97, help="P(a trajectory clears an obstacle)")
    parser.add_argument("--enhsp-seeds", type=int_at_least(0), default=3)
    parser.add_argument("--enhsp-max-confs", type=int_at_least(1), default=200)
    parser.add_argument("--enhsp-timeout", type=number_above(0), default=300.0)
    parser.add_argument("--no-enhsp", dest="enhsp", action="store_false")
    parser.add_argument("--json", metavar="PATH")
    parser.add_argument("--csv", metavar="PATH")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error("--seeds must be >= 1")
    args.enhsp = args.enhsp and enhsp_available()
    layered_driving_problem(10, 1, seed=0)  # parse the packaged domain before timing
    load_start = os.getloadavg()[0]
    summary = {n: bench_size(n, args) for n in args.sizes}
    load_end = os.getloadavg()[0]
    print(f"load average (1 min) {load_start:.2f} -> {load_end:.2f} on {os.cpu_count()} cores")
    print(_table(summary))
    if not args.enhsp:
        print("ENHSP skipped (no java / up-enhsp, or --no-enhsp)")
    flat = {_key(k, n): v for n, row in summary.items() for k, v in row.items()}
    flat.update(loadavg_1min=load_start, loadavg_1min_end=load_end, cpu_count=os.cpu_count())
    if args.json:
        write_json(args.json, flat)
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["confs", *next(iter(summary.values())).keys()])
            writer.writerows([n, *row.values()] for n, row in summary.items())
    return flat


def _key(name: str, n: int) -> str:
    """``ground_search_ms_wastar1`` at 50 confs → ``ground_search_ms_c50_wastar1``;
    ``ground_ms`` → ``ground_ms_c50``."""
    for setting in SETTINGS:
        if name.endswith("_" + setting):
            return f"{name[:-len(setting) - 1]}_c{n}_{setting}"
    return f"{name}_c{n}"


if __name__ == "__main__":
    main()
