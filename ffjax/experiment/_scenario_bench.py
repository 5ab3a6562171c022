"""``experiments/benchmark.py``: every CommonRoad scenario of a folder, closed loop, one stored row per planning
problem.

``run_benchmark(argv)`` runs ``ffjax.sim.run_scenario`` on the folder's ``*.xml`` files in name order (the
first ``--limit``), one planner (``--planner``: ffstreams, the motion-primitive baseline, or the reactive
planner peer ``ffjax.baselines.ReactivePeer``, all through the same runner and judge) and predictor in this
process: every planning problem of a file (its own row,
keyed by the problem id, its solution checked against that problem), or with ``--problem ID`` only that one
(a file without it is an error row naming the ids it has). A file without a planning problem, or one that
cannot be read, is one row with problem id -1. Each row goes to ``OUT/scenario_runs.sqlite`` as it ends
(``BenchmarkStore``); (file, problem) pairs stored for the same configuration hash and code version are
skipped, so an interrupted run resumes where it stopped. ``--set KEY=VALUE`` (repeatable) overrides planner
config fields (``conflict_reservation=false``); the rows are keyed by the resolved config's hash. Solutions go to
``OUT/solutions/<planner>-<predictor>/``. At the end: the per-family table, the failures with their reasons,
the wall time and the load average at the start and the end (a shared machine slows every number), and with
``--json PATH`` all of it written as JSON (keys ``families``, ``failures``, ``rows``, ``runs``, ``wall_s``,
``loadavg_1min``, ``loadavg_1min_end``, ``cpu_count``).
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from pathlib import Path

from ._args import check_points, parse_overrides
from ._benchmark import BenchmarkStore, benchmark_row, failures_table, family_table
from ._outputs import write_json
from ._provenance import code_version, config_hash
from ._rows import default_results_dir, default_scenarios_dir, resolve_config
from ._workerenv import use_jax_cache

__all__ = ["run_benchmark", "scenario_files"]

BENCH_PREDICTORS = ("cv", "ca", "qcnet")
BENCH_PLANNERS = ("ffstreams", "baseline", "reactive")


def scenario_files(folder: str | Path, limit: int | None = None) -> list[Path]:
    """The CommonRoad files of ``folder`` (``*.xml``, name order), the first ``limit`` of them."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"--scenarios {folder}: not a folder")
    files = sorted(p for p in folder.glob("*.xml") if p.is_file())
    return files[:limit] if limit is not None else files


def _predictor(name: str):
    from ffjax.predict import ConstantAccelerationPredictor, ConstantVelocityPredictor, QCNetPredictor  # noqa: PLC0415

    if name == "cv":
        return ConstantVelocityPredictor()
    if name == "ca":
        return ConstantAccelerationPredictor()
    return QCNetPredictor.from_checkpoint()


def _resolve(planner: str, params: dict):
    """(name, resolved config) of a benchmark planner with the ``--set`` overrides ``params``; the reactive
    peer's is ``ffjax.baselines.ReactiveConfig`` (no overrides)."""
    if planner == "reactive":
        from ffjax.baselines import ReactiveConfig, import_reactive_planner  # noqa: PLC0415

        if params:
            raise ValueError(f"--set {sorted(params)}: the reactive peer takes no overrides")
        import_reactive_planner()       # fail before the run with the extra's name
        return planner, ReactiveConfig()
    return resolve_config(planner, params)


def _make_planner(name: str, config):
    """A new planner of the resolved ``config`` (the one the rows' config hash is taken of)."""
    if name == "reactive":
        from ffjax.baselines import ReactivePeer  # noqa: PLC0415

        return ReactivePeer(config)
    if name == "baseline":
        from ffjax.baselines import MotionPrimitivePlanner  # noqa: PLC0415

        return MotionPrimitivePlanner(config)
    from ffjax.planner import FFStreamsPlanner  # noqa: PLC0415  (imports JAX)

    return FFStreamsPlanner(config)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="Closed-loop benchmark on CommonRoad scenario files (issue 19).")
    p.add_argument("--scenarios", type=Path, default=None, help="folder of CommonRoad XML files "
                   "(default: the shared scenarios)")
    p.add_argument("--planner", choices=BENCH_PLANNERS, default="ffstreams",
                   help="ffstreams (ffjax), baseline (motion primitives) or reactive (CommonRoad's reactive "
                   "planner, the peers extra)")
    p.add_argument("--predictor", choices=BENCH_PREDICTORS, default="cv")
    p.add_argument("--limit", type=int, default=None, help="only the first K files (name order)")
    p.add_argument("--only", nargs="*", default=None, help="only these file names")
    p.add_argument("--problem", type=int, default=None, help="only the planning problem with this id "
                   "(default: every planning problem of each file)")
    p.add_argument("--out", type=Path, default=None, help="results folder (default: the results dir)")
    p.add_argument("--no-check", action="store_true", help="skip the solution checker")
    p.add_argument("--jax-cache", default=None, help="persistent JAX compilation cache folder")
    p.add_argument("--json", type=Path, default=None, help="write the tables, rows, wall time and load "
                   "average as JSON to this file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="planner config override (repeatable; VALUE is read as JSON, else as a string): rows "
                   "are keyed by the resolved config's hash, so they never mix with the defaults'")
    return p


def _problems_to_run(path: Path, problem: int | None, done: set[tuple[str, int]]):
    """(the loaded scenario or the path when it cannot be read or has no problem, the problem ids to run
    (None: the file's one row)) for one file, leaving out what ``done`` holds."""
    from ffjax.world import ScenarioError, load_scenario  # noqa: PLC0415

    if problem is not None:
        return path, ([problem] if (path.name, problem) not in done else [])
    if (path.name, -1) in done:
        return path, []
    try:
        loaded = load_scenario(path)
    except ScenarioError:
        return path, [None]          # run_scenario turns it into the error row
    ids = sorted(int(i) for i in loaded.planning_problems.planning_problem_dict)
    if not ids:
        return loaded, [None]        # the skipped row
    return loaded, [i for i in ids if (path.name, i) not in done]


def run_benchmark(argv: list[str] | None = None) -> int:
    """The CLI (see the module docstring); returns the exit status (0, also when runs failed)."""
    parser = _parser()
    args = parser.parse_args(argv)
    params = parse_overrides(args.overrides)
    if params and args.planner != "reactive":
        check_points(parser, args.planner, [("--set", params)], "--set")
    wall0, load = time.perf_counter(), {"loadavg_1min": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    use_jax_cache(args.jax_cache)
    logging.getLogger("ffjax").setLevel(logging.WARNING)
    folder = args.scenarios or default_scenarios_dir()
    files = scenario_files(folder, args.limit)
    if args.only:
        files = [f for f in files if f.name in set(args.only)]
    out = args.out or (default_results_dir() / "benchmark")
    store = BenchmarkStore(out / "scenario_runs.sqlite")
    try:
        name, config = _resolve(args.planner, params)
    except ValueError as err:
        parser.error(str(err))
    key = dict(planner=name, predictor=args.predictor,
               config_hash=config_hash(config, predictor=args.predictor, map_kind="scenarios"),
               code_version=code_version())
    done = store.done(**key)
    print(f"{len(files)} files, {len({n for n, _ in done} & {f.name for f in files})} with stored rows "
          f"-> {store.path}; load average {load['loadavg_1min']:.1f} on {load['cpu_count']} cores",
          file=sys.stderr)
    planner = predictor = None
    runs = 0
    for k, path in enumerate(files, 1):
        scenario, problems = _problems_to_run(path, args.problem, done)
        for problem in problems:
            if planner is None:
                planner, predictor = _make_planner(name, config), _predictor(args.predictor)
            from ffjax.sim import run_scenario  # noqa: PLC0415

            t0 = time.perf_counter()
            episode = run_scenario(scenario, planner, predictor, problem_id=problem,
                                   solution_dir=out / "solutions" / f"{name}-{args.predictor}",
                                   check=not args.no_check)
            wall = time.perf_counter() - t0
            store.append(benchmark_row(episode, wall_s=wall, **key))
            runs += 1
            print(f"[{k}/{len(files)}] {path.name} problem {episode.problem_id}: {episode.outcome}"
                  + (f" ({episode.reason})" if episode.reason else "")
                  + f", solution {episode.solution_valid} {episode.solution_check[:80]}, {wall:.1f} s",
                  file=sys.stderr, flush=True)
    names = {f.name for f in files}
    rows = [r for r in store.rows(**key) if r["scenario"] in names
            and (args.problem is None or r["problem_id"] in (args.problem, -1))]
    load["loadavg_1min_end"] = os.getloadavg()[0]
    wall_s = time.perf_counter() - wall0
    families, failures = family_table(rows), failures_table(rows)
    print(families)
    print()
    print(failures)
    print(f"\n{runs} runs in {wall_s:.1f} s wall; load average {load['loadavg_1min']:.1f} -> "
          f"{load['loadavg_1min_end']:.1f} on {load['cpu_count']} cores")
    if args.json:
        write_json(args.json, {"families": families, "failures": failures, "rows": rows, "runs": runs,
                               "wall_s": wall_s, **load})
    store.close()
    return 0
