"""Run episode tasks in parallel and stream their rows into one ``ResultsStore``.

    from ffjax.experiment import ResultsStore, make_executor, make_task
    executor = make_executor("local", workers=2)           # or "ray" (pip install ray), or "inline"
    report = executor.run(tasks, ResultsStore(path))      # skips rows already in the store

A task is one episode: (planner, predictor, map, scenario, point, params, seed), keyed like its row with
the ``config_hash`` of its resolved config and the ``code_version`` (any task with a ``key`` whose last
field is the code version and a ``config_json`` runs the same way: the scenario benchmark's ``ScenarioTask``
into its ``BenchmarkStore``). Tasks are independent;
workers are long-lived (each owns one ``Workspace``: its JIT-compiled kernels and loaded set-ups are reused
across episodes, the first episode of a worker compiles for ~20-40 s). Only the parent process writes the
store: a row is appended once, when its task returns, and a task whose key is already stored is never run or
written again. A task that raises (or whose worker dies) is retried up to ``retries`` times; a task that
still fails is reported in ``RunReport.failed`` and written nowhere, so a rerun retries it. A returned row
that the store refuses (``RowError``: a NaN metric, a key that is not the task's) fails its task at once.

Threads: every worker process runs with ``threads`` threads for BLAS, OpenMP, XLA and torch (default 1,
``thread_settings``): the environment is set before the worker process starts (so before it imports
numpy, torch or JAX) and ``torch.set_num_threads`` in its initializer; N workers on N cores then do not
oversubscribe them.

Executors: ``inline`` (this process, no parallelism: tests and debugging), ``local`` (a spawn process
pool, default ``os.cpu_count()`` workers) and ``ray`` (actors on a Ray cluster: ``address=None`` starts a
local instance unless ``ray.init`` was already called; ``"auto"`` joins a running cluster). With
``jax_cache`` the workers share a persistent JAX compilation cache, so only the first compiles.
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import logging
import multiprocessing as mp
import os
from collections import deque
from pathlib import Path
from typing import Any, Callable, Iterable

from ._results import DuplicateRowError, RowError
from ._rows import Workspace, row_provenance
from ._workerenv import _environment, _pin_threads, thread_settings, use_jax_cache

log = logging.getLogger(__name__)
EXECUTORS = ("inline", "local", "ray")


@dataclasses.dataclass(frozen=True)
class Task:
    """One closed-loop episode; ``params`` are planner overrides as sorted (name, value) pairs.

    ``config_hash`` / ``code_version`` None: computed from the resolved config (``row_provenance``; a bad
    override raises ``ValueError`` here, before anything runs); ``config_json`` is kept with the rows."""

    planner: str
    predictor: str
    map: str
    scenario: str
    point: str
    seed: int
    params: tuple = ()
    scenarios_dir: str | None = None          # None: default_scenarios_dir()
    config_hash: str | None = None
    code_version: str | None = None
    config_json: str | None = dataclasses.field(default=None, repr=False, compare=False)

    def __post_init__(self):
        if self.config_hash is None or self.code_version is None:
            hash_, version, text = _provenance_of(self.planner, self.predictor, self.map, self.params)
            object.__setattr__(self, "config_hash", self.config_hash or hash_)
            object.__setattr__(self, "code_version", self.code_version or version)
            if self.config_json is None and self.config_hash == hash_:
                object.__setattr__(self, "config_json", text)

    @property
    def key(self) -> tuple:
        """The row's ``ResultsStore.key``: ``RESULT_KEY_FIELDS`` as strings."""
        return tuple(str(v) for v in (self.planner, self.predictor, self.map, self.scenario, self.point, self.seed,
                                      self.config_hash, self.code_version))


@functools.lru_cache(maxsize=256)
def _cached_provenance(planner: str, predictor: str, map_kind: str, params: tuple) -> tuple[str, str, str]:
    return row_provenance(planner, predictor, map_kind, dict(params))


def _provenance_of(planner: str, predictor: str, map_kind: str, params: tuple) -> tuple[str, str, str]:
    """``row_provenance`` once per distinct configuration (a sweep has many tasks per point)."""
    try:
        return _cached_provenance(planner, predictor, map_kind, params)
    except TypeError:                     # an unhashable override value
        return row_provenance(planner, predictor, map_kind, dict(params))


def make_task(planner: str, predictor: str, map_kind: str, scenario: str, seed: int, *, point: str = "default",
              params: dict | None = None, scenarios_dir: Path | None = None) -> Task:
    """A ``Task`` with ``params`` as a dict (the same arguments as ``run_row``)."""
    return Task(planner, predictor, map_kind, scenario, point, int(seed), tuple(sorted((params or {}).items())),
                None if scenarios_dir is None else str(scenarios_dir))


def run_task(task: Task, workspace: Workspace) -> dict:
    """Run one task in ``workspace`` (a ``Workspace``); returns its results row."""
    return workspace.run_row(task.planner, task.predictor, task.map, task.scenario, task.seed, point=task.point,
                             params=dict(task.params),
                             scenarios_dir=None if task.scenarios_dir is None else Path(task.scenarios_dir))


class EpisodeRunner:
    """The default task function: ``run_task`` in ``workspace`` (None: one created on the first task).

    Each worker process holds one (the pool initializer installs it once, a Ray actor keeps it), so the
    planners' compiled kernels and the set-ups are reused across that worker's episodes; a pickled runner
    carries no workspace (each process builds its own)."""

    def __init__(self, workspace: Workspace | None = None):
        self.workspace = workspace

    def __call__(self, task: Task) -> dict:
        if self.workspace is None:
            self.workspace = Workspace()
        return run_task(task, self.workspace)

    def __getstate__(self) -> dict:
        return {"workspace": None}


@dataclasses.dataclass
class RunReport:
    """What one ``run`` did: rows written, tasks skipped (already stored), retries, tasks that failed."""

    written: int = 0
    skipped: int = 0
    retries: int = 0
    failed: list = dataclasses.field(default_factory=list)     # (task, last error text)


class _Executor:
    """Shared bookkeeping: dedupe against the store, bounded retries, parent-only writes."""

    def __init__(self, workers: int | None = None, *, retries: int = 2, fn: Callable[[Any], dict] | None = None,
                 jax_cache: str | Path | None = None, threads: int = 1):
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        self.workers, self.threads = workers or os.cpu_count() or 1, threads
        self.retries, self.fn = retries, EpisodeRunner() if fn is None else fn
        self.jax_cache = None if jax_cache is None else str(jax_cache)

    def run(self, tasks: Iterable[Task], table, *, on_row: Callable[[Task, dict], None] | None = None
            ) -> RunReport:
        """Run every task whose key is not in ``table`` (a ``ResultsStore``) yet; append each row as it
        arrives, in this process only (a row stored meanwhile by another process counts as skipped)."""
        report, done, queue, seen = RunReport(), table.done(), deque(), set()
        for task in tasks:
            if task.key in done or task.key in seen:
                report.skipped += 1
            else:
                seen.add(task.key)
                queue.append((task, 0))

        def finish(task: Task, attempt: int, row: dict | None, error: str | None) -> None:
            if row is not None:
                try:
                    got = table.key(row)
                    if got[:-1] == task.key[:-1] and got[-1] != task.key[-1]:
                        raise RowError(f"the worker ran code version {got[-1]}, this run's tasks are for "
                                       f"{task.key[-1]}: the code changed during the run (rerun to redo these)")
                    if got != task.key:
                        raise RowError(f"the row's key {got} is not the task's {task.key}")
                    table.append(row, config_json=task.config_json)
                except DuplicateRowError:
                    report.skipped += 1
                except RowError as exc:          # a bad row is deterministic: retrying gives it again
                    log.error("task %s returned a bad row: %s", task.key, exc)
                    report.failed.append((task, f"RowError: {exc}"))
                    return
                else:
                    report.written += 1
                done.add(task.key)
                if on_row is not None:
                    on_row(task, row)
            elif attempt < self.retries:
                log.warning("task %s failed (attempt %d): %s; retrying", task.key, attempt + 1, error)
                report.retries += 1
                queue.append((task, attempt + 1))
            else:
                log.error("task %s failed %d times: %s", task.key, attempt + 1, error)
                report.failed.append((task, error))

        if queue:
            self._drain(queue, finish)
        return report

    def _drain(self, queue: deque, finish) -> None:
        raise NotImplementedError


class InlineExecutor(_Executor):
    """Runs the tasks one by one in this process."""

    def _drain(self, queue: deque, finish) -> None:
        use_jax_cache(self.jax_cache)
        while queue:
            task, attempt = queue.popleft()
            try:
                row = self.fn(task)
            except Exception as exc:  # noqa: BLE001 - any task error is retried and reported, never lost
                finish(task, attempt, None, f"{type(exc).__name__}: {exc}")
            else:
                finish(task, attempt, row, None)


class LocalExecutor(_Executor):
    """A pool of ``workers`` long-lived spawned processes; at most ``workers`` tasks in flight, so a worker
    that dies takes only the in-flight tasks with it (they are retried in a fresh pool). The task function
    is sent to each worker once, by the pool initializer, and lives there as long as the worker."""

    def _drain(self, queue: deque, finish) -> None:
        ctx = mp.get_context("spawn")          # fork after JAX/torch started threads is unsafe
        # the pool spawns its workers inside submit(), in this thread: they inherit this environment
        with _environment(thread_settings(self.threads)):
            self._drain_pool(ctx, queue, finish)

    def _drain_pool(self, ctx, queue: deque, finish) -> None:
        def new_pool():
            return cf.ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_init_worker,
                                          initargs=(self.fn, self.jax_cache, self.threads))

        pool = new_pool()
        running: dict[cf.Future, tuple[Task, int]] = {}

        def restart():
            nonlocal pool
            log.warning("a worker died; restarting the pool")
            for task, attempt in running.values():
                finish(task, attempt, None, "BrokenProcessPool: worker died")
            running.clear()
            pool.shutdown(wait=True, cancel_futures=True)
            pool = new_pool()

        try:
            while queue or running:
                broken = False
                while queue and len(running) < self.workers:
                    task, attempt = queue.popleft()
                    try:
                        running[pool.submit(_run_in_worker, task)] = (task, attempt)
                    except cf.process.BrokenProcessPool:   # the pool broke before wait() saw it
                        queue.appendleft((task, attempt))  # never started: not an attempt
                        broken = True
                        break
                if not broken:
                    ready, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                    for future in ready:
                        task, attempt = running.pop(future)
                        exc = future.exception()
                        broken |= isinstance(exc, cf.process.BrokenProcessPool)
                        finish(task, attempt, None if exc else future.result(),
                               f"{type(exc).__name__}: {exc}" if exc else None)
                if broken:
                    restart()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


class RayExecutor(_Executor):
    """``workers`` Ray actors (default: the cluster's CPUs), each a long-lived process running tasks.

    ``address``: None starts a local Ray instance (unless one is initialized already), ``"auto"`` or
    ``"ray://host:10001"`` joins a cluster. The nodes need ffjax installed (the actors import it)."""

    def __init__(self, workers: int | None = None, *, retries: int = 2, fn: Callable[[Any], dict] | None = None,
                 jax_cache: str | Path | None = None, address: str | None = None, threads: int = 1):
        self.ray = import_ray()
        if not self.ray.is_initialized():
            self.ray.init(address=address, include_dashboard=False, log_to_driver=False)
        cpus = int(self.ray.cluster_resources().get("CPU", 1))
        super().__init__(workers or max(1, cpus), retries=retries, fn=fn, jax_cache=jax_cache, threads=threads)

    def _drain(self, queue: deque, finish) -> None:
        ray = self.ray
        # Any, as ray means for actors: its decorator's overloads match a class as a function of its required
        # constructor arguments (here two) before reaching its ``type -> Any`` overload for actors
        actor_cls: Any = ray.remote(num_cpus=1, max_restarts=-1,
                                    runtime_env={"env_vars": thread_settings(self.threads)})(_Worker)
        idle = [actor_cls.remote(self.fn, self.jax_cache, self.threads) for _ in range(self.workers)]
        running: dict = {}
        try:
            while queue or running:
                while queue and idle:
                    actor = idle.pop()
                    task, attempt = queue.popleft()
                    running[actor.run.remote(task)] = (task, attempt, actor)
                ready, _ = ray.wait(list(running), num_returns=1)
                for ref in ready:
                    task, attempt, actor = running.pop(ref)
                    try:
                        row, error = ray.get(ref), None
                    except Exception as exc:  # noqa: BLE001 - task errors and lost actors are retried
                        row, error = None, f"{type(exc).__name__}: {exc}"
                        ray.kill(actor)                      # retry in a fresh process
                        actor = actor_cls.remote(self.fn, self.jax_cache, self.threads)
                    idle.append(actor)
                    finish(task, attempt, row, error)
        finally:
            for actor in idle + [a for _, _, a in running.values()]:
                ray.kill(actor)


class _Worker:
    """A Ray actor body: keeps its process, its task function (and so its workspace) across tasks."""

    def __init__(self, fn, jax_cache: str | None, threads: int = 1):
        _pin_threads(threads)
        use_jax_cache(jax_cache)
        self.fn = fn

    def run(self, task: Task) -> dict:
        return self.fn(task)


#: The task function of this worker process of a ``LocalExecutor`` pool (set once by ``_init_worker``).
_worker_fn: Callable[[Any], dict] | None = None


def _init_worker(fn: Callable[[Any], dict], jax_cache: str | None, threads: int = 1) -> None:
    global _worker_fn
    _pin_threads(threads)
    use_jax_cache(jax_cache)
    _worker_fn = fn


def _run_in_worker(task: Task) -> dict:
    if _worker_fn is None:
        raise RuntimeError("_run_in_worker: this process has no task function (the pool runs _init_worker first)")
    return _worker_fn(task)


def import_ray():
    """``ray``, or an ``ImportError`` that says how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError("the ray executor needs Ray: pip install 'ray>=2.9' (or the project's [ray] extra)") \
            from exc
    return ray


def make_executor(kind: str, workers: int | None = None, *, retries: int = 2, address: str | None = None,
                  jax_cache: str | Path | None = None, fn: Callable[[Any], dict] | None = None,
                  threads: int = 1) -> _Executor:
    """An executor by name: ``"inline"``, ``"local"`` or ``"ray"`` (see the module docstring); ``jax_cache``:
    a persistent JAX compilation cache folder shared by the workers (``use_jax_cache``); ``fn``: the task
    function (default: an ``EpisodeRunner`` per worker); ``threads``: per worker process (not inline)."""
    if kind == "inline":
        return InlineExecutor(1, retries=retries, fn=fn, jax_cache=jax_cache, threads=threads)
    if kind == "local":
        return LocalExecutor(workers, retries=retries, fn=fn, jax_cache=jax_cache, threads=threads)
    if kind == "ray":
        return RayExecutor(workers, retries=retries, fn=fn, jax_cache=jax_cache, address=address, threads=threads)
    raise ValueError(f"executor must be one of {EXECUTORS}, got {kind!r}")
