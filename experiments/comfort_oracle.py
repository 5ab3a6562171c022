"""Comfort oracle over seeds (comfort issue 16): for each seed, does any safe plan stay within the normal
driver's OPM bounds given the true future (``ffjax.experiment.solve_oracle``)? And within the aggressive ones?

Usage: python experiments/comfort_oracle.py --setup left_turn|straight|overtake|all [--seeds 0-99]
                                            [--json PATH] [--s-bin M] [--v-bin M/S] [--jerk-levels N]
                                            [--time-gap S]

Prints per set-up: seeds, comfortably solvable share, aggressive-solvable share, median earliest goal time
of the comfortable profiles; the load average and the wall time. ``--json`` writes
``{"rows": [...], "summary": {...}}``: one row per (set-up, seed) with the solvable flags, the earliest goal
times (s, null if none) and the discretisation. The oracle is conservative (a coarse grid may miss
solutions), see its docstring. ``--time-gap S`` (the intersections) also keeps the ego S seconds clear of
every obstacle's path before and after it (a post-encroachment time): with 0 the oracle accepts passing in
front of a crossing car by a tenth of a second, which no careful driver (and no planner margin) does.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import time

from ffjax.experiment import default_grid, default_scenarios_dir, oracle_row, write_json
from ffjax.sim import make_episode
from ffjax.world import SETUP_NAMES, paper_setup


def _seeds(text: str) -> list[int]:
    """``"0-99"`` or ``"3"`` or ``"1,4,7"``."""
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def _median(values: list[float]) -> float:
    return statistics.median(values) if values else math.nan


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--setup", choices=[*SETUP_NAMES, "all"], default="all")
    parser.add_argument("--seeds", type=_seeds, default=_seeds("0-99"), help="e.g. 0-99 or 1,4,7")
    parser.add_argument("--json", type=str, default=None, help="write the rows and the summary as JSON")
    parser.add_argument("--s-bin", type=float, default=None, help="s bin, m (default: the set-up's default_grid)")
    parser.add_argument("--v-bin", type=float, default=None, help="speed bin, m/s")
    parser.add_argument("--jerk-levels", type=int, default=None, help="jerk choices per step")
    parser.add_argument("--time-gap", type=float, default=0.0,
                        help="s the ego keeps clear of every obstacle before and after it passes a point "
                             "(intersections; default 0 = touching only)")
    args = parser.parse_args(argv)
    setups = SETUP_NAMES if args.setup == "all" else (args.setup,)
    load0, t0 = os.getloadavg()[0], time.perf_counter()
    rows: list[dict] = []
    for name in setups:
        setup = paper_setup(name, map_kind="real", scenarios_dir=default_scenarios_dir())
        for seed in args.seeds:
            t_seed = time.perf_counter()
            episode = make_episode(setup, seed)
            base = default_grid(episode)
            grid = dataclasses.replace(base, **{k: v for k, v in (("s_bin", args.s_bin), ("v_bin", args.v_bin),
                                                                  ("jerk_levels", args.jerk_levels)) if v is not None})
            row = oracle_row(episode, grid, time_gap=args.time_gap)
            row["wall_s"] = time.perf_counter() - t_seed
            rows.append(row)
            print(f"{name} seed {seed}: v0 {row['ego_speed']:.2f} comfortable {row['comfortably_solvable']} "
                  f"(goal {row['comfort_goal_time']}) aggressive {row['aggressive_solvable']} "
                  f"(goal {row['aggressive_goal_time']}) {row['wall_s']:.1f}s", flush=True)
    summary = {}
    print(f"{'setup':>10} | {'seeds':>5} | {'comfortable':>11} | {'aggressive':>10} | {'median goal s':>13}")
    for name in setups:
        mine = [r for r in rows if r["setup"] == name]
        comfortable = [r for r in mine if r["comfortably_solvable"]]
        share_c = len(comfortable) / len(mine) if mine else math.nan
        share_a = sum(r["aggressive_solvable"] for r in mine) / len(mine) if mine else math.nan
        median_goal = _median([r["comfort_goal_time"] for r in comfortable])
        summary[name] = dict(seeds=len(mine), comfortable_share=share_c, aggressive_share=share_a,
                             median_comfort_goal_time=None if math.isnan(median_goal) else median_goal)
        print(f"{name:>10} | {len(mine):>5} | {share_c:>11.2f} | {share_a:>10.2f} | {median_goal:>13.1f}")
    wall = time.perf_counter() - t0
    print(f"wall {wall:.1f} s; load average {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if args.json:
        clean = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows]
        write_json(args.json, {"rows": clean, "summary": summary, "wall_s": wall, "loadavg_1min": load0})
    return rows


if __name__ == "__main__":
    main()
