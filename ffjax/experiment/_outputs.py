"""The files every experiment command writes (parent folders are created): --json / --csv files, and the
results folder ``<out>``: ``results.sqlite`` (the ``ResultsStore``) with its CSV export ``episodes.csv``."""
from __future__ import annotations

import csv
import json
from pathlib import Path

from ._results import ResultsStore

STORE_NAME, EXPORT_NAME = "results.sqlite", "episodes.csv"


def open_results(out: Path | str) -> ResultsStore:
    """The store ``<out>/results.sqlite``. A folder with only an ``<out>/episodes.csv`` has it imported once
    (its bad lines are reported with their line numbers and skipped):

    * an export of the store (it has the ``config_hash`` and ``code_version`` columns, e.g. the rows committed
      under ``results/paper/``): its rows keep their keys, so they count as done for the code that made them,
      and a file without bad lines stays where it is (the next export rewrites it with the same rows plus the
      new ones);
    * an old-format file (the append-only CSV before the store): its rows carry ``config_hash`` /
      ``code_version`` "unknown", so they are kept (and exported) but never count as done or as a result of
      this code.

    A file that is not kept in place is kept as ``episodes.csv.imported`` beside the clean export."""
    out = Path(out)
    csv_file = out / EXPORT_NAME
    fresh = not (out / STORE_NAME).exists()
    store = ResultsStore(out / STORE_NAME)
    if fresh and csv_file.exists():
        with open(csv_file, newline="") as f:
            header = next(csv.reader(f), [])
        report = store.import_csv(csv_file)
        export = {"config_hash", "code_version"} <= set(header)
        print(f"note: imported {'the rows of ' + str(csv_file) if export else 'the old results file'} once: {report}")
        if not export or report.problems:     # what was read stays beside the clean export
            csv_file.replace(csv_file.with_name(EXPORT_NAME + ".imported"))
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
