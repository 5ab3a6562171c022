"""The results store cannot lie: each finding of issue 15 (results part) reproduced and shown fixed.

Findings: one ``--point`` under two ``--set`` configurations shared rows; a truncated or column-shifted
middle line counted as done and was scored; a duplicated line was counted twice; a non-integer seed made
later runs crash; rows carried no code version. Plus: a run killed with SIGKILL mid-write leaves only whole
committed rows; the schema itself refuses bad rows written around the store.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ffjax.baselines import BaselineConfig
from ffjax.experiment import (
    RESULT_FIELDS,
    UNKNOWN,
    DuplicateRowError,
    ResultsStore,
    RowError,
    canonical_config,
    code_version,
    config_hash,
    provenance,
    validate_row,
)
from ffjax.planner import PlannerConfig

REPO = Path(__file__).resolve().parents[2]
#: The columns of the old append-only ``ResultsCSV`` (removed), as its episodes.csv files have them.
LEGACY_FIELDS = ("planner", "predictor", "map", "scenario", "point", "seed", "outcome", "success", "time",
                 "opm_class", "max_acc", "max_dec", "max_lat_acc", "max_lon_jerk", "max_lat_jerk", "jerk_integral",
                 "cycles", "latency_mean_ms", "latency_p95_ms", "fallback_cycles", "max_level", "overtook",
                 "waited_for_obstacle2", "collided_with", "ego_speed")
#: Optional columns added after the old format (issue 16's driving metrics); old rows import without them.
DRIVING_FIELDS = ("latency_max_ms", "hard_braking", "emergency_cycles", "decision_switches")
HASH = config_hash(PlannerConfig(), predictor="cv", map_kind="builtin")


def _row(seed: int, **fields) -> dict:
    """A row as ``runner.run_row`` writes it (plus the two provenance fields)."""
    row = dict(planner="ffstreams", predictor="cv", map="builtin", scenario="straight", point="default", seed=seed,
               config_hash=HASH, code_version="0123456789ab", outcome="success", success=1, time=12.4,
               opm_class="normal", max_acc=1.2, max_dec=0.8, max_lat_acc=0.5, max_lon_jerk=0.4, max_lat_jerk=0.3,
               jerk_integral=2.5, cycles=62, latency_mean_ms=35.0, latency_p95_ms=60.5, fallback_cycles=0,
               max_level=1, overtook="", waited_for_obstacle2="", collided_with="", ego_speed=10.5)
    row.update(fields)
    return row


def _legacy_lines(seeds) -> list[list[str]]:
    """Header and lines of an old-format episodes.csv (no config_hash / code_version columns)."""
    return [list(LEGACY_FIELDS)] + [[str(_row(s)[f]) for f in LEGACY_FIELDS] for s in seeds]


def _write_csv(path: Path, lines: list[list[str]], *, end: str = "\n") -> Path:
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(lines)
    if end != "\n":
        path.write_text(path.read_text()[:-1])
    return path


def _success_rate(rows) -> float:
    return sum(r["outcome"] == "success" for r in rows) / len(rows)


# ------------------------------------------------------------------------------------------- config hash

def test_config_hash_equal_configs_equal_any_nested_change_differs():
    base = PlannerConfig()
    assert config_hash(PlannerConfig(), predictor="cv", map_kind="real") == config_hash(base, predictor="cv",
                                                                                         map_kind="real")
    changed = {
        "sampling.w_jerk": dataclasses.replace(base, sampling=dataclasses.replace(base.sampling, w_jerk=0.2)),
        "collision.num_modes": dataclasses.replace(base, collision=dataclasses.replace(base.collision, num_modes=1)),
        "levels[1].top_k": dataclasses.replace(base, levels=(base.levels[0], dataclasses.replace(base.levels[1],
                                                                                                 top_k=4),
                                                             base.levels[2])),
        "streams": dataclasses.replace(base, streams=("follow", "stop")),
        "write_problems": dataclasses.replace(base, write_problems=Path("/tmp/p")),
    }
    hashes = {name: config_hash(c, predictor="cv", map_kind="real") for name, c in changed.items()}
    hashes["base"] = config_hash(base, predictor="cv", map_kind="real")
    hashes["predictor"] = config_hash(base, predictor="ca", map_kind="real")
    hashes["map"] = config_hash(base, predictor="cv", map_kind="builtin")
    assert len(set(hashes.values())) == len(hashes), hashes
    baseline = BaselineConfig()
    route = dataclasses.replace(baseline, search=dataclasses.replace(baseline.search, heuristic="route"))
    assert config_hash(baseline, predictor="cv", map_kind="real") != config_hash(route, predictor="cv",
                                                                                 map_kind="real")
    # equal under == (1 == 1.0) gives an equal hash; arrays hash by dtype, shape and content
    one = dataclasses.replace(base, sampling=dataclasses.replace(base.sampling, w_err=1))
    assert one == base and config_hash(one, predictor="cv", map_kind="real") == hashes["base"]
    assert config_hash({"a": np.arange(3)}, predictor="cv", map_kind="x") != \
        config_hash({"a": np.arange(3) + 1}, predictor="cv", map_kind="x")
    assert json.loads(canonical_config(base, predictor="cv", map_kind="real"))["config"]["__type__"] == "PlannerConfig"


def test_config_hash_is_stable_across_processes():
    script = ("from ffjax.experiment import config_hash; from ffjax.planner import PlannerConfig; import dataclasses;"
              "c = PlannerConfig(); print(config_hash(c, predictor='cv', map_kind='real'),"
              "config_hash(dataclasses.replace(c, search_weight=2.5), predictor='qcnet', map_kind='builtin'))")
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONHASHSEED="12345", JAX_PLATFORMS="cpu")
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300,
                         check=True).stdout.split()
    c = PlannerConfig()
    assert out == [config_hash(c, predictor="cv", map_kind="real"),
                   config_hash(dataclasses.replace(c, search_weight=2.5), predictor="qcnet", map_kind="builtin")]


def test_config_hash_names_a_field_without_canonical_form():
    with pytest.raises(TypeError, match=r"PlannerConfig\.write_problems"):
        config_hash(dataclasses.replace(PlannerConfig(), write_problems=object()), predictor="cv", map_kind="real")


# ------------------------------------------------------------------------------------------------- findings

def test_same_point_under_two_configs_shares_no_rows(tmp_path):
    other = config_hash(dataclasses.replace(PlannerConfig(), search_weight=2.0), predictor="cv", map_kind="builtin")
    assert other != HASH
    store = ResultsStore(tmp_path / "r.sqlite")
    for seed in range(3):
        store.append(_row(seed, point="p"))
    todo = [s for s in range(3) if store.key(_row(s, point="p", config_hash=other)) not in store.done()]
    assert todo == [0, 1, 2]                       # the second configuration runs everything
    for seed in todo:
        store.append(_row(seed, point="p", config_hash=other, outcome="timeout", success=0))
    first = store.select(point="p", config_hash=HASH)
    assert len(first) == 3 and _success_rate(first) == 1.0
    assert _success_rate(store.select(point="p", config_hash=other)) == 0.0
    assert provenance(store.select(point="p")).config_hashes == dict(sorted({HASH: 3, other: 3}.items()))


def test_truncated_or_shifted_middle_line_is_reported_and_never_scored(tmp_path):
    lines = _legacy_lines(range(4))
    lines[2] = lines[2][:10]                                   # seed 1: cut short
    shifted = lines[3][:4] + lines[3][5:] + [""]               # seed 2: the point value lost, the rest shifted
    lines[3] = shifted
    path = _write_csv(tmp_path / "episodes.csv", lines)
    store = ResultsStore(tmp_path / "r.sqlite")
    report = store.import_csv(path)
    assert report.imported == 2
    assert [p.where for p in report.problems] == [f"{path}:3", f"{path}:4"]
    assert "10 fields" in report.problems[0].reason and "time" in report.problems[1].reason
    assert _success_rate(store.rows) == 1.0                     # not 66.67 %
    assert sorted(r["seed"] for r in store.rows) == [0, 3]      # seeds 1 and 2 are not done: they are rerun
    assert {(r["config_hash"], r["code_version"]) for r in store.rows} == {(UNKNOWN, UNKNOWN)}
    assert ResultsStore(tmp_path / "r.sqlite").problems == []   # nothing bad was stored


def test_line_cut_off_without_its_line_end_is_not_imported(tmp_path):
    lines = _legacy_lines(range(3))
    lines[3][-1] = "10.5"
    path = _write_csv(tmp_path / "episodes.csv", lines, end="")   # a cut could be anywhere: "10.5" -> "10."
    report = ResultsStore(tmp_path / "r.sqlite").import_csv(path)
    assert report.imported == 2 and [p.where for p in report.problems] == [f"{path}:4"]
    assert "line end" in report.problems[0].reason


def test_duplicates_are_refused(tmp_path):
    store = ResultsStore(tmp_path / "r.sqlite")
    store.append(_row(0))
    with pytest.raises(DuplicateRowError, match="one episode is one row"):
        store.append(_row(0, outcome="timeout", success=0))
    assert len(ResultsStore(tmp_path / "r.sqlite").rows) == 1
    lines = _legacy_lines(range(3))
    lines.append(list(lines[2]))                                 # seed 1 twice: n would be 4 for --n 3
    path = _write_csv(tmp_path / "episodes.csv", lines)
    fresh = ResultsStore(tmp_path / "fresh.sqlite")
    report = fresh.import_csv(path)
    assert report.imported == 3 and [str(p) for p in report.problems] == [f"{path}:5: duplicate of line 3"]
    assert provenance(fresh.rows).n == {"straight": 3}
    again = fresh.import_csv(path)
    assert again.imported == 0 and [p.reason for p in again.problems] == ["duplicate of a stored row"] * 4
    assert len(ResultsStore(tmp_path / "fresh.sqlite").rows) == 3


def test_a_second_process_cannot_add_a_duplicate(tmp_path):
    first, second = ResultsStore(tmp_path / "r.sqlite"), ResultsStore(tmp_path / "r.sqlite")
    first.append(_row(0))
    with pytest.raises(DuplicateRowError):
        second.append(_row(0))                    # its cached rows are stale; the database still refuses


@pytest.mark.parametrize("seed", ["3a", "2.0", 2.0, -1, True, ""])
def test_non_integer_seed_is_rejected_and_later_runs_are_fine(tmp_path, seed):
    store = ResultsStore(tmp_path / "r.sqlite")
    with pytest.raises(RowError, match="seed"):
        store.append({**_row(0), "seed": seed})
    store.append(_row(3))
    reopened = ResultsStore(tmp_path / "r.sqlite")
    assert reopened.problems == [] and [int(r["seed"]) for r in reopened.rows] == [3]


def test_non_integer_seed_in_an_imported_csv_is_reported(tmp_path):
    lines = _legacy_lines(range(3))
    lines[2][LEGACY_FIELDS.index("seed")] = "x"
    path = _write_csv(tmp_path / "episodes.csv", lines)
    store = ResultsStore(tmp_path / "r.sqlite")
    report = store.import_csv(path)
    assert [p.where for p in report.problems] == [f"{path}:3"] and "seed" in report.problems[0].reason
    later = ResultsStore(tmp_path / "r.sqlite")
    assert sorted(int(r["seed"]) for r in later.rows) == [0, 2]
    later.append(_row(1, config_hash=UNKNOWN, code_version=UNKNOWN))
    assert sorted(r["seed"] for r in ResultsStore(tmp_path / "r.sqlite").rows) == [0, 1, 2]


def test_rows_record_the_code_version_and_tables_say_which_they_span(tmp_path):
    store = ResultsStore(tmp_path / "r.sqlite")
    store.append(_row(0, code_version=code_version()))
    store.append(_row(1, code_version=code_version()))
    store.append(_row(0, code_version="fedcba987654-dirty.0badf00d", scenario="left_turn"))
    assert ResultsStore(tmp_path / "r.sqlite").rows[0]["code_version"] == code_version()
    text = provenance(store.rows).describe(expected=2)
    assert f"code versions: {code_version()} (2 rows), fedcba987654-dirty.0badf00d (1 rows)" in text \
        or f"code versions: fedcba987654-dirty.0badf00d (1 rows), {code_version()} (2 rows)" in text
    assert "n per scenario: left_turn 1, straight 2" in text and "incomplete (fewer than 2): left_turn 1" in text


# ----------------------------------------------------------------------------------------- robustness

def test_the_schema_refuses_bad_rows_written_around_the_store(tmp_path):
    ResultsStore(tmp_path / "r.sqlite").close()
    db = sqlite3.connect(tmp_path / "r.sqlite")
    names = ", ".join(f'"{f}"' for f in RESULT_FIELDS)

    def insert(**fields):
        row = validate_row(_row(0))
        row.update(fields)
        db.execute(f"INSERT INTO episodes ({names}) VALUES ({', '.join('?' * len(RESULT_FIELDS))})",
                   [row[f] for f in RESULT_FIELDS])

    insert()
    for bad in (dict(seed=1, outcome="crashed"), dict(seed="abc"), dict(seed=1, success=0), dict(seed=-1),
                dict(seed=1, time=-0.2), dict(seed=1, opm_class="calm"), dict(seed=0)):   # the last: duplicate
        with pytest.raises(sqlite3.IntegrityError):
            insert(**bad)
    db.close()


def test_a_hand_edited_bad_row_is_reported_left_out_and_replaced_by_its_rerun(tmp_path):
    store = ResultsStore(tmp_path / "r.sqlite")
    for seed in range(3):
        store.append(_row(seed))
    db = sqlite3.connect(tmp_path / "r.sqlite")
    db.execute("PRAGMA ignore_check_constraints = ON")
    db.execute("UPDATE episodes SET outcome = 'succes' WHERE seed = 1")
    db.commit()
    db.close()
    edited = ResultsStore(tmp_path / "r.sqlite")
    assert [str(p) for p in edited.problems] == [
        f"{tmp_path / 'r.sqlite'}: row 2: outcome: 'succes' is not one of ('success', 'collision', 'offroad', "
        "'timeout')"]
    assert sorted(r["seed"] for r in edited.rows) == [0, 2] and edited.key(_row(1)) not in edited.done()
    edited.append(_row(1))                                            # the rerun replaces it
    final = ResultsStore(tmp_path / "r.sqlite")
    assert final.problems == [] and sorted(r["seed"] for r in final.rows) == [0, 1, 2]
    kept = sqlite3.connect(tmp_path / "r.sqlite").execute("SELECT row_json, reason FROM rejected").fetchall()
    assert len(kept) == 1 and json.loads(kept[0][0])["outcome"] == "succes"


KILL_SCRIPT = """
import json, sys
from ffjax.experiment import ResultsStore
store, row = ResultsStore(sys.argv[1]), json.loads(sys.argv[2])
print("open", flush=True)
for seed in range(10 ** 6):
    store.append({**row, "seed": seed})
    print(seed, flush=True)
"""


def test_kill_9_mid_write_leaves_only_whole_committed_rows(tmp_path):
    path = tmp_path / "r.sqlite"
    env = dict(os.environ, PYTHONPATH=str(REPO), JAX_PLATFORMS="cpu")
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(path), json.dumps(_row(0))], env=env,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "open"
        committed = -1
        while committed < 40:
            committed = int(proc.stdout.readline())
    finally:
        os.kill(proc.pid, signal.SIGKILL)                  # wherever it is: between or inside a transaction
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    store = ResultsStore(path)
    seeds = [r["seed"] for r in store.rows]
    assert store.problems == [] and seeds == list(range(len(seeds))) and len(seeds) >= committed + 1
    assert sqlite3.connect(path).execute("PRAGMA integrity_check").fetchone() == ("ok",)
    store.append(_row(len(seeds)))                         # and the next run goes on


def test_code_version_names_the_commit_and_uncommitted_changes(tmp_path):
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()
    assert code_version().startswith(head[:12])
    repo = tmp_path / "checkout"
    (repo / "ffjax").mkdir(parents=True)
    (repo / "ffjax" / "__init__.py").write_text("x = 1\n")
    (repo / "README").write_text("outside the package\n")
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    for args in (["init", "-q"], ["add", "."], ["commit", "-qm", "c"]):
        subprocess.run(git + args, check=True, capture_output=True)
    commit = subprocess.run(git + ["rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    package = repo / "ffjax"
    assert code_version(package) == commit[:12]
    (repo / "README").write_text("changed, but not the package\n")
    code_version.cache_clear()
    assert code_version(package) == commit[:12]
    (package / "__init__.py").write_text("x = 2\n")
    assert code_version(package) == commit[:12]            # computed once per process
    code_version.cache_clear()
    first = code_version(package)
    (package / "__init__.py").write_text("x = 3\n")
    code_version.cache_clear()
    second = code_version(package)
    (package / "new.py").write_text("y = 1\n")
    code_version.cache_clear()
    third = code_version(package)
    assert all(v.startswith(f"{commit[:12]}-dirty.") for v in (first, second, third))
    assert len({first, second, third}) == 3
    plain = tmp_path / "installed" / "ffjax"
    plain.mkdir(parents=True)
    assert code_version(plain).startswith("ffjax-")
    assert validate_row(_row(0, code_version=code_version(plain)))["code_version"] == code_version(plain)


def test_export_import_round_trip_keeps_every_field(tmp_path):
    store = ResultsStore(tmp_path / "a.sqlite")
    store.append(_row(0, scenario="overtake", overtook=1, waited_for_obstacle2=0))
    store.append(_row(1, outcome="collision", success=0, collided_with="front"))
    store.append(_row(2, code_version=code_version()))
    assert store.export_csv(tmp_path / "out" / "episodes.csv") == 3
    other = ResultsStore(tmp_path / "b.sqlite")
    report = other.import_csv(tmp_path / "out" / "episodes.csv")
    assert report.imported == 3 and report.problems == [] and other.rows == store.rows
    assert other.rows[0]["overtook"] == 1 and other.rows[1]["max_level"] == 1 and other.rows[2]["overtook"] is None
    with pytest.raises(ValueError, match="has a config_hash column"):
        other.import_csv(tmp_path / "out" / "episodes.csv", config_hash=HASH)


def test_validation_names_every_bad_field():
    with pytest.raises(RowError) as err:
        validate_row(_row(0, success=0, wheels=4, max_acc="fast", ego_speed=-1))
    for part in ("wheels: unknown field", "max_acc: expected a number", "ego_speed: -1 is below 0"):
        assert part in str(err.value)
    for bad, field in ((dict(success=0), "contradicts outcome"), (dict(collided_with="front"), "collided_with"),
                       (dict(config_hash="xyz"), "config_hash"), (dict(code_version="a b"), "code_version"),
                       (dict(time="nan"), "finite"), (dict(planner=" ffstreams"), "planner")):
        with pytest.raises(RowError, match=field):
            validate_row(_row(0, **bad))


def test_config_json_is_kept_with_its_hash(tmp_path):
    text = canonical_config(PlannerConfig(), predictor="cv", map_kind="builtin")
    store = ResultsStore(tmp_path / "r.sqlite")
    store.append(_row(0), config_json=text)
    assert ResultsStore(tmp_path / "r.sqlite").config_json(HASH) == text
    with pytest.raises(RowError, match="config_json"):
        store.append(_row(1), config_json=text.replace("cv", "ca"))


def test_a_csv_or_foreign_file_is_not_opened_as_a_store(tmp_path):
    with pytest.raises(ValueError, match="import_csv"):
        ResultsStore(tmp_path / "episodes.csv")
    (tmp_path / "junk.sqlite").write_text("planner,predictor\n" * 100)
    with pytest.raises(ValueError, match="not a results database"):
        ResultsStore(tmp_path / "junk.sqlite")


def test_result_fields_are_the_runner_row_fields_plus_provenance():
    legacy_with_provenance = LEGACY_FIELDS[:6] + ("config_hash", "code_version") + LEGACY_FIELDS[6:]
    assert RESULT_FIELDS == legacy_with_provenance + DRIVING_FIELDS


def test_export_holds_the_rows_other_processes_appended(tmp_path):
    """Two runs on one store (two paper-tables processes): the one that exports last must not drop the rows
    the other appended after it opened the store (found: 300 baseline rows missing from an export)."""
    first, second = ResultsStore(tmp_path / "r.sqlite"), ResultsStore(tmp_path / "r.sqlite")
    first.append(_row(0))
    second.append(_row(1))
    first.append(_row(2))
    assert second.export_csv(tmp_path / "episodes.csv") == 3
    with open(tmp_path / "episodes.csv", newline="") as f:
        assert sorted(int(r["seed"]) for r in csv.DictReader(f)) == [0, 1, 2]
    first.close()
    second.close()
