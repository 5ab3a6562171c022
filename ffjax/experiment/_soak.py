"""The soak test: many randomized closed-loop episodes through the executor, each checked end to end.

    ffjax soak [--episodes 1000] [--seed-start 1000] [--scenarios ...] [--maps builtin real]
        [--workers 2] [--threads 1] [--executor local|inline|ray] [--out results/soak] [--json PATH]

Episode i runs seed ``seed_start + i`` on set-up × map combination ``i mod (set-ups × maps)`` with the
FFStreams++ planner (default config) and the CV predictor, through the executor like any sweep. Each
episode passes when it raises nothing, every plan's trajectory is finite (``SoakRunner`` wraps the
planner: the Cartesian fields and the Frenet fields a planner provides must be finite in every cycle,
else ``NonFinitePlanError`` names the cycle and fields), and its row has no NaN (the store refuses it:
``RowError``). Nothing is retried (``retries`` 0: a soak counts every failure); rows go to
``<out>/results.sqlite`` (exported to ``<out>/episodes.csv``), failures nowhere, so a rerun runs exactly
the failed and missing episodes again. Prints outcomes per set-up × map, exceptions, non-finite plans,
refused rows and wall time; exits 1 when any episode failed. ``--json`` keys: ``episodes``, ``stored``,
``exceptions``, ``nonfinite_plans``, ``bad_rows``, ``wall_s``, ``n_<scenario>_<map>`` and
``<outcome>_<scenario>_<map>``, ``first_error``.
"""
from __future__ import annotations

import argparse
import itertools
import logging
import time
from collections import Counter
from pathlib import Path

import numpy as np

from ffjax.world import SETUP_NAMES

from ._args import add_executor_arguments, int_at_least
from ._executors import EpisodeRunner, make_executor, make_task
from ._outputs import export_results, open_results, write_json
from ._provenance import provenance
from ._results import OUTCOMES, ResultsStore
from ._rows import Workspace, default_results_dir, default_scenarios_dir
from ._sweep import jax_cache_arg

CARTESIAN = ("t", "x", "y", "yaw", "v", "a", "kappa")
FRENET = ("s", "ds", "dds", "l", "dl", "ddl")          # NaN throughout where a planner does not provide them


class NonFinitePlanError(RuntimeError):
    """A plan whose trajectory holds NaN or inf."""


class FiniteCheckedPlanner:
    """A planner that raises ``NonFinitePlanError`` for a plan with a non-finite trajectory; the rest is the
    wrapped planner's (``timing``, ``warmup``, ``reset``, ``config``, ...)."""

    def __init__(self, planner):
        self.planner = planner

    def plan(self, view, prediction):
        plan = self.planner.plan(view, prediction)
        trajectory = plan.trajectory
        bad = [f for f in CARTESIAN if not np.isfinite(np.asarray(getattr(trajectory, f), dtype=float)).all()]
        for f in FRENET:
            values = np.asarray(getattr(trajectory, f), dtype=float)
            if not (np.isfinite(values).all() or np.isnan(values).all()):
                bad.append(f)
        if bad:
            raise NonFinitePlanError(f"plan at t={view.time:.2f} s ({plan.decision}): trajectory fields {bad} "
                                     "are not finite")
        return plan

    def __getattr__(self, name):
        return getattr(self.planner, name)


class SoakRunner(EpisodeRunner):
    """The soak's task function: the task's episode with every plan checked (``FiniteCheckedPlanner``)."""

    def __call__(self, task) -> dict:
        if self.workspace is None:
            self.workspace = Workspace()
        return self.workspace.run_row(
            task.planner, task.predictor, task.map, task.scenario, task.seed, point=task.point,
            params=dict(task.params), scenarios_dir=None if task.scenarios_dir is None else Path(task.scenarios_dir),
            wrap=FiniteCheckedPlanner)


def soak_tasks(episodes: int, *, seed_start: int = 1000, scenarios=SETUP_NAMES, maps=("builtin", "real"),
               scenarios_dir: Path | None = None) -> list:
    """``episodes`` tasks cycling through set-up × map, seeds ``seed_start``, ``seed_start + 1``, ..."""
    combos = list(itertools.product(scenarios, maps))
    return [make_task("ffstreams", "cv", combos[i % len(combos)][1], combos[i % len(combos)][0], seed_start + i,
                      point="soak", scenarios_dir=scenarios_dir) for i in range(episodes)]


def _parser(prog: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int_at_least(1), default=1000)
    parser.add_argument("--seed-start", type=int_at_least(0), default=1000)
    parser.add_argument("--scenarios", nargs="+", default=list(SETUP_NAMES), choices=SETUP_NAMES)
    parser.add_argument("--maps", nargs="+", default=["builtin", "real"], choices=("builtin", "real"))
    parser.add_argument("--scenarios-dir", type=Path, default=default_scenarios_dir())
    add_executor_arguments(parser, workers=2)
    parser.add_argument("--out", type=Path, default=default_results_dir() / "soak")
    parser.add_argument("--jax-cache", default="", help="persistent JAX compilation cache shared by the workers "
                        "(default: <out>/jax_cache; 'none' = off)")
    parser.add_argument("--json", type=Path, default=None)
    return parser


def run_soak(argv=None, *, prog: str | None = None) -> dict:
    """The ``soak`` command with command-line arguments ``argv``; returns the flat summary (exit 1 on any
    failed episode, after printing and writing it)."""
    parser = _parser(prog)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    if "real" in args.maps and not args.scenarios_dir.is_dir():
        parser.error(f"--maps real needs the shared scenarios, {args.scenarios_dir} does not exist "
                     "(--scenarios-dir, or --maps builtin)")
    store = open_results(args.out)
    tasks = soak_tasks(args.episodes, seed_start=args.seed_start, scenarios=args.scenarios, maps=args.maps,
                       scenarios_dir=args.scenarios_dir)
    executor = make_executor(args.executor, args.workers, retries=0, fn=SoakRunner(), threads=args.threads,
                             jax_cache=jax_cache_arg(args), address=args.address)
    start = time.perf_counter()
    report = executor.run(tasks, store)
    wall = time.perf_counter() - start
    export_results(store, args.out)
    wanted = {t.key for t in tasks}
    rows = [r for r in store.rows if ResultsStore.key(r) in wanted]
    kinds = Counter(error.partition(":")[0] for _, error in report.failed)
    summary = dict(episodes=len(tasks), stored=len(rows), new_rows=report.written, skipped=report.skipped,
                   nonfinite_plans=kinds.pop(NonFinitePlanError.__name__, 0), bad_rows=kinds.pop("RowError", 0),
                   exceptions=sum(kinds.values()), wall_s=round(wall, 1),
                   first_error=report.failed[0][1] if report.failed else "")
    lines = [f"{'set-up':10s} {'map':8s} {'n':>5s} " + " ".join(f"{o:>9s}" for o in OUTCOMES)]
    for scenario, map_kind in itertools.product(args.scenarios, args.maps):
        cell = [r for r in rows if r["scenario"] == scenario and r["map"] == map_kind]
        counts = Counter(r["outcome"] for r in cell)
        lines.append(f"{scenario:10s} {map_kind:8s} {len(cell):5d} " + " ".join(f"{counts[o]:9d}" for o in OUTCOMES))
        summary[f"n_{scenario}_{map_kind}"] = len(cell)
        summary.update({f"{o}_{scenario}_{map_kind}": counts[o] for o in OUTCOMES})
    print(f"\nsoak: {len(tasks)} episodes (seeds {args.seed_start}..{args.seed_start + len(tasks) - 1}), "
          f"{report.written} run now, {report.skipped} already stored, wall {wall:.0f} s\n")
    print("\n".join(lines))
    print(f"\nexceptions {summary['exceptions']}, non-finite plans {summary['nonfinite_plans']}, "
          f"refused rows (NaN or bad) {summary['bad_rows']}")
    print(provenance(rows, by=("scenario", "map")).describe())
    for task, error in report.failed[:10]:
        print(f"  failed: {task.scenario} {task.map} seed {task.seed}: {error}")
    print(f"\nrows: {store.path} (CSV export: {args.out / 'episodes.csv'})")
    if args.json:
        write_json(args.json, summary)
    if report.failed:
        raise SystemExit(f"{prog or 'soak'}: {len(report.failed)} of {len(tasks)} episodes failed; first: "
                         f"{summary['first_error']}")
    return summary
