"""Executors: rows stream into one CSV, failed tasks are retried (bounded), nothing is lost or duplicated.

These use a cheap stand-in for the episode function (no JAX), so they exercise the executors' bookkeeping:
a task that raises once, a worker process that dies once, a task that always fails.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

import ffjax.experiment as experiment  # (spawned workers import this module for fake_episode)

KEY_FIELDS = ("planner", "predictor", "map", "scenario", "point", "seed")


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
    row = dict(planner=task.planner, predictor=task.predictor, map=task.map, scenario=task.scenario,
               point=task.point, seed=task.seed, outcome="success", success=1)
    return row


def _tasks(marks: Path, modes: dict[int, str]) -> list:
    return [experiment.make_task("ffstreams", "cv", "builtin", "straight", seed, point="p",
                                params={"marks": str(marks), "mode": modes.get(seed, "ok")}) for seed in range(6)]


@pytest.mark.parametrize("kind", ["inline", "local"])
def test_retries_lose_and_duplicate_nothing(kind, tmp_path):
    from ffjax.experiment import ResultsCSV
    marks = tmp_path / "marks"
    marks.mkdir()
    modes = {1: "raise_once", 4: "always"}
    if kind == "local":
        modes[2] = "crash_once"
    table = ResultsCSV(tmp_path / "rows.csv")
    tasks = _tasks(marks, modes)
    report = experiment.make_executor(kind, 2, retries=2, fn=fake_episode).run(tasks + tasks[:2], table)
    assert report.written == 5 and report.skipped == 2
    assert [t.seed for t, _ in report.failed] == [4]
    assert len(list(marks.glob("4_*"))) == 3             # 1 try + 2 retries, then given up
    keys = [ResultsCSV.key(r) for r in ResultsCSV(tmp_path / "rows.csv").rows]
    assert sorted(int(k[KEY_FIELDS.index("seed")]) for k in keys) == [0, 1, 2, 3, 5]
    again = experiment.make_executor(kind, 2, retries=0, fn=fake_episode).run(tasks, table)
    assert again.written == 0 and again.skipped == 5 and len(again.failed) == 1   # only seed 4 is rerun
    assert len(ResultsCSV(tmp_path / "rows.csv").rows) == 5


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="executor"):
        experiment.make_executor("threads")
    with pytest.raises(ValueError, match="workers"):
        experiment.make_executor("local", 0)
    with pytest.raises(ValueError, match="retries"):
        experiment.make_executor("local", 1, retries=-1)
