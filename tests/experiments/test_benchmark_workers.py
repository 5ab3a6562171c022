"""experiments/benchmark.py's runs in worker processes: a file whose run kills its worker (XLA aborts past
``vm.max_map_count``, a native segfault) becomes an ``error`` row naming the failure, retried once in a fresh
process, and the other files' rows are stored as usual; a resumed run repeats nothing.

A stand-in task function (no planner, no JAX) returns each file's row; spawned workers import this module
for it."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from ffjax.experiment import BenchmarkStore, ScenarioTask, benchmark_row, make_executor, run_scenario_tasks

KEY = dict(planner="ffstreams", predictor="cv", config_hash="0123456789abcdef", code_version="0123456789ab")


class FakeRunner:
    """``ScenarioRunner``'s contract: a task in, its row out; ``dies.xml`` kills the worker process, and
    every attempt leaves a mark file (so the test counts them)."""

    def __init__(self, marks: Path):
        self.marks = marks

    def __call__(self, task: ScenarioTask) -> dict:
        from ffjax.sim import ScenarioEpisode

        name = Path(task.path).name
        attempt = len(list(self.marks.glob(f"{name}.*")))
        (self.marks / f"{name}.{attempt}").touch()
        if name == "dies.xml":
            os._exit(134)                                  # the way SIGABRT ends a process
        return benchmark_row(ScenarioEpisode(task.path, task.problem, "skipped", reason="no planning problem"),
                             wall_s=0.0, **KEY)


@pytest.mark.parametrize("kind", ["local", "inline"])
def test_a_file_that_kills_its_worker_is_an_error_row_and_the_run_goes_on(kind, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    names = ["a.xml", "dies.xml", "b.xml"] if kind == "local" else ["a.xml", "b.xml"]
    tasks = [ScenarioTask(str(tmp_path / n), None, **KEY) for n in names]
    store = BenchmarkStore(tmp_path / "runs.sqlite")
    seen = []
    report = run_scenario_tasks(tasks, store, make_executor(kind, 1, retries=1, fn=FakeRunner(marks)),
                                on_row=lambda task, row: seen.append(row["scenario"]))
    rows = {r["scenario"]: r for r in store.rows()}
    assert sorted(rows) == sorted(names) and sorted(seen) == sorted(names)
    assert all(rows[n]["outcome"] == "skipped" for n in names if n != "dies.xml")
    if kind == "local":
        assert rows["dies.xml"]["outcome"] == "error" and rows["dies.xml"]["success"] == 0
        assert rows["dies.xml"]["reason"].startswith("the run failed"), rows["dies.xml"]["reason"]
        assert "BrokenProcessPool" in rows["dies.xml"]["reason"], rows["dies.xml"]["reason"]
        assert len(list(marks.glob("dies.xml.*"))) == 2               # the first try and one retry
        assert [t.key[2] for t, _ in report.failed] == ["dies.xml"]
    # resumed: every row is stored, nothing runs or is written again
    again = run_scenario_tasks(tasks, store, make_executor(kind, 1, retries=1, fn=FakeRunner(marks)))
    assert again.written == 0 and again.skipped == len(names) and len(store.rows()) == len(names)
    store.close()
