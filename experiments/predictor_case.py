"""One episode under several predictors, side by side: where a learned predictor changes the decision.

    python experiments/predictor_case.py --scenario left_turn --seed 78 --predictors cv qcnet \
        --set conflict_reservation=false --out results/predictor_case [--at 2.0] [--json PATH]

Runs the episode once per predictor with the same planner config (``--set`` as in paper_tables), prints each
run's outcome, goal time and decisions, and draws ``<out>/<scenario>_seed<seed>_predictors.png``: the scene at
the first cycle whose decision differs between the runs (or ``--at``), each run's plan and predicted modes next
to the true future, and the speed profiles with each cycle's decision.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ffjax.experiment import (
    PREDICTORS,
    Workspace,
    int_at_least,
    parse_overrides,
    predictor_comparison_figure,
    write_json,
)
from ffjax.world import SETUP_NAMES


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="left_turn", choices=SETUP_NAMES)
    parser.add_argument("--seed", type=int_at_least(0), default=78)
    parser.add_argument("--predictors", nargs="+", default=["cv", "qcnet"], choices=PREDICTORS)
    parser.add_argument("--map", default="real", choices=("builtin", "real"))
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--at", type=float, default=None, help="time of the scene panels (s)")
    parser.add_argument("--out", type=Path, default=Path("results/predictor_case"))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    params = parse_overrides(args.overrides)
    workspace, runs, summary = Workspace(), [], {}
    for predictor in args.predictors:
        row, result, episode = workspace.run_row("ffstreams", predictor, args.map, args.scenario, args.seed,
                                                 params=params, keep=True, snapshot=0.2)
        decisions = [r["decision"] for r in result.log]
        switches = [d for i, d in enumerate(decisions) if i == 0 or d != decisions[i - 1]]
        print(f"{predictor:6s} {row['outcome']:9s} t = {row['time']:5.1f} s  decisions: {' > '.join(switches)}")
        summary[predictor] = dict(outcome=row["outcome"], time=row["time"], decisions=switches)
        runs.append((predictor.upper(), episode, result))
    args.out.mkdir(parents=True, exist_ok=True)
    path = predictor_comparison_figure(runs, args.out / f"{args.scenario}_seed{args.seed}_predictors.png", at=args.at)
    print(f"figure: {path}")
    if args.json:
        write_json(args.json, summary)
    return summary


if __name__ == "__main__":
    main()
