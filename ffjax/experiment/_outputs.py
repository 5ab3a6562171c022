"""The --json / --csv files every experiment script writes (parent folders are created)."""
from __future__ import annotations

import csv
import json
from pathlib import Path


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
