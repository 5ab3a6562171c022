"""How a set of episodes was driven, from their rows: the driving-quality columns summarised.

Rows of older runs lack the optional columns (``hard_braking``, ``decision_switches``, ``latency_max_ms``:
see ``_results.COLUMNS``); a summary is taken over the rows that carry its column, and is None when none
does (tables render it as "—").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DrivingMetrics", "driving_metrics", "MISSING"]

MISSING = "—"                     # how tables render a summary no row carries the column for


@dataclass(frozen=True)
class DrivingMetrics:
    """Summaries over ``n`` episodes (None: no row has the column).

    ``hard_braking_share``: share with a fallback or emergency cycle; ``median_switches``: median decision
    switches per episode; ``median_max_dec`` (m/s²), ``median_max_lon_jerk`` / ``median_max_lat_jerk``
    (m/s³): medians of the episodes' maxima; ``latency_max_ms``: the worst cycle of all episodes;
    ``median_latency_p95_ms``: median of the episodes' 95th-percentile cycle latency."""

    n: int
    hard_braking_share: float | None
    median_switches: float | None
    median_max_dec: float | None
    median_max_lon_jerk: float | None
    median_max_lat_jerk: float | None
    latency_max_ms: float | None
    median_latency_p95_ms: float | None


def _values(rows: list[dict], key: str) -> list[float]:
    return [float(r[key]) for r in rows if r.get(key) not in (None, "")]


def _median(rows: list[dict], key: str) -> float | None:
    values = _values(rows, key)
    return float(np.median(values)) if values else None


def driving_metrics(rows: list[dict]) -> DrivingMetrics:
    """The ``DrivingMetrics`` of ``rows`` (results rows, typed or CSV text)."""
    hard, latency = _values(rows, "hard_braking"), _values(rows, "latency_max_ms")
    return DrivingMetrics(
        n=len(rows), hard_braking_share=float(np.mean(hard)) if hard else None,
        median_switches=_median(rows, "decision_switches"), median_max_dec=_median(rows, "max_dec"),
        median_max_lon_jerk=_median(rows, "max_lon_jerk"), median_max_lat_jerk=_median(rows, "max_lat_jerk"),
        latency_max_ms=max(latency) if latency else None,
        median_latency_p95_ms=_median(rows, "latency_p95_ms"))


def fmt(value: float | None, spec: str) -> str:
    """``value`` formatted with ``spec`` (e.g. ``".0%"``), or ``MISSING``."""
    return MISSING if value is None else format(value, spec)
