"""Executors: rows stream into one store, failed tasks are retried (bounded), nothing is lost or duplicated.

These use a cheap stand-in for the episode function (no JAX), so they exercise the executors' bookkeeping:
a task that raises once, a worker process that dies once, a task that always fails.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

import ffjax.experiment as experiment  # (spawned workers import this module for fake_episode)

KEY_FIELDS = experiment.RESULT_KEY_FIELDS
HASH, VERSION = "0123456789abcdef", "0123456789ab"          # fake tasks have no real config to hash


def fake_episode(task: experiment.Task) -> dict:
    """A row without running anything; ``params`` say how to misbehave (attempts are counted in files)."""
    params = dict(task.params)
    marks = Path(params["marks"])
    attempt = len(list(marks.glob(f"{task.seed}_*")))
    (marks / f"{task.seed}_{attempt}").touch()
    if params.get("mode") == "raise_once" and attempt == 0:
        raise RuntimeError("transient failure")
    if params.get("mode") == "crash_once" and attempt == 0:
        os._exit(3)                                   # the worker process dies
    if params.get("mode") == "always":
        raise RuntimeError("permanent failure")
    if params.get("mode") == "nan":
        return fake_row(task, max_acc=float("nan"))
    if params.get("mode") == "threads":
        import torch
        names = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "XLA_FLAGS")
        seen = {n: os.environ.get(n) for n in names} | {"torch": torch.get_num_threads()}
        (marks / f"threads_{task.seed}.txt").write_text(repr(seen))
    return fake_row(task)


def fake_row(task: experiment.Task, **fields) -> dict:
    """A valid results row for ``task`` (made-up metrics)."""
    return dict(planner=task.planner, predictor=task.predictor, map=task.map, scenario=task.scenario,
                point=task.point, seed=task.seed, config_hash=task.config_hash, code_version=task.code_version,
                outcome="success", success=1, time=10.0, opm_class="normal", max_acc=1.0, max_dec=1.0,
                max_lat_acc=1.0, max_lon_jerk=1.0, max_lat_jerk=1.0, jerk_integral=1.0, cycles=50,
                latency_mean_ms=1.0, latency_p95_ms=1.0, fallback_cycles=0, max_level=1, overtook="",
                waited_for_obstacle2="", collided_with="", ego_speed=10.0) | fields


def _tasks(marks: Path, modes: dict[int, str], seeds=range(6)) -> list:
    return [experiment.Task("ffstreams", "cv", "builtin", "straight", "p", seed,
                            (("marks", str(marks)), ("mode", modes.get(seed, "ok"))),
                            config_hash=HASH, code_version=VERSION) for seed in seeds]


@pytest.mark.parametrize("kind", ["inline", "local"])
def test_retries_lose_and_duplicate_nothing(kind, tmp_path):
    from ffjax.experiment import ResultsStore
    marks = tmp_path / "marks"
    marks.mkdir()
    modes = {1: "raise_once", 4: "always"}
    if kind == "local":
        modes[2] = "crash_once"
    table = ResultsStore(tmp_path / "rows.sqlite")
    tasks = _tasks(marks, modes)
    report = experiment.make_executor(kind, 2, retries=2, fn=fake_episode).run(tasks + tasks[:2], table)
    assert report.written == 5 and report.skipped == 2
    assert [t.seed for t, _ in report.failed] == [4]
    # 1 try + 2 retries, then given up. With worker processes, seed 2's crash takes the in-flight tasks with it
    # and each of them spends an attempt: seed 4 may have been one of them before its function ran (no mark).
    tries = len(list(marks.glob("4_*")))
    assert (tries == 3) if kind == "inline" else (2 <= tries <= 3)
    keys = [ResultsStore.key(r) for r in ResultsStore(tmp_path / "rows.sqlite").rows]
    assert sorted(int(k[KEY_FIELDS.index("seed")]) for k in keys) == [0, 1, 2, 3, 5]
    again = experiment.make_executor(kind, 2, retries=0, fn=fake_episode).run(tasks, table)
    assert again.written == 0 and again.skipped == 5 and len(again.failed) == 1   # only seed 4 is rerun
    assert len(ResultsStore(tmp_path / "rows.sqlite").rows) == 5


def test_a_row_with_nan_fails_its_task_at_once_and_is_not_stored(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    table = experiment.ResultsStore(tmp_path / "rows.sqlite")
    report = experiment.make_executor("inline", retries=2, fn=fake_episode).run(_tasks(marks, {3: "nan"}), table)
    assert report.written == 5 and [t.seed for t, _ in report.failed] == [3]
    assert "RowError" in report.failed[0][1] and "max_acc" in report.failed[0][1]
    assert len(list(marks.glob("3_*"))) == 1                 # deterministic: not retried
    assert sorted(r["seed"] for r in table.rows) == [0, 1, 2, 4, 5]


def test_a_row_stored_meanwhile_by_another_process_is_skipped_not_duplicated(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    table = experiment.ResultsStore(tmp_path / "rows.sqlite")
    tasks = _tasks(marks, {})
    other = experiment.ResultsStore(tmp_path / "rows.sqlite")          # a second writer, same file
    other.append(fake_row(tasks[2]))
    report = experiment.make_executor("inline", fn=fake_episode).run(tasks, table)   # table.done() predates it
    assert report.written == 5 and report.skipped == 1 and not report.failed
    assert len(experiment.ResultsStore(tmp_path / "rows.sqlite").rows) == 6


def test_the_task_key_carries_the_config_hash_and_the_code_version():
    a = experiment.make_task("ffstreams", "cv", "builtin", "straight", 0, point="p", params={"sampling.w_jerk": 0.2})
    b = experiment.make_task("ffstreams", "cv", "builtin", "straight", 0, point="p", params={"sampling.w_jerk": 0.3})
    assert a.key[:6] == b.key[:6] and a.key[6] != b.key[6]           # one --point, two configs: two keys
    assert a.key[7] == experiment.code_version()
    assert a.key == experiment.make_task("ffstreams", "cv", "builtin", "straight", 0, point="p",
                                         params={"sampling.w_jerk": 0.2}).key
    with pytest.raises(ValueError, match="valid keys"):
        experiment.make_task("ffstreams", "cv", "builtin", "straight", 0, params={"nosuch": 1})


def test_every_worker_runs_with_the_thread_settings(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    table = experiment.ResultsStore(tmp_path / "rows.sqlite")
    tasks = _tasks(marks, {0: "threads", 1: "threads"}, seeds=range(2))
    before = dict(os.environ)
    report = experiment.make_executor("local", 2, fn=fake_episode, threads=1).run(tasks, table)
    assert report.written == 2 and not report.failed
    for seed in (0, 1):
        seen = eval((marks / f"threads_{seed}.txt").read_text())
        assert seen["OMP_NUM_THREADS"] == seen["MKL_NUM_THREADS"] == seen["OPENBLAS_NUM_THREADS"] == "1"
        assert "--xla_cpu_multi_thread_eigen=false" in seen["XLA_FLAGS"].split()
        assert "intra_op_parallelism_threads=1" in seen["XLA_FLAGS"].split()
        assert seen["torch"] == 1
    assert dict(os.environ) == before                           # the parent's environment is restored
    settings = experiment.thread_settings(3)
    assert settings["OMP_NUM_THREADS"] == "3" and "intra_op_parallelism_threads=3" in settings["XLA_FLAGS"]


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="executor"):
        experiment.make_executor("threads")
    with pytest.raises(ValueError, match="workers"):
        experiment.make_executor("local", 0)
    with pytest.raises(ValueError, match="retries"):
        experiment.make_executor("local", 1, retries=-1)
    with pytest.raises(ValueError, match="threads"):
        experiment.make_executor("local", 1, threads=0)


def test_a_row_of_other_code_is_refused_and_named(tmp_path):
    """A worker that imported edited code returns rows of another code version: refused, never stored."""
    marks = tmp_path / "marks"
    marks.mkdir()
    table = experiment.ResultsStore(tmp_path / "rows.sqlite")
    report = experiment.make_executor("inline", fn=lambda task: fake_row(task, code_version="fedcba987654")).run(
        _tasks(marks, {}, seeds=range(2)), table)
    assert report.written == 0 and len(report.failed) == 2
    assert "code changed during the run" in report.failed[0][1] and table.rows == []
