"""Scenario benchmark rows: one SQLite row per (planner, predictor, scenario file, planning problem, config,
code version), written as each run ends, resumable, with per-family summaries and failures by reason.

The episode store (``ResultsStore``) keys rows by the paper's set-up and seed and allows only its four
outcomes; a scenario run has others (rear_ended, skipped, error) and different fields, so it gets its own
table with the same discipline: typed ``STRICT`` columns, a ``CHECK`` on the outcome, a ``UNIQUE`` key
(a second row for one run is refused), one transaction per row in a write-ahead log, ``done()`` per
configuration so a resumed run skips what is stored.

The dataset family comes from the file name (``scenario_family``), never from a manifest. A collision or
rear-end that no escape from the initial state avoids (``ScenarioEpisode.unavoidable_at_start``) is a
property of the recorded scenario: the tables count it in its own "unavoidable" column, apart from the
planner's collisions and rear-ends. So is a file whose recorded speeds are not its positions'
(``speeds_disagree``: the highD windows state half, the SinD ones a fifth): the run derives the obstacles'
speeds from their positions, but the ego starts at its recorded speed among traffic driving 2-5 times as fast.
The family table counts such runs, and the failures table gives their ratio. A store written before a column
existed gets it added (NULL).
"""
from __future__ import annotations

import csv
import math
import re
import sqlite3
from collections import Counter, defaultdict
from pathlib import Path

from ffjax.sim import SCENARIO_OUTCOMES, ScenarioEpisode
from ffjax.world import speeds_disagree

from ._results import write_transaction

__all__ = ["BENCHMARK_FIELDS", "BENCHMARK_KEY", "BenchmarkStore", "benchmark_row", "failures_table", "family_table",
           "scenario_family"]

_FAMILIES = (   # (file-name pattern, family), first match wins
    (r"^USA_US101", "NGSIM US-101"), (r"^USA_Lanker", "NGSIM Lankershim"), (r"^USA_Peach", "NGSIM Peachtree"),
    (r"^DEU_Location[A-Z]", "highD"), (r"^DEU_AachenBrand", "exiD"),
    (r"^DEU_(AAH|AachenBendplatz|AachenFrankenburg|AachenHeckstrasse)", "inD"), (r"^DEU_MONA", "MONA"),
    (r"^CHN_SIND", "SinD"))
PLANNER_MAPS = "planner maps"

BENCHMARK_KEY = ("planner", "predictor", "scenario", "problem_id", "config_hash", "code_version")   # code last
_COLUMNS = (("planner", "TEXT"), ("predictor", "TEXT"), ("scenario", "TEXT"), ("problem_id", "INTEGER"),
            ("config_hash", "TEXT"), ("code_version", "TEXT"), ("family", "TEXT"), ("outcome", "TEXT"),
            ("success", "INTEGER"), ("reason", "TEXT"), ("goal_time", "REAL"), ("time", "REAL"), ("dt", "REAL"),
            ("solution_valid", "INTEGER"), ("solution_check", "TEXT"), ("min_distance", "REAL"),
            ("collided_with", "INTEGER"), ("cycles", "INTEGER"), ("latency_median_ms", "REAL"),
            ("latency_max_ms", "REAL"), ("prediction_ms", "REAL"), ("v_desired", "REAL"), ("v_source", "TEXT"),
            ("lane_changes", "INTEGER"), ("dropped_obstacles", "TEXT"), ("wall_s", "REAL"),
            ("unavoidable_at_start", "INTEGER"), ("speed_ratio", "REAL"))
BENCHMARK_FIELDS = tuple(name for name, _ in _COLUMNS)


def scenario_family(name: str) -> str:
    """The dataset family of a scenario file name or benchmark id (NGSIM US-101 / Lankershim / Peachtree,
    highD, inD, exiD, MONA, SinD; every other file is one of the planner maps)."""
    stem = Path(name).name
    return next((family for pattern, family in _FAMILIES if re.match(pattern, stem, re.IGNORECASE)), PLANNER_MAPS)


def _number(value):
    return None if value is None or (isinstance(value, float) and not math.isfinite(value)) else value


def benchmark_row(episode: ScenarioEpisode, *, planner: str, predictor: str, config_hash: str, code_version: str,
                  wall_s: float) -> dict:
    """The store row of one run (the scenario column is the file name)."""
    return dict(planner=planner, predictor=predictor, scenario=Path(episode.scenario).name,
                problem_id=episode.problem_id if episode.problem_id is not None else -1, config_hash=config_hash,
                code_version=code_version, family=scenario_family(episode.scenario), outcome=episode.outcome,
                success=int(episode.success), reason=episode.reason, goal_time=_number(episode.goal_time),
                time=_number(episode.time), dt=_number(episode.dt),
                solution_valid=None if episode.solution_valid is None else int(episode.solution_valid),
                solution_check=episode.solution_check, min_distance=_number(episode.min_distance),
                collided_with=episode.collided_with, cycles=episode.cycles,
                latency_median_ms=_number(episode.latency_median_ms), latency_max_ms=_number(episode.latency_max_ms),
                prediction_ms=_number(episode.prediction_ms), v_desired=_number(episode.v_desired),
                v_source=episode.v_source, lane_changes=episode.lane_changes,
                dropped_obstacles=",".join(str(i) for i in episode.dropped_obstacles), wall_s=float(wall_s),
                unavoidable_at_start=None if episode.unavoidable_at_start is None
                else int(episode.unavoidable_at_start), speed_ratio=_number(episode.speed_ratio))


class BenchmarkStore:
    """The SQLite file of scenario benchmark rows (see the module docstring)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        outcomes = ", ".join(f"'{o}'" for o in SCENARIO_OUTCOMES)
        columns = ", ".join(f"{name} {kind}" for name, kind in _COLUMNS)
        self._db.execute(f"CREATE TABLE IF NOT EXISTS scenario_runs ({columns}, CHECK (outcome IN ({outcomes})), "
                         f"CHECK (success IN (0, 1)), UNIQUE ({', '.join(BENCHMARK_KEY)})) STRICT")
        present = {r[1] for r in self._db.execute("PRAGMA table_info(scenario_runs)")}
        for name, kind in _COLUMNS:      # columns added since the store was created
            if name not in present:
                self._db.execute(f"ALTER TABLE scenario_runs ADD COLUMN {name} {kind}")

    def done(self, *, planner: str, predictor: str, config_hash: str, code_version: str) -> set[tuple[str, int]]:
        """(scenario file name, problem id) pairs stored for this configuration and code (problem id -1: a
        row for the whole file, skipped or unreadable)."""
        cur = self._db.execute("SELECT scenario, problem_id FROM scenario_runs WHERE planner=? AND predictor=? AND "
                               "config_hash=? AND code_version=?", (planner, predictor, config_hash, code_version))
        return {(r[0], int(r[1])) for r in cur}

    def append(self, row: dict) -> bool:
        """Store ``row`` in one transaction; False (nothing written) when its key is stored already."""
        missing = set(BENCHMARK_FIELDS) - set(row)
        if missing:
            raise ValueError(f"benchmark row lacks {sorted(missing)}")
        names = ", ".join(BENCHMARK_FIELDS)
        marks = ", ".join("?" for _ in BENCHMARK_FIELDS)
        try:
            with self._transaction():
                self._db.execute(f"INSERT INTO scenario_runs ({names}) VALUES ({marks})",
                                 [row[k] for k in BENCHMARK_FIELDS])
        except sqlite3.IntegrityError as err:
            if "UNIQUE" in str(err):
                return False
            raise ValueError(f"benchmark row for {row.get('scenario')!r} breaks the schema ({err})") from err
        return True

    def rows(self, **criteria) -> list[dict]:
        """Stored rows, optionally only those whose fields equal ``criteria``."""
        where = " AND ".join(f"{k}=?" for k in criteria)
        cur = self._db.execute(f"SELECT {', '.join(BENCHMARK_FIELDS)} FROM scenario_runs"
                               + (f" WHERE {where}" if where else "") + " ORDER BY rowid", list(criteria.values()))
        return [dict(zip(BENCHMARK_FIELDS, r)) for r in cur]

    def export_csv(self, path: str | Path, **criteria) -> int:
        rows = self.rows(**criteria)
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=BENCHMARK_FIELDS)
            writer.writeheader()
            writer.writerows(rows)
        return len(rows)

    def close(self) -> None:
        self._db.close()

    def _transaction(self):
        return write_transaction(self._db)


def _median(values) -> float:
    values = sorted(v for v in values if v is not None)
    if not values:
        return math.nan
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid])


def _unavoidable(row: dict) -> bool:
    return row["outcome"] in ("collision", "rear_ended") and bool(row.get("unavoidable_at_start"))


def _speeds_from_positions(row: dict) -> bool:
    ratio = row.get("speed_ratio")
    return ratio is not None and math.isfinite(ratio) and speeds_disagree(ratio)


def family_table(rows: list[dict]) -> str:
    """Markdown table per family: runs (skipped apart), goal / success (valid solution) / collision /
    rear-ended / unavoidable at start / off-road / timeout / error shares, latency median and max (ms), and
    the number of runs whose file's recorded speeds disagree with its positions (with their successes).
    The collision and rear-ended columns count only those some escape from the initial state avoided; the
    unavoidable column the others (of both kinds)."""
    groups = defaultdict(list)
    for row in rows:
        groups[row["family"]].append(row)
    head = ("| family | runs | skipped | goal | success | collision | rear-ended | unavoidable at start | off-road "
            "| timeout | error | latency median ms | latency max ms | speeds from positions (successes) |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    lines = [head]
    for family in sorted(groups) + ["all"]:
        group = rows if family == "all" else groups[family]
        run = [r for r in group if r["outcome"] != "skipped"]
        count = Counter("unavoidable" if _unavoidable(r) else r["outcome"] for r in run)
        share = lambda n: f"{100.0 * n / len(run):.0f}%" if run else "-"  # noqa: E731
        lat = [r["latency_median_ms"] for r in run]
        lat_max = [r["latency_max_ms"] for r in run if r["latency_max_ms"] is not None]
        retimed = [r for r in run if _speeds_from_positions(r)]
        lines.append(f"| {family} | {len(run)} | {len(group) - len(run)} | {share(count['goal'])} "
                     f"| {share(sum(r['success'] for r in run))} | {share(count['collision'])} "
                     f"| {share(count['rear_ended'])} | {share(count['unavoidable'])} | {share(count['offroad'])} "
                     f"| {share(count['timeout'])} "
                     f"| {share(count['error'])} | {_median(lat):.1f} | {max(lat_max, default=math.nan):.1f} "
                     f"| {len(retimed)} ({sum(r['success'] for r in retimed)}) |")
    return "\n".join(lines)


def failures_table(rows: list[dict]) -> str:
    """Markdown table of every run that is not a success: scenario, problem, outcome ("… (unavoidable at
    start)" where no escape existed), reason (with the file's recorded-to-position speed ratio where they
    disagree), failing solution check."""
    lines = ["| scenario | problem | outcome | reason | solution check |", "|---|---:|---|---|---|"]
    for row in rows:
        if row["success"]:
            continue
        check = (row["solution_check"] or "").split(":")[0]
        outcome = row["outcome"] + (" (unavoidable at start)" if _unavoidable(row) else "")
        reason = (row["reason"] or "").replace("|", "/")
        if _speeds_from_positions(row):
            reason += f" (recorded speeds {row['speed_ratio']:.2f} x the positions')"
        lines.append(f"| {row['scenario']} | {row['problem_id']} | {outcome} | {reason} "
                     f"| {check} |")
    return "\n".join(lines)
