"""The paper's experiments: N randomized episodes per scenario type, success rates and OPM comfort.

    ffjax paper-tables [--n 100] [--first-seed 0] [--scenarios left_turn straight overtake [overtake_wait]]
        [--map auto|builtin|real] [--planner ffstreams|baseline] [--predictor cv|ca|gt|qcnet]
        [--out results/paper] [--figures] [--json PATH]
        [--set KEY=VALUE ...] [--point NAME]

``--set`` overrides planner config fields for every episode (``search.heuristic=route`` for the
baseline's nested search config, ``sampling.w_jerk=0.2`` for FFStreams++'s); such rows are stored
under ``--point`` (required with ``--set``). An unknown key is an error listing the valid keys, a bad value
the config's own error (exit 2), before any episode runs.

``--scenarios`` (or ``--setups``) defaults to the paper's three set-ups; ``overtake_wait`` (the overtake with a
faster neighbour close behind, see ``ffjax.world.WAIT_NEIGHBOUR``) is chosen by name.

One row per episode goes into the results store ``<out>/results.sqlite`` as it finishes (seeds
F..F+N-1 with F = ``--first-seed``, default 0; seeds 0..99 are the evaluation seeds),
keyed with the hash of the resolved config (so one ``--point`` under two ``--set`` configurations gives
two sets of rows) and the code version; a rerun resumes where an interrupted one stopped, and
``<out>/episodes.csv`` is exported from the store. The tables are computed from the stored rows of exactly
these arguments, config and code version, and end with n per scenario and the code versions and configs
they span. (``python experiments/paper_tables.py`` is the same command.)
"""
from __future__ import annotations

import argparse
import logging
from collections import Counter
from pathlib import Path

from tqdm import tqdm

from ffjax.sim import OPM_CLASSES, ComfortMaxima, opm_class
from ffjax.world import ALL_SETUP_NAMES, SETUP_NAMES, WAITING_SETUP_NAMES

from ._args import check_points, int_at_least, parse_overrides
from ._driving import driving_metrics, fmt
from ._outputs import export_results, open_results, write_json
from ._provenance import provenance
from ._results import RowError
from ._rows import (
    PLANNERS,
    PREDICTORS,
    Workspace,
    default_results_dir,
    default_scenarios_dir,
    resolve_map,
    row_provenance,
)

PAPER = {"ffstreams": {"straight": 0.89, "left_turn": 0.84, "overtake": 0.92, "waited": 0.47},
         "baseline": {"straight": 0.75, "left_turn": 0.53, "overtake": 0.34, "waited": 0.16}}


def paper_summary(rows: list[dict], planner: str) -> tuple[str, dict]:
    """The paper's two tables (and the driving table) as text for every set-up of ``ALL_SETUP_NAMES`` with
    rows, and flat summary keys."""
    lines, summary = [], {}
    present = [s for s in ALL_SETUP_NAMES if any(r["scenario"] == s for r in rows)]
    w = max([10] + [len(s) for s in present])          # the scenario column fits every name
    lines.append(f"{'scenario':{w}s} {'n':>4s} {'success':>8s} {'paper':>6s} {'collision':>9s} {'offroad':>7s} "
                 f"{'timeout':>7s} {'waited':>7s}")
    for scenario in present:
        sel = [r for r in rows if r["scenario"] == scenario]
        n = len(sel)
        outcome = Counter(r["outcome"] for r in sel)
        rate = outcome["success"] / n
        waited = [r for r in sel if r["waited_for_obstacle2"] in ("1", 1) and r["success"] in ("1", 1)]
        waited_share = len(waited) / n if scenario in WAITING_SETUP_NAMES else None
        paper = PAPER.get(planner, {}).get(scenario)
        lines.append(f"{scenario:{w}s} {n:4d} {rate:8.2%} {'' if paper is None else f'{paper:.0%}':>6} "
                     f"{outcome['collision'] / n:9.2%} {outcome['offroad'] / n:7.2%} {outcome['timeout'] / n:7.2%} "
                     f"{'' if waited_share is None else f'{waited_share:.0%}':>7s}")
        summary[f"success_rate_{scenario}"] = rate
        summary[f"collision_rate_{scenario}"] = outcome["collision"] / n
        if waited_share is not None:
            summary["overtake_after_waiting_share" if scenario == "overtake"
                    else f"{scenario}_after_waiting_share"] = waited_share
    lines.append("")
    lines.append("OPM comfort class (share of episodes)")
    lines.append(f"{'scenario':{w}s} " + " ".join(f"{c[:12]:>12s}" for c in OPM_CLASSES))
    for scenario in present:
        sel = [r for r in rows if r["scenario"] == scenario]
        counts = Counter(r["opm_class"] for r in sel)
        lines.append(f"{scenario:{w}s} " + " ".join(f"{counts[c] / len(sel):12.0%}" for c in OPM_CLASSES))
        for c in OPM_CLASSES:
            summary[f"opm_{c}_{scenario}"] = counts[c] / len(sel)
    lines.append("")
    lines.append("OPM class from the accelerations alone (both jerk maxima set to 0; not the paper's metric, it")
    lines.append("shows how much of the class above is the finite-difference jerk of the 0.2 s driven states)")
    lines.append(f"{'scenario':{w}s} " + " ".join(f"{c[:12]:>12s}" for c in OPM_CLASSES))
    for scenario in present:
        sel = [r for r in rows if r["scenario"] == scenario and r.get("max_acc") not in (None, "")]
        if sel:
            counts = Counter(opm_class(ComfortMaxima(float(r["max_acc"]), float(r["max_dec"]),
                                                     float(r["max_lat_acc"]), 0.0, 0.0)) for r in sel)
            lines.append(f"{scenario:{w}s} " + " ".join(f"{counts[c] / len(sel):12.0%}" for c in OPM_CLASSES))
            for c in OPM_CLASSES:
                summary[f"opm_no_jerk_{c}_{scenario}"] = counts[c] / len(sel)
    lines.append("")
    lines.extend(_driving_table(rows, present, w, summary))
    return "\n".join(lines), summary


def _driving_table(rows: list[dict], scenarios: list[str], w: int, summary: dict) -> list[str]:
    """How the episodes were driven: share with a fallback or emergency braking, median decision switches,
    median maxima of deceleration and jerks, the worst cycle latency (after warm-up) and the median of the
    episodes' 95th-percentile latency (``driving_metrics``). Rows without these columns (older runs) are left
    out of each summary; a summary no row carries shows "—"."""
    lines = ["Driving (medians over episodes; hard braking = a fallback or emergency cycle; latency: worst cycle,",
             "median of the episodes' p95)",
             f"{'scenario':{w}s} {'n':>4s} {'hard brake':>10s} {'switches':>8s} {'max dec':>8s} {'lon jerk':>8s} "
             f"{'lat jerk':>8s} {'latency max ms':>14s} {'p95 ms':>7s}"]
    for scenario in scenarios:
        m = driving_metrics([r for r in rows if r["scenario"] == scenario])
        lines.append(f"{scenario:{w}s} {m.n:4d} {fmt(m.hard_braking_share, '.0%'):>10s} "
                     f"{fmt(m.median_switches, '.1f'):>8s} {fmt(m.median_max_dec, '.2f'):>8s} "
                     f"{fmt(m.median_max_lon_jerk, '.2f'):>8s} {fmt(m.median_max_lat_jerk, '.2f'):>8s} "
                     f"{fmt(m.latency_max_ms, '.0f'):>14s} {fmt(m.median_latency_p95_ms, '.0f'):>7s}")
        for key, value in (("hard_braking_share", m.hard_braking_share),
                           ("median_decision_switches", m.median_switches), ("latency_max_ms", m.latency_max_ms),
                           ("median_latency_p95_ms", m.median_latency_p95_ms)):
            if value is not None:
                summary[f"{key}_{scenario}"] = value
    return lines


def run_paper_tables(argv=None, *, prog: str | None = None) -> dict:
    """The ``paper-tables`` command with command-line arguments ``argv``; returns the flat summary."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int_at_least(1), default=100, help="episodes per scenario (seeds F..F+n-1)")
    parser.add_argument("--first-seed", type=int_at_least(0), default=0, metavar="F",
                        help="first seed (default 0; seeds 0..99 are the evaluation seeds)")
    parser.add_argument("--scenarios", "--setups", nargs="+", default=list(SETUP_NAMES), choices=ALL_SETUP_NAMES,
                        help=f"set-ups (default: the paper's {' '.join(SETUP_NAMES)})")
    parser.add_argument("--map", default="auto", choices=("auto", "builtin", "real"))
    parser.add_argument("--planner", default="ffstreams", choices=PLANNERS)
    parser.add_argument("--predictor", default="cv", choices=PREDICTORS)
    parser.add_argument("--scenarios-dir", type=Path, default=default_scenarios_dir())
    parser.add_argument("--out", type=Path, default=default_results_dir() / "paper")
    parser.add_argument("--figures", action="store_true", help="figures and a GIF of seed 0 of each scenario")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="planner config override (repeatable); VALUE is read as JSON, else as a string")
    parser.add_argument("--point", default="default", help="label of the rows (required with --set)")
    args = parser.parse_args(argv)
    params = parse_overrides(args.overrides)
    if params and args.point == "default":
        parser.error("--set needs --point NAME: rows with overrides must not be stored as the defaults")
    check_points(parser, args.planner, [(args.point, params)], "--set")
    logging.basicConfig(level=logging.WARNING)
    map_kind = resolve_map(args.map, args.scenarios_dir)
    if args.map == "auto" and map_kind == "builtin":
        print(f"note: {args.scenarios_dir} not found; running on the built-in maps")
    table = open_results(args.out)
    workspace = Workspace()
    done = table.done()
    hash_, version, config_json = row_provenance(args.planner, args.predictor, map_kind, params)
    seeds = range(args.first_seed, args.first_seed + args.n)
    todo = [(s, seed) for s in args.scenarios for seed in seeds
            if (args.planner, args.predictor, map_kind, s, args.point, str(seed), hash_, version) not in done]
    bad = []
    try:
        with tqdm(total=len(todo), desc=f"{args.planner}/{args.predictor}/{map_kind}", unit="ep") as bar:
            for scenario, seed in todo:
                row = workspace.run_row(args.planner, args.predictor, map_kind, scenario, seed, point=args.point,
                                        params=params, scenarios_dir=args.scenarios_dir)
                try:
                    table.append(row, config_json=config_json)
                except RowError as exc:          # e.g. a NaN metric: reported, never scored
                    bad.append(f"{scenario} seed {seed}: {exc}")
                bar.set_postfix_str(f"{scenario} seed {seed}: {row['outcome']}")
                bar.update()
    finally:
        export_results(table, args.out)
    rows = table.select(planner=args.planner, predictor=args.predictor, map=map_kind, scenario=args.scenarios,
                        seed=seeds, point=args.point, config_hash=hash_, code_version=version)
    text, summary = paper_summary(rows, args.planner)
    label = "" if args.point == "default" else f" ({args.point}: {params})"
    print(f"\n{args.planner}{label} with {args.predictor} prediction on the {map_kind} maps, "
          f"{args.n} episodes per scenario (seeds {seeds.start}..{seeds.stop - 1})\n")
    print(text)
    print("\n" + provenance(rows).describe(expected=args.n))
    print(f"\nrows: {table.path} (CSV export: {args.out / 'episodes.csv'})")
    if args.figures:
        from ._figures import episode_gif, profile_figure, scene_figure
        for scenario in args.scenarios:
            _, result, episode = workspace.run_row(args.planner, args.predictor, map_kind, scenario, 0,
                                                   params=params, scenarios_dir=args.scenarios_dir, keep=True,
                                                   snapshot=2.0)
            stem = args.out / f"{args.planner}_{args.predictor}_{map_kind}_{scenario}_seed0"
            for path in (scene_figure(episode, result, Path(f"{stem}_scene.png")),
                         profile_figure(episode, result, Path(f"{stem}_profiles.png")),
                         episode_gif(episode, result, Path(f"{stem}.gif"))):
                print(f"figure: {path}")
    if args.json:
        write_json(args.json, summary)
    if bad:
        raise SystemExit(f"{prog or 'paper-tables'}: {len(bad)} episode(s) gave rows the store refuses (not "
                         f"scored): " + "; ".join(bad[:5]))
    return summary
