"""A results store that cannot lie: one SQLite row per episode, keyed by everything that produced it.

Why SQLite (stdlib ``sqlite3``) and not the hand-kept CSV: the schema does the checking the CSV never did.
Typed ``STRICT`` columns refuse a text seed; ``CHECK`` constraints refuse an unknown outcome, a success flag
that disagrees with the outcome, a negative time; a ``UNIQUE`` key refuses a second row for one episode;
each append is one transaction in a write-ahead log, so a run killed mid-write (even ``kill -9``) leaves
every committed row whole and no partial one; a busy timeout lets several processes append to one file.
Rows are validated again on read (a file edited by hand, an imported CSV): a bad row is reported with
where it is and left out of ``rows`` and ``done()``, so it is rerun and never scored. CSV stays as the
exchange format (``export_csv`` / ``import_csv``); pandas reads the database directly (``read_sql``).

The key (``RESULT_KEY_FIELDS``) is (planner, predictor, map, scenario, point, seed, config_hash,
code_version): ``config_hash`` hashes the full resolved planner configuration with the predictor and the
map, so one ``point`` label under two configurations gives two rows; ``code_version`` is the git commit
(with a hash of the uncommitted changes) or the package version, so results of different code are never
counted as done for each other; tables say which versions they span (``provenance``).
"""
from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import logging
import math
import os
import re
import sqlite3
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ffjax.sim import OPM_CLASSES

log = logging.getLogger(__name__)

OUTCOMES = ("success", "collision", "offroad", "timeout")
UNKNOWN = "unknown"               # config_hash / code_version of rows imported from a CSV that lacks them
SCHEMA_VERSION = 1
_HASH_RE, _VERSION_RE = re.compile(r"[0-9a-f]{16}"), re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]*")


class RowError(ValueError):
    """A row that breaks the schema; the message names every bad field."""


class DuplicateRowError(ValueError):
    """A row whose key is stored already: one episode is one row."""


@dataclasses.dataclass(frozen=True)
class Column:
    """One result field: ``kind`` text | int | real | bool; ``required`` fields may not be empty."""

    name: str
    kind: str
    required: bool = True
    choices: tuple = ()
    minimum: float | None = None


COLUMNS = (
    *(Column(n, "text") for n in ("planner", "predictor", "map", "scenario", "point")),
    Column("seed", "int", minimum=0), Column("config_hash", "text"), Column("code_version", "text"),
    Column("outcome", "text", choices=OUTCOMES), Column("success", "bool"), Column("time", "real", minimum=0),
    Column("opm_class", "text", choices=OPM_CLASSES),
    *(Column(n, "real", minimum=0) for n in ("max_acc", "max_dec", "max_lat_acc", "max_lon_jerk", "max_lat_jerk",
                                              "jerk_integral")),
    Column("cycles", "int", minimum=0), Column("latency_mean_ms", "real", minimum=0),
    Column("latency_p95_ms", "real", minimum=0), Column("fallback_cycles", "int", minimum=0),
    Column("max_level", "int", minimum=0), Column("overtook", "bool", required=False),
    Column("waited_for_obstacle2", "bool", required=False), Column("collided_with", "text", required=False),
    Column("ego_speed", "real", minimum=0),
    # Driving-quality columns (issue 16), optional so that rows of older runs still import.
    Column("latency_max_ms", "real", required=False, minimum=0), Column("hard_braking", "bool", required=False),
    *(Column(n, "int", required=False, minimum=0) for n in ("emergency_cycles", "decision_switches")))
RESULT_FIELDS = tuple(c.name for c in COLUMNS)
RESULT_KEY_FIELDS = RESULT_FIELDS[:8]
_BY_NAME = {c.name: c for c in COLUMNS}


@contextlib.contextmanager
def write_transaction(db: sqlite3.Connection):
    """One write transaction on an autocommit connection: the write lock is taken at once (``BEGIN
    IMMEDIATE``: no lost update between processes), rolled back on any exception, committed whole."""
    db.execute("BEGIN IMMEDIATE")
    try:
        yield
    except BaseException:
        db.execute("ROLLBACK")
        raise
    db.execute("COMMIT")


# ---------------------------------------------------------------------------------------------- validation

def _parse(col: Column, value):
    """``value`` (a Python value or CSV text) as the column's type; raises ``RowError``."""
    if value is None or (isinstance(value, str) and value.strip() == ""):
        if col.required:
            raise RowError(f"{col.name}: missing")
        return "" if col.kind == "text" else None
    if col.kind == "text":
        if not isinstance(value, str) or value != value.strip():
            raise RowError(f"{col.name}: expected text without surrounding blanks, got {value!r}")
        if col.choices and value not in col.choices:
            raise RowError(f"{col.name}: {value!r} is not one of {col.choices}")
        return value
    if col.kind in ("int", "bool"):
        if isinstance(value, (bool, np.bool_)) and col.kind == "bool":
            number = int(value)
        elif isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            number = int(value)
        elif isinstance(value, str) and re.fullmatch(r"[+-]?\d+", value.strip()):
            number = int(value)
        else:
            raise RowError(f"{col.name}: expected an integer, got {value!r}")
        if col.kind == "bool" and number not in (0, 1):
            raise RowError(f"{col.name}: expected 0 or 1, got {value!r}")
    else:
        try:
            if isinstance(value, (bool, np.bool_)):
                raise ValueError
            number = float(value.strip() if isinstance(value, str) else value)
        except (TypeError, ValueError):
            raise RowError(f"{col.name}: expected a number, got {value!r}") from None
        if not math.isfinite(number):
            raise RowError(f"{col.name}: expected a finite number, got {value!r}")
        number += 0.0                    # -0.0 -> 0.0, as SQLite stores it: rows in memory equal rows re-read
    if col.minimum is not None and number < col.minimum:
        raise RowError(f"{col.name}: {value!r} is below {col.minimum}")
    return number


def validate_row(row: Mapping) -> dict:
    """``row`` as a typed dict over ``RESULT_FIELDS`` (ints, floats, 0/1, None for an empty optional number,
    '' for an empty optional text); raises ``RowError`` naming every bad or unknown field."""
    errors = [f"{name}: unknown field" for name in row if name not in _BY_NAME]
    clean = {}
    for col in COLUMNS:
        try:
            clean[col.name] = _parse(col, row.get(col.name))
        except RowError as exc:
            errors.append(str(exc))
    if not errors:
        if clean["success"] != (clean["outcome"] == "success"):
            errors.append(f"success: {clean['success']} contradicts outcome {clean['outcome']!r}")
        if (clean["collided_with"] != "") != (clean["outcome"] == "collision"):
            errors.append(f"collided_with: {clean['collided_with']!r} contradicts outcome {clean['outcome']!r}")
        if clean["config_hash"] != UNKNOWN and not _HASH_RE.fullmatch(clean["config_hash"]):
            errors.append(f"config_hash: {clean['config_hash']!r} is not 16 hex digits (see config_hash())")
        if not _VERSION_RE.fullmatch(clean["code_version"]):
            errors.append(f"code_version: {clean['code_version']!r} is not a version (see code_version())")
    if errors:
        raise RowError("; ".join(errors))
    return clean


# --------------------------------------------------------------------------------------------------- store

@dataclasses.dataclass(frozen=True)
class RowProblem:
    """A row left out: where it is (``file:line`` or ``file: row <rowid>``) and why."""

    where: str
    reason: str

    def __str__(self) -> str:
        return f"{self.where}: {self.reason}"


@dataclasses.dataclass
class ImportReport:
    """What ``import_csv`` did: rows imported, lines skipped (with their line numbers and reasons)."""

    path: Path
    imported: int = 0
    problems: list = dataclasses.field(default_factory=list)

    def __str__(self) -> str:
        return "\n".join([f"{self.path}: imported {self.imported} rows, skipped {len(self.problems)}"]
                         + [f"  {p}" for p in self.problems])


def _sql_schema() -> list[str]:
    def column(c: Column) -> str:
        checks = [f'length("{c.name}") > 0'] if c.kind == "text" and c.required else []
        if c.choices:
            checks.append(f'"{c.name}" IN ({", ".join(repr(str(v)) for v in c.choices)})')
        if c.kind == "bool":
            checks.append(f'"{c.name}" IN (0, 1)')
        if c.minimum is not None:
            checks.append(f'"{c.name}" >= {c.minimum}')
        kind = {"text": "TEXT", "int": "INTEGER", "bool": "INTEGER", "real": "REAL"}[c.kind]
        null = " NOT NULL" if c.required or c.kind == "text" else ""
        return f'"{c.name}" {kind}{null}' + (f" CHECK ({' AND '.join(checks)})" if checks else "")
    key = ", ".join(f'"{k}"' for k in RESULT_KEY_FIELDS)
    return [f"CREATE TABLE IF NOT EXISTS episodes ({', '.join(column(c) for c in COLUMNS)}, "
            "CHECK (success = (outcome = 'success')), CHECK ((collided_with <> '') = (outcome = 'collision')), "
            f"UNIQUE ({key})) STRICT",
            "CREATE TABLE IF NOT EXISTS configs (config_hash TEXT PRIMARY KEY, config_json TEXT NOT NULL) STRICT",
            "CREATE TABLE IF NOT EXISTS rejected (row_json TEXT NOT NULL, reason TEXT NOT NULL, "
            "rejected_at TEXT NOT NULL DEFAULT (datetime('now'))) STRICT"]


class ResultsStore:
    """Episode rows in a SQLite file; ``rows`` holds the valid ones (typed dicts over ``RESULT_FIELDS``, in
    insertion order), ``problems`` the stored rows that failed validation on read (left out, so rerun)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.suffix.lower() == ".csv":
            raise ValueError(f"{self.path}: a ResultsStore is a SQLite file (e.g. results.sqlite); "
                             "bring a CSV in with ResultsStore(...).import_csv(path)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=60.0, isolation_level=None)
        try:
            self._db.execute("PRAGMA busy_timeout = 60000")
            self._db.execute("PRAGMA journal_mode = WAL")
            self._db.execute("PRAGMA synchronous = FULL")
            with self._transaction():
                version = self._db.execute("PRAGMA user_version").fetchone()[0]
                if version not in (0, SCHEMA_VERSION):
                    raise ValueError(f"{self.path}: schema version {version}, this code reads {SCHEMA_VERSION}")
                for statement in _sql_schema():
                    self._db.execute(statement)
                self._db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            stored = [r[1] for r in self._db.execute("PRAGMA table_info(episodes)")]
            if tuple(stored) != RESULT_FIELDS:
                raise ValueError(f"{self.path}: episodes has columns {stored}, expected {list(RESULT_FIELDS)}")
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise ValueError(f"{self.path}: not a results database ({exc})") from exc
        self.reload()

    # -- the drop-in API of the old ResultsCSV
    @staticmethod
    def key(row: Mapping) -> tuple:
        """The row's key: ``RESULT_KEY_FIELDS`` as text (a seed 3 and "3" give one key)."""
        missing = [k for k in RESULT_KEY_FIELDS if row.get(k) in (None, "")]
        if missing:
            raise RowError(f"key fields missing: {missing}")
        return tuple(str(row[k]) for k in RESULT_KEY_FIELDS)

    def done(self) -> set:
        """Keys of the valid stored rows (a bad row's key is not done: it is rerun)."""
        return {self.key(r) for r in self.rows}

    def append(self, row: Mapping, *, config_json: str | None = None) -> dict:
        """Validate ``row`` and store it in one committed transaction; returns the typed row.

        Raises ``RowError`` for a bad row (nothing stored) and ``DuplicateRowError`` when a valid row with the
        same key is stored (by this or another process): duplicates are refused, never counted twice. A
        stored row with the key that fails validation is moved to the ``rejected`` table and replaced.
        ``config_json``: the ``canonical_config`` text, kept in the ``configs`` table (checked against the hash)."""
        clean = validate_row(row)
        if config_json is not None and hashlib.sha256(config_json.encode()).hexdigest()[:16] != clean["config_hash"]:
            raise RowError(f"config_json does not hash to the row's config_hash {clean['config_hash']}")
        where = " AND ".join(f'"{k}" = ?' for k in RESULT_KEY_FIELDS)
        values = [clean[k] for k in RESULT_KEY_FIELDS]
        with self._transaction():
            old = self._db.execute(f"SELECT rowid, * FROM episodes WHERE {where}", values).fetchone()
            if old is not None:
                _, problem = self._check(old)
                if problem is None:
                    raise DuplicateRowError(f"{self.path}: row {old[0]} already holds "
                                            f"{dict(zip(RESULT_KEY_FIELDS, values))}; one episode is one row")
                self._db.execute("INSERT INTO rejected (row_json, reason) VALUES (?, ?)",
                                 (json.dumps(dict(zip(RESULT_FIELDS, old[1:]))), problem.reason))
                self._db.execute("DELETE FROM episodes WHERE rowid = ?", (old[0],))
            self._insert(clean)
            if config_json is not None:
                self._db.execute("INSERT OR IGNORE INTO configs VALUES (?, ?)", (clean["config_hash"], config_json))
        self.rows.append(clean)
        return clean

    # -- what is new
    def reload(self) -> None:
        """Re-read every row (e.g. after other processes appended); bad rows go to ``problems``, logged."""
        self.rows, self.problems = [], []
        for record in self._db.execute("SELECT rowid, * FROM episodes ORDER BY rowid"):
            clean, problem = self._check(record)
            if problem is None:
                self.rows.append(clean)
            else:
                self.problems.append(problem)
                log.warning("%s (left out, will be rerun)", problem)

    def select(self, **criteria) -> list[dict]:
        """Valid rows whose fields match: ``field=value`` or ``field=<collection>`` (e.g. ``seed=range(n)``)."""
        unknown = [k for k in criteria if k not in _BY_NAME]
        if unknown:
            raise ValueError(f"select: unknown fields {unknown}; fields: {list(RESULT_FIELDS)}")
        many = (list, tuple, set, frozenset, range)
        wanted = {k: {str(_parse(_BY_NAME[k], x)) for x in (v if isinstance(v, many) else [v])}
                  for k, v in criteria.items()}
        return [r for r in self.rows if all(str(r[k]) in allowed for k, allowed in wanted.items())]

    def config_json(self, config_hash_: str) -> str | None:
        """The canonical config stored with ``append(..., config_json=...)`` under that hash, if any."""
        found = self._db.execute("SELECT config_json FROM configs WHERE config_hash = ?", (config_hash_,)).fetchone()
        return None if found is None else found[0]

    def export_csv(self, path: str | Path) -> int:
        """Write the valid rows of the file (re-read first: other processes may have appended since this store
        was opened) to a CSV (header ``RESULT_FIELDS``, '' for empty), atomically; returns rows."""
        self.reload()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(RESULT_FIELDS)
            writer.writerows([("" if r[k] is None else r[k]) for k in RESULT_FIELDS] for r in self.rows)
        os.replace(tmp, path)
        return len(self.rows)

    def import_csv(self, path: str | Path, *, config_hash: str | None = None,
                   code_version: str | None = None) -> ImportReport:
        """Import a CSV (the old ``episodes.csv`` or an ``export_csv`` file) in one transaction.

        A line with the wrong number of fields (truncated, shifted), a row that fails validation, a line cut
        off without its line end, a duplicate of an earlier line or of a stored row: each is skipped and
        reported with its line number, never stored. Columns the old format lacks (``config_hash``,
        ``code_version``) take the given values, else ``UNKNOWN`` (such rows never match a task's key)."""
        path, report = Path(path), ImportReport(Path(path))
        with open(path, newline="") as f:
            text = f.read()
        reader = csv.reader(io.StringIO(text))
        header = next(reader, None) or []
        unknown = [h for h in header if h not in _BY_NAME]
        if unknown or len(set(header)) != len(header):
            raise ValueError(f"{path}:1: header has unknown or repeated columns {unknown or header}")
        fill = {}
        for name, given in (("config_hash", config_hash), ("code_version", code_version)):
            if name in header and given is not None:
                raise ValueError(f"{path}: has a {name} column; do not pass {name}=")
            if name not in header:
                fill[name] = given or UNKNOWN
        last_line = text.count("\n") + (0 if text.endswith("\n") else 1)
        seen, stored, good = {}, {self.key(r) for r in self.rows}, []
        while True:
            try:
                fields = next(reader)
            except StopIteration:
                break
            except csv.Error as exc:
                report.problems.append(RowProblem(f"{path}:{reader.line_num}", f"unreadable ({exc})"))
                continue
            where = f"{path}:{reader.line_num}"
            if not fields:
                continue
            try:
                if reader.line_num == last_line and not text.endswith("\n"):
                    raise RowError("no line end: cut off by an interrupted write")
                if len(fields) != len(header):
                    raise RowError(f"{len(fields)} fields, the header has {len(header)} (truncated or shifted)")
                clean = validate_row({**dict(zip(header, fields)), **fill})
                key = self.key(clean)
                if key in seen:
                    raise RowError(f"duplicate of line {seen[key]}")
                if key in stored:
                    raise RowError("duplicate of a stored row")
            except RowError as exc:
                report.problems.append(RowProblem(where, str(exc)))
                continue
            seen[key] = reader.line_num
            good.append(clean)
        with self._transaction():
            for clean in good:
                self._insert(clean)
        self.rows.extend(good)
        report.imported = len(good)
        for problem in report.problems:
            log.warning("%s (not imported)", problem)
        return report

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- internals
    def _transaction(self):
        return write_transaction(self._db)

    def _insert(self, clean: dict) -> None:
        names = ", ".join(f'"{k}"' for k in RESULT_FIELDS)
        self._db.execute(f"INSERT INTO episodes ({names}) VALUES ({', '.join('?' * len(RESULT_FIELDS))})",
                         [clean[k] for k in RESULT_FIELDS])

    def _check(self, record) -> tuple[dict | None, RowProblem | None]:
        """The stored ``(rowid, *fields)`` record validated: (typed row, None) or (None, where and why)."""
        try:
            return validate_row(dict(zip(RESULT_FIELDS, record[1:]))), None
        except RowError as exc:
            return None, RowProblem(f"{self.path}: row {record[0]}", str(exc))

    def __repr__(self) -> str:
        return f"ResultsStore({str(self.path)!r}: {len(self.rows)} rows, {len(self.problems)} problems)"
