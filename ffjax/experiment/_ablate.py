"""Ablations of FFStreams++ on the same seeded episodes: predictor, search, levels, stream set.

    ffjax ablate [--scenarios straight left_turn overtake] [--n 20] [--variants ...]
        [--predictor cv] [--map auto|builtin|real] [--executor local|ray|inline] [--workers N]
        [--out results/ablate] [--json PATH]

Every variant changes one thing against the full planner (3 levels, all streams), which is the row
``pred_<--predictor>`` (``pred_cv`` by default); a variant without a predictor uses ``--predictor``:

| variant            | predictor | planner overrides                                                    |
|--------------------|-----------|----------------------------------------------------------------------|
| pred_gt            | gt        | -                                                                     |
| pred_cv            | cv        | -                                                                     |
| pred_qcnet_top1    | qcnet     | collision.num_modes=1                                                 |
| pred_qcnet_top2    | qcnet     | collision.num_modes=2 (the paper's setting)                           |
| pred_qcnet_all     | qcnet     | collision.num_modes=64 (every mode the model returns)                 |
| search_cheapest    | -         | levels = (level 1 with top_k=1,)                                      |
| levels_1           | -         | max_level=1                                                           |
| no_overtake        | -         | streams_off=overtake                                                  |
| no_yield           | -         | streams_off=yield                                                     |

``search_cheapest`` is "pick the single cheapest candidate", done by configuration (the planner has no
switch for it): one level, no chaining, and only the cheapest collision-free candidate of each stream
certified, so the FF search can only return one single-maneuver plan made of one stream's cheapest
candidate, the cheapest one that reaches the goal. The emergency braking level is kept in every variant.
``streams_off`` lets those streams sample but never certifies them (``PlannerConfig.streams``). The QCNet
variants need a trained checkpoint (``experiments/train_qcnet.py``); without one they are skipped with a note.

Rows go to the results store ``<out>/results.sqlite`` (point = variant name; resumable; keyed with the
config hash and code version) and are exported to ``<out>/episodes.csv``; a run with failed tasks exits 1
(see ``ffjax.experiment._args``). ``--json`` keys:
``<stat>_<variant>_<scenario>`` with stat in success_rate, success_ci_lo, success_ci_hi, collision_rate,
latency_mean_ms, latency_p95_ms, jerk_integral_mean, opm_<class>, n; plus ``rows_written``, ``failed_tasks``.
(``python experiments/ablate.py`` is the same command.)
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path

from ffjax.planner import DEFAULT_LEVELS
from ffjax.predict import QCNetPredictor
from ffjax.world import SETUP_NAMES

from ._args import add_executor_arguments, fail_on_tasks, int_at_least
from ._executors import make_executor, make_task
from ._outputs import export_results, open_results, write_json
from ._provenance import provenance
from ._results import ResultsStore
from ._rows import PREDICTORS, default_results_dir, default_scenarios_dir, resolve_map
from ._sweep import jax_cache_arg, point_summary, summary_table

log = logging.getLogger("ablate")
#: variant -> (predictor or None for --predictor, planner overrides)
ABLATION_VARIANTS: dict[str, tuple[str | None, dict]] = {
    "pred_gt": ("gt", {}),
    "pred_cv": ("cv", {}),
    "pred_qcnet_top1": ("qcnet", {"collision.num_modes": 1}),
    "pred_qcnet_top2": ("qcnet", {"collision.num_modes": 2}),
    "pred_qcnet_all": ("qcnet", {"collision.num_modes": 64}),
    "search_cheapest": (None, {"levels": (dataclasses.replace(DEFAULT_LEVELS[0], top_k=1, chain_starts=0),)}),
    "levels_1": (None, {"max_level": 1}),
    "no_overtake": (None, {"streams_off": "overtake"}),
    "no_yield": (None, {"streams_off": "yield"}),
}


def qcnet_available() -> str | None:
    """None when the shipped QCNet checkpoint loads, else why not."""
    try:
        QCNetPredictor.from_checkpoint()
    except (FileNotFoundError, ValueError) as exc:
        return str(exc)
    return None


def variant_tasks(variants, scenarios, n: int, *, predictor: str, map_kind: str, scenarios_dir: Path) -> list:
    """One task per (variant, scenario, seed 0..n-1)."""
    tasks = []
    for name in variants:
        pred, params = ABLATION_VARIANTS[name]
        tasks += [make_task("ffstreams", pred or predictor, map_kind, scenario, seed, point=name, params=params,
                            scenarios_dir=scenarios_dir) for scenario in scenarios for seed in range(n)]
    return tasks


def _parser(prog: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenarios", nargs="+", default=list(SETUP_NAMES), choices=SETUP_NAMES)
    parser.add_argument("--n", type=int_at_least(1), default=20,
                        help="episodes per variant and scenario (seeds 0..n-1)")
    parser.add_argument("--variants", nargs="+", default=list(ABLATION_VARIANTS), choices=list(ABLATION_VARIANTS))
    parser.add_argument("--predictor", default="cv", choices=PREDICTORS, help="predictor of the non-pred_ variants")
    parser.add_argument("--map", default="auto", choices=("auto", "builtin", "real"))
    parser.add_argument("--scenarios-dir", type=Path, default=default_scenarios_dir())
    add_executor_arguments(parser)
    parser.add_argument("--out", type=Path, default=default_results_dir() / "ablate")
    parser.add_argument("--jax-cache", default="", help="persistent JAX compilation cache shared by the workers "
                        "(default: <out>/jax_cache; 'none' = off)")
    parser.add_argument("--json", type=Path, default=None)
    return parser


def run_ablations(argv=None, *, prog: str | None = None) -> dict:
    """The ``ablate`` command with command-line arguments ``argv``; returns the flat summary."""
    args = _parser(prog).parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    variants = list(args.variants)
    needs_qcnet = [v for v in variants if (ABLATION_VARIANTS[v][0] or args.predictor) == "qcnet"]
    if needs_qcnet and (why := qcnet_available()):
        print(f"note: skipping {', '.join(needs_qcnet)}: {why}")
        variants = [v for v in variants if v not in needs_qcnet]
    map_kind = resolve_map(args.map, args.scenarios_dir)
    table = open_results(args.out)
    tasks = variant_tasks(variants, args.scenarios, args.n, predictor=args.predictor, map_kind=map_kind,
                          scenarios_dir=args.scenarios_dir)
    executor = make_executor(args.executor, args.workers, jax_cache=jax_cache_arg(args), address=args.address,
                             threads=args.threads)
    report = executor.run(tasks, table)
    export_results(table, args.out)
    if tasks and len(report.failed) == len(tasks):
        fail_on_tasks(report, len(tasks), prog or "ablate")
    wanted = {t.key for t in tasks}
    rows = [r for r in table.rows if ResultsStore.key(r) in wanted]
    flat = {"rows_written": report.written, "failed_tasks": len(report.failed)}
    print(f"\nablations on the {map_kind} maps, {args.n} episodes per variant and scenario "
          f"(non-pred_ variants predict with {args.predictor})")
    for scenario in args.scenarios:
        summaries = [point_summary([r for r in rows if r["point"] == v and r["scenario"] == scenario])
                     for v in variants]
        print(f"\n{scenario}\n" + summary_table(variants, summaries, label="variant"))
        for v, s in zip(variants, summaries):
            flat.update({f"{k}_{v}_{scenario}": val for k, val in s.items()})
    print("\n" + provenance(rows, by=("point", "scenario")).describe(expected=args.n))
    print(f"\nrows: {table.path} (CSV export: {args.out / 'episodes.csv'})")
    if args.json:
        write_json(args.json, flat)
    fail_on_tasks(report, len(tasks), prog or "ablate")
    return flat
