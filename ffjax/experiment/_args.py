"""What the experiment commands share on their command lines: checked argument types, overrides checked
against the config before any episode runs, and the exit status of a run whose tasks failed.

Policy (one place for every command): a bad argument is an argparse error (exit 2) that names the allowed
range; an override key the config does not have lists the valid keys; a bad override value reports the
config's own ``ValueError`` once (exit 2), before any task runs. After a run, any failed task makes the
command exit 1 (``fail_on_tasks``): when every task failed no table is printed, only the count and the
first error; when some failed, the tables of the rows that were written are printed first.
"""
from __future__ import annotations

import argparse
import json
import math

from ._executors import EXECUTORS
from ._rows import resolve_config


def int_at_least(low: int, high: int | None = None):
    """An argparse ``type``: an integer in [low, high] (no upper bound when ``high`` is None)."""
    allowed = f">= {low}" if high is None else f"in [{low}, {high}]"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer {allowed}, got {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected an integer {allowed}, got {value}")
        return value

    parse.__name__ = f"integer {allowed}"
    return parse


def number_above(low: float):
    """An argparse ``type``: a finite number > ``low``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number > {low}, got {text!r}") from None
        if not (math.isfinite(value) and value > low):
            raise argparse.ArgumentTypeError(f"expected a finite number > {low}, got {text}")
        return value

    parse.__name__ = f"number > {low}"
    return parse


def check_points(parser: argparse.ArgumentParser, planner, points, flag: str) -> None:
    """Resolve every (name, overrides) point's config now; a bad key or value is ``parser.error`` (exit 2),
    naming the point, the flag and the config's own message (which lists the valid keys)."""
    for name, params in points:
        try:
            resolve_config(planner, params)
        except (ValueError, TypeError) as exc:
            parser.error(f"{flag} {name}: {exc}")


def fail_on_tasks(report, total: int, prog: str) -> None:
    """Exit 1 (``SystemExit`` with the message) when any of ``total`` tasks failed; else return."""
    if not report.failed:
        return
    task, error = report.failed[0]
    every = "all" if len(report.failed) == total else f"{len(report.failed)} of"
    raise SystemExit(f"{prog}: {every} {total} tasks failed (not stored: a rerun retries them); first error, "
                     f"{task.point} {task.scenario} seed {task.seed}: {error}")


def add_executor_arguments(parser: argparse.ArgumentParser, *, workers: int | None = None) -> None:
    """``--executor``, ``--workers`` (default ``workers``; None = all cores), ``--threads`` and ``--address``:
    how a command that runs many episodes spreads them (sweep, ablate, soak)."""
    parser.add_argument("--executor", default="local", choices=EXECUTORS)
    parser.add_argument("--workers", type=int_at_least(1), default=workers,
                        help="worker processes" + (" (default: all cores)" if workers is None else ""))
    parser.add_argument("--threads", type=int_at_least(1), default=1, help="threads per worker process")
    parser.add_argument("--address", default=None, help="Ray cluster address (default: a local instance)")


def parse_overrides(items: list[str]) -> dict:
    """``["search.heuristic=route", "commit=false"]`` -> ``{"search.heuristic": "route", "commit": False}``."""
    params = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        try:
            params[key] = json.loads(value)
        except json.JSONDecodeError:
            params[key] = value
    return params
