"""Heuristic search on a grounded ``Task``: weighted A*, A*, greedy best-first and FF's enforced hill-climbing.

One best-first loop serves A* (``weight=1``), weighted A* (``f = g + w*h``) and GBFS (``f = h``), with real
action costs, lazy duplicate detection and re-opening, and the goal test at expansion (so A* with an
admissible heuristic, e.g. ``"max"`` or ``"blind"``, returns a cost-optimal plan). EHC breadth-first
searches the helpful successors for a strictly better state and commits to it; when it gets stuck it
falls back to weighted A* from the initial state, as FF does.
"""
from __future__ import annotations

import itertools
import logging
import math
import time
from collections import deque
from dataclasses import dataclass, field, replace
from heapq import heappop, heappush
from typing import Literal, TypeGuard

from ffjax.search._heuristics import HEURISTICS, Heuristic, HeuristicName, make_heuristic
from ffjax.search._task import Operator, State, Task

__all__ = ["ALGORITHMS", "SearchResult", "solve"]

log = logging.getLogger(__name__)
INF = math.inf
Status = Literal["solved", "unsolvable", "budget"]
ALGORITHMS = ("wastar", "astar", "gbfs", "ehc")
#: Above this largest action cost the search runs on costs scaled by a power of two (see ``_cost_scale``).
COST_SCALE_ABOVE = 2.0 ** 64


@dataclass(frozen=True, kw_only=True)
class SearchResult:
    """Outcome of a search. ``plan`` is ``((action, args), ...)``; ``times`` holds seconds per phase."""

    status: Status
    plan: tuple[tuple[str, tuple[str, ...]], ...] = ()
    cost: float = INF
    expansions: int = 0
    generated: int = 0
    evaluations: int = 0
    times: dict[str, float] = field(default_factory=dict)
    algorithm: str = "wastar"
    heuristic: str = "ff"
    weight: float = 1.0
    initial_h: float = INF

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def time_ground(self) -> float:
        return self.times.get("ground", 0.0)

    @property
    def time_search(self) -> float:
        return self.times.get("search", 0.0)


class _BudgetExceeded(Exception):
    pass


class _Counters:
    def __init__(self, max_expansions: int, time_limit: float | None):
        self.expansions = self.generated = self.evaluations = 0
        self.max_expansions = max_expansions
        self.deadline = None if time_limit is None else time.perf_counter() + time_limit

    def expand(self) -> None:
        self.expansions += 1
        if self.expansions > self.max_expansions or (
                self.deadline is not None and time.perf_counter() > self.deadline):
            raise _BudgetExceeded


class _Evaluator:
    """Caches h per state and counts evaluations."""

    def __init__(self, heuristic: Heuristic, counters: _Counters):
        self.heuristic, self.counters = heuristic, counters
        self.cache: dict[State, float] = {}

    def __call__(self, state: State) -> float:
        h = self.cache.get(state)
        if h is None:
            self.counters.evaluations += 1
            h = self.cache[state] = self.heuristic.value(state)
        return h

    def with_helpful(self, state: State) -> tuple[float, list[Operator]]:
        self.counters.evaluations += 1
        h, helpful = self.heuristic.value_and_helpful(state)
        self.cache[state] = h
        return h, helpful


def _extract(parent: dict, state: State) -> list[Operator]:
    ops = []
    while parent[state] is not None:
        state, op = parent[state]
        ops.append(op)
    return ops[::-1]


def _best_first(task: Task, h: _Evaluator, counters: _Counters, *, weight: float,
                greedy: bool) -> list[Operator] | None:
    """Best-first search from ``task.init``; ``None`` when the reachable space is exhausted."""
    init = task.init
    h0 = h(init)
    if h0 == INF:
        return None
    tie = itertools.count()
    open_list = [(h0 if greedy else weight * h0, h0, next(tie), 0.0, init)]
    best_g: dict[State, float] = {init: 0.0}
    parent: dict[State, tuple[State, Operator] | None] = {init: None}
    while open_list:
        _, _, _, g, state = heappop(open_list)
        if g > best_g[state]:
            continue
        if task.is_goal(state):
            return _extract(parent, state)
        counters.expand()
        for op in task.applicable(state):
            succ, g2 = op.apply(state), g + op.cost
            old = best_g.get(succ)
            if old is not None and g2 >= old:
                continue
            hs = h(succ)
            counters.generated += 1
            if hs == INF:
                continue
            best_g[succ], parent[succ] = g2, (state, op)
            heappush(open_list, (hs if greedy else g2 + weight * hs, hs, next(tie), g2, succ))
    return None


def _improve(task: Task, h: _Evaluator, counters: _Counters, start: tuple[State, float, list[Operator]]):
    """Breadth-first over helpful successors until a state with strictly smaller h (or a goal)."""
    state, h_start, helpful = start
    queue: deque[tuple[State, list[Operator], tuple[Operator, ...]]] = deque([(state, helpful, ())])
    seen = {state}
    while queue:
        node, node_helpful, path = queue.popleft()
        counters.expand()
        for op in node_helpful:
            succ = op.apply(node)
            if succ in seen:
                continue
            seen.add(succ)
            counters.generated += 1
            hs, succ_helpful = h.with_helpful(succ)
            if hs == INF:
                continue
            if task.is_goal(succ) or hs < h_start:
                return (succ, hs, succ_helpful), path + (op,)
            queue.append((succ, succ_helpful, path + (op,)))
    return None


def _ehc(task: Task, h: _Evaluator, counters: _Counters) -> list[Operator] | None:
    """Enforced hill-climbing with helpful actions; ``None`` when stuck (or a dead end at the start)."""
    h0, helpful = h.with_helpful(task.init)
    if h0 == INF:
        return None
    current, plan = (task.init, h0, helpful), []
    while not task.is_goal(current[0]):
        step = _improve(task, h, counters, current)
        if step is None:
            return None
        current, ops = step
        plan += ops
    return plan


def _is_heuristic_name(name: str) -> TypeGuard[HeuristicName]:
    return name in HEURISTICS


def _check_args(algorithm: str, heuristic: str, weight: float, max_expansions: int) -> HeuristicName:
    """Raise ValueError for a bad argument; return ``heuristic`` as a checked name."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    if not _is_heuristic_name(heuristic):
        raise ValueError(f"heuristic must be one of {HEURISTICS}, got {heuristic!r}")
    if not (weight >= 1.0 and math.isfinite(weight)):
        raise ValueError(f"weight must be a finite number >= 1, got {weight!r}")
    if max_expansions < 1:
        raise ValueError(f"max_expansions must be >= 1, got {max_expansions!r}")
    return heuristic


def solve(task: Task, *, algorithm: str = "wastar", heuristic: str = "ff", weight: float = 1.0,
          max_expansions: int = 1_000_000, time_limit: float | None = None) -> SearchResult:
    """Search ``task`` for a plan. Never raises for unsolvable tasks or exhausted budgets.

    ``algorithm``: ``"wastar"`` (f = g + weight*h), ``"astar"`` (weight 1), ``"gbfs"`` (f = h) or ``"ehc"``
    (enforced hill-climbing with helpful actions, falling back to ``"wastar"`` with ``weight``).
    ``heuristic``: ``"ff" | "add" | "max" | "blind"``; ``"astar"`` with ``"max"`` or ``"blind"`` is optimal.
    ``time_limit`` is in seconds of wall time.
    """
    heuristic_name = _check_args(algorithm, heuristic, weight, max_expansions)
    t0 = time.perf_counter()
    original, scale = task, _cost_scale(task)
    if scale != 1.0:
        task = _scaled(task, scale)
    counters = _Counters(max_expansions, time_limit)
    h = _Evaluator(make_heuristic(task, heuristic_name), counters)
    times: dict[str, float] = {}
    status: Status = "unsolvable"
    plan: list[Operator] | None = None
    try:
        if algorithm == "ehc":
            plan = _ehc(task, h, counters)
            times["ehc"] = time.perf_counter() - t0
            if plan is None and h(task.init) < INF:
                log.debug("EHC stuck after %d expansions; falling back to weighted A*", counters.expansions)
                plan = _best_first(task, h, counters, weight=weight, greedy=False)
        else:
            plan = _best_first(task, h, counters, weight=1.0 if algorithm == "astar" else weight,
                               greedy=algorithm == "gbfs")
        status = "solved" if plan is not None else "unsolvable"
    except _BudgetExceeded:
        status = "budget"
    times["search"] = time.perf_counter() - t0
    plan = plan if status == "solved" else None
    if plan is not None and scale != 1.0:
        index = {id(op): i for i, op in enumerate(task.operators)}
        plan = [original.operators[index[id(op)]] for op in plan]
    return SearchResult(status=status, plan=tuple((op.name, op.args) for op in plan or ()),
                        cost=sum(op.cost for op in plan) if plan is not None else INF,
                        expansions=counters.expansions, generated=counters.generated,
                        evaluations=counters.evaluations, times=times, algorithm=algorithm, heuristic=heuristic,
                        weight=weight, initial_h=h.cache.get(task.init, INF) / scale)


def _cost_scale(task: Task) -> float:
    """A power of two that brings the largest action cost to about 1 when it exceeds ``COST_SCALE_ABOVE``.

    Sums of costs near 1e308 (g + w*h, h_add's precondition sums) overflow to inf, which the search reads
    as a dead end. Scaling every cost by the same power of two is exact, so it changes no ordering, and
    tasks with ordinary costs are searched unscaled."""
    largest = max((op.cost for op in task.operators if math.isfinite(op.cost)), default=0.0)
    if largest <= COST_SCALE_ABOVE:
        return 1.0
    return math.ldexp(1.0, -math.frexp(largest)[1])


def _scaled(task: Task, scale: float) -> Task:
    """``task`` with every operator cost multiplied by ``scale`` (same facts, conditions, init and goal)."""
    return replace(task, operators=tuple(op._replace(cost=op.cost * scale) for op in task.operators),
                   _by_first_pre={})
