"""``plan(problem)``: ground + solve in one call, with both phases timed."""
from __future__ import annotations

import dataclasses
import time

from ffjax.search._ground import ground
from ffjax.search._model import Problem
from ffjax.search._search import SearchResult, solve

__all__ = ["plan"]


def plan(problem: Problem, **solve_kw) -> SearchResult:
    """Ground ``problem`` and ``solve`` it (keywords as for ``solve``); ``times`` has ``ground`` and ``search``."""
    t0 = time.perf_counter()
    task = ground(problem)
    t_ground = time.perf_counter() - t0
    result = solve(task, **solve_kw)
    return dataclasses.replace(result, times={"ground": t_ground, **result.times})
