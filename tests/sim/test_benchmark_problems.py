"""experiments/benchmark.py on a file with two planning problems: one row per problem keyed by its id, each
solution checked against the problem it solves, ``--problem ID`` plans only that one, resumption per
(file, problem), and ``--json PATH`` with the wall time and the load average."""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from recorded_traffic import emptied_scenario

from ffjax.experiment import BenchmarkStore, run_benchmark

BASE_FILE = "USA_US101-9_3_T-1.xml"      # goal: be on the map at step 80 (8 s), free lane ahead


@pytest.fixture(scope="module")
def two_problem_folder(shared_scenario, tmp_path_factory):
    """A copy of a real file (its traffic removed, so that the two runs stay short) with a second planning
    problem: the same goal and start position, 4 m/s slower (a solution checked against the other problem
    fails its initial state)."""
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.scenario.state import InitialState

    loaded = emptied_scenario(shared_scenario(BASE_FILE))
    scenario = loaded.scenario
    first = loaded.planning_problem()
    init = first.initial_state
    start = InitialState(time_step=init.time_step, position=np.array(init.position, float),
                         orientation=float(init.orientation), velocity=float(init.velocity) - 4.0, acceleration=0.0,
                         yaw_rate=0.0, slip_angle=0.0)
    second = PlanningProblem(first.planning_problem_id + 1, start, copy.deepcopy(first.goal))
    folder = tmp_path_factory.mktemp("two_problems")
    CommonRoadFileWriter(scenario, PlanningProblemSet([first, second]), author="ffjax tests", affiliation="ffjax",
                         source=f"{BASE_FILE} with a second planning problem", tags=set()).write_to_file(
        str(folder / "two_problems.xml"), OverwriteExistingFile.ALWAYS)
    return folder, first.planning_problem_id, second.planning_problem_id


def test_each_planning_problem_is_its_own_row_and_problem_plans_only_the_named_one(two_problem_folder, tmp_path):
    folder, first, second = two_problem_folder
    out, summary = tmp_path / "out", tmp_path / "summary.json"
    base = ["--scenarios", str(folder), "--out", str(out), "--executor", "inline"]
    assert run_benchmark([*base, "--problem", str(second), "--json", str(summary)]) == 0
    store = BenchmarkStore(out / "scenario_runs.sqlite")
    rows = store.rows()
    assert [(r["scenario"], r["problem_id"]) for r in rows] == [("two_problems.xml", second)]
    data = json.loads(summary.read_text())
    assert data["runs"] == 1 and [r["problem_id"] for r in data["rows"]] == [second]
    assert data["wall_s"] > 0 and {"loadavg_1min", "loadavg_1min_end", "cpu_count"} <= set(data)
    assert "| all | 1 |" in data["families"]

    assert run_benchmark(base) == 0                 # resumes: only the first problem is left
    assert run_benchmark([*base, "--json", str(summary)]) == 0
    assert json.loads(summary.read_text())["runs"] == 0
    rows = store.rows()
    assert sorted(r["problem_id"] for r in rows) == sorted([first, second])
    for row in rows:      # each solution was checked against the problem it solves (their speeds differ)
        assert row["outcome"] == "goal" and row["solution_valid"] == 1, (row["problem_id"], row["reason"],
                                                                         row["solution_check"])
    written = sorted(p.name for p in (out / "solutions").rglob("*.xml"))
    assert len(written) == 2 and all(str(first) in n or str(second) in n for n in written)

    missing = second + 100                          # a named problem the file lacks is an error row naming the ids
    assert run_benchmark([*base, "--problem", str(missing)]) == 0
    row = store.rows(problem_id=missing)[0]
    assert row["outcome"] == "error" and str(first) in row["reason"] and str(second) in row["reason"]
    store.close()


def test_set_overrides_are_their_own_rows_and_a_bad_key_stops_before_any_run(two_problem_folder, tmp_path):
    folder, first, _ = two_problem_folder
    out = tmp_path / "out"
    base = ["--scenarios", str(folder), "--out", str(out), "--problem", str(first), "--no-check",
            "--executor", "inline"]
    with pytest.raises(SystemExit) as bad:
        run_benchmark([*base, "--set", "no_such_field=1"])
    assert bad.value.code == 2 and not (out / "scenario_runs.sqlite").exists()
    with pytest.raises(SystemExit):
        run_benchmark([*base, "--planner", "reactive", "--set", "conflict_reservation=false"])
    assert run_benchmark(base) == 0
    assert run_benchmark([*base, "--set", "conflict_reservation=false"]) == 0    # not resumed from the defaults'
    store = BenchmarkStore(out / "scenario_runs.sqlite")
    hashes = {r["config_hash"] for r in store.rows(problem_id=first)}
    store.close()
    assert len(hashes) == 2
