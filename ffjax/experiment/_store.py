"""The results store: an append-only, resumable CSV of episode rows keyed by ``KEY_FIELDS``.

Rows are appended and flushed one by one, so an interrupted run loses nothing and a rerun skips what is
already there.
"""
from __future__ import annotations

import csv
import os
from pathlib import Path

KEY_FIELDS = ("planner", "predictor", "map", "scenario", "point", "seed")
ROW_FIELDS = KEY_FIELDS + (
    "outcome", "success", "time", "opm_class", "max_acc", "max_dec", "max_lat_acc", "max_lon_jerk",
    "max_lat_jerk", "jerk_integral", "cycles", "latency_mean_ms", "latency_p95_ms", "fallback_cycles",
    "max_level", "overtook", "waited_for_obstacle2", "collided_with", "ego_speed")


class ResultsCSV:
    """An append-only CSV of rows keyed by ``KEY_FIELDS``; knows which keys are done."""

    def __init__(self, path: Path, fields=ROW_FIELDS):
        self.path = Path(path)
        self.fields = tuple(fields)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict] = []
        if self.path.exists():
            self._drop_partial_line()
            with open(self.path, newline="") as f:
                self.rows = [r for r in csv.DictReader(f)
                             if all(r.get(k) not in (None, "") for k in KEY_FIELDS + ("outcome",))]

    def _drop_partial_line(self) -> None:
        """A run killed mid-write leaves a line without its newline: cut it (it will be rerun)."""
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            self.path.write_bytes(data[: data.rfind(b"\n") + 1])

    @staticmethod
    def key(row: dict) -> tuple:
        return tuple(str(row[k]) for k in KEY_FIELDS)

    def done(self) -> set:
        return {self.key(r) for r in self.rows}

    def append(self, row: dict) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.fields)
            if new:
                writer.writeheader()
            writer.writerow({k: row.get(k, "") for k in self.fields})
            f.flush()
            os.fsync(f.fileno())
        self.rows.append({k: str(row.get(k, "")) for k in self.fields})
