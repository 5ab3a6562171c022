"""``experiments/benchmark.py``: every CommonRoad scenario of a folder, closed loop, one stored row per planning
problem.

``run_benchmark(argv)`` runs ``ffjax.sim.run_scenario`` on the folder's ``*.xml`` files in name order (the
first ``--limit``), one planner (``--planner``: ffstreams, the motion-primitive baseline, or the reactive
planner peer ``ffjax.baselines.ReactivePeer``, all through the same runner and judge) and predictor
(``--predictor``: cv, ca, qcnet, or gt, each file's recorded future: an oracle that bounds what a better
prediction could fix): every
planning problem of a file (one ``ScenarioTask``, its own row,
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

Where the runs happen (``--executor``, ``--workers``): ``local`` (the default) runs them in ``--workers``
spawned worker processes (one thread each for BLAS, XLA and torch), ``ray`` on Ray actors, ``inline`` in this
process. A worker keeps its planner, predictor and compiled kernels from file to file; one that dies (XLA
aborts when a process passes ``vm.max_map_count``, a segfault in a native library) takes only its file with it:
that file is retried once in a fresh process, then stored as an ``error`` row naming the failure, and the
run goes on. Only this process writes the store.
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
import time
from pathlib import Path

from ._args import check_points, parse_overrides
from ._benchmark import BENCHMARK_KEY, BenchmarkStore, benchmark_row, failures_table, family_table
from ._executors import EXECUTORS, RunReport, make_executor
from ._outputs import write_json
from ._provenance import code_version, config_hash
from ._results import DuplicateRowError
from ._rows import default_results_dir, default_scenarios_dir, resolve_config
from ._workerenv import use_jax_cache

__all__ = ["ScenarioRunner", "ScenarioTask", "run_benchmark", "run_scenario_tasks", "scenario_files"]

BENCH_PREDICTORS = ("cv", "ca", "gt", "qcnet")
BENCH_PLANNERS = ("ffstreams", "baseline", "reactive")


def scenario_files(folder: str | Path, limit: int | None = None) -> list[Path]:
    """The CommonRoad files of ``folder`` (``*.xml``, name order), the first ``limit`` of them."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"--scenarios {folder}: not a folder")
    files = sorted(p for p in folder.glob("*.xml") if p.is_file())
    return files[:limit] if limit is not None else files


def _predictor(name: str):
    from ffjax.predict import (  # noqa: PLC0415
        ConstantAccelerationPredictor,
        ConstantVelocityPredictor,
        GroundTruthPredictor,
        QCNetPredictor,
    )

    if name == "cv":
        return ConstantVelocityPredictor()
    if name == "ca":
        return ConstantAccelerationPredictor()
    if name == "gt":
        return GroundTruthPredictor    # bound to each file's recorded tracks by run_scenario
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


@dataclasses.dataclass(frozen=True)
class ScenarioTask:
    """One benchmark run: planning problem ``problem`` of the file ``path`` (None: the file's one row, for a
    file without a planning problem or one that cannot be read), keyed like its ``BenchmarkStore`` row."""

    path: str
    problem: int | None
    planner: str
    predictor: str
    config_hash: str
    code_version: str
    config_json: str | None = None          # the executors store it with the row (the benchmark does not)

    @property
    def key(self) -> tuple:
        """The row's key (``BENCHMARK_KEY``) as strings; problem id -1 for the file's one row."""
        fields = dict(planner=self.planner, predictor=self.predictor, scenario=Path(self.path).name,
                      problem_id=-1 if self.problem is None else self.problem, config_hash=self.config_hash,
                      code_version=self.code_version)
        return tuple(str(fields[k]) for k in BENCHMARK_KEY)


class ScenarioRunner:
    """The benchmark's task function: ``run_scenario`` of one ``ScenarioTask`` with this process's planner
    (``planner`` with the ``--set`` overrides ``params``, resolved where it runs: a config holds its streams'
    functions, which do not pickle) and predictor, both made on the first task and kept (their compiled kernels
    serve the next files); returns the task's ``benchmark_row``. A pickled runner carries neither (each worker
    process makes its own)."""

    def __init__(self, planner: str, params: dict, predictor: str, *, solution_dir: str | Path, check: bool = True):
        self.planner_name, self.params, self.predictor_name = planner, dict(params), predictor
        self.solution_dir, self.check = Path(solution_dir), check
        self._planner = self._predictor = None

    def __call__(self, task: ScenarioTask) -> dict:
        from ffjax.sim import run_scenario  # noqa: PLC0415

        if self._planner is None:
            name, config = _resolve(self.planner_name, self.params)
            self._planner, self._predictor = _make_planner(name, config), _predictor(self.predictor_name)
        t0 = time.perf_counter()
        episode = run_scenario(task.path, self._planner, self._predictor, problem_id=task.problem,
                               solution_dir=self.solution_dir, check=self.check)
        return benchmark_row(episode, wall_s=time.perf_counter() - t0, planner=task.planner,
                             predictor=task.predictor, config_hash=task.config_hash, code_version=task.code_version)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_planner": None, "_predictor": None}


class _StoreTable:
    """A ``BenchmarkStore`` as an executor's table: the stored rows' task keys, appends from this process."""

    def __init__(self, store: BenchmarkStore, key: dict):
        self.store, self.criteria = store, key

    def done(self) -> set[tuple]:
        return {ScenarioTask(name, None if problem < 0 else problem, **self.criteria).key
                for name, problem in self.store.done(**self.criteria)}

    @staticmethod
    def key(row: dict) -> tuple:
        return tuple(str(row[k]) for k in BENCHMARK_KEY)

    def append(self, row: dict, config_json: str | None = None) -> None:
        if not self.store.append(row):
            raise DuplicateRowError(f"{row['scenario']} problem {row['problem_id']} is stored already")


def run_scenario_tasks(tasks: list[ScenarioTask], store: BenchmarkStore, executor, *, on_row=None) -> RunReport:
    """Run ``tasks`` (of one planner, predictor, config and code version, as one benchmark run makes them) on
    ``executor`` (``make_executor``, its task function a ``ScenarioRunner``), each row into ``store`` as it arrives
    (``on_row(task, row)`` after); a task that still fails after the executor's retries (its worker died, or it
    raised outside ``run_scenario``'s own error handling) is stored as an ``error`` row whose reason names the
    failure, so that the folder's tables count it and a resumed run does not repeat it. Returns the executor's
    ``RunReport``."""
    from ffjax.sim import ScenarioEpisode  # noqa: PLC0415

    if not tasks:
        return RunReport()
    criteria = {k: v for k, v in dataclasses.asdict(tasks[0]).items() if k in BENCHMARK_KEY}
    report = executor.run(tasks, _StoreTable(store, criteria), on_row=on_row)
    for task, error in report.failed:
        episode = ScenarioEpisode(task.path, task.problem, "error",
                                  reason=f"the run failed ({executor.retries} retries): {error}"[:400])
        row = benchmark_row(episode, wall_s=0.0, planner=task.planner, predictor=task.predictor,
                            config_hash=task.config_hash, code_version=task.code_version)
        if store.append(row) and on_row is not None:
            on_row(task, row)
    return report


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
    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="local: worker processes (default; a worker that dies costs only its file), ray: Ray "
                   "actors, inline: this process")
    p.add_argument("--workers", type=int, default=1, help="worker processes or actors (default 1; each runs "
                   "one thread for XLA, BLAS and torch: up to one per core)")
    p.add_argument("--jax-cache", default=None, help="persistent JAX compilation cache folder (shared by the "
                   "workers)")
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
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    tasks = [ScenarioTask(str(path), problem, **key) for path in files
             for problem in _problems_to_run(path, args.problem, done)[1]]
    runner = ScenarioRunner(name, params, args.predictor, solution_dir=out / "solutions" / f"{name}-{args.predictor}",
                            check=not args.no_check)
    executor = make_executor(args.executor, args.workers, retries=1, fn=runner, jax_cache=args.jax_cache)
    runs = 0

    def progress(task: ScenarioTask, row: dict) -> None:
        nonlocal runs
        runs += 1
        solution = "" if row["solution_valid"] is None else \
            f", solution {bool(row['solution_valid'])} {row['solution_check'][:80]}"
        print(f"[{runs}/{len(tasks)}] {row['scenario']} problem {row['problem_id']}: {row['outcome']}"
              + (f" ({row['reason']})" if row["reason"] else "") + f"{solution}, {row['wall_s']:.1f} s",
              file=sys.stderr, flush=True)

    run_scenario_tasks(tasks, store, executor, on_row=progress)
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
