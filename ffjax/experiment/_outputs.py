"""The files every experiment command writes (parent folders are created): --json / --csv files, and the
results folder ``<out>``: ``results.sqlite`` (the ``ResultsStore``) with its CSV export ``episodes.csv``."""
from __future__ import annotations

import csv
import json
from pathlib import Path

from ._results import ResultsStore

STORE_NAME, EXPORT_NAME = "results.sqlite", "episodes.csv"


def open_results(out: Path | str) -> ResultsStore:
    """The store ``<out>/results.sqlite``. A folder with only an old-format ``<out>/episodes.csv`` (written by
    the append-only CSV before the store) has it imported once: its bad lines are reported with their line
    numbers and skipped; its rows carry ``config_hash``/``code_version`` "unknown", so they are kept (and
    exported) but never count as done or as a result of this code. The old file is kept as
    ``episodes.csv.imported``."""
    out = Path(out)
    legacy = out / EXPORT_NAME
    fresh = not (out / STORE_NAME).exists()
    store = ResultsStore(out / STORE_NAME)
    if fresh and legacy.exists():
        report = store.import_csv(legacy)
        print(f"note: imported the old results file once: {report}")
        legacy.replace(legacy.with_name(EXPORT_NAME + ".imported"))
        export_results(store, out)
    return store


def export_results(store: ResultsStore, out: Path | str) -> Path:
    """``<out>/episodes.csv``: every valid row of ``store``, written atomically (readers never see half)."""
    path = Path(out) / EXPORT_NAME
    store.export_csv(path)
    return path


def write_json(path: Path | str, data: dict) -> None:
    """``data`` as indented JSON at ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2))


def write_csv(path: Path | str, rows: list[dict], fieldnames: list[str] | None = None) -> None:
    """``rows`` as CSV at ``path``; the columns are ``fieldnames`` (default: the first row's keys)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fieldnames if fieldnames is not None else list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
