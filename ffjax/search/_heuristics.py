"""Delete-relaxation heuristics: h_max, h_add, h_FF (cost-sensitive relaxed plans) and helpful actions.

All three come from one generalised Dijkstra over facts and numeric conditions [Bonet & Geffner 2001]:
a fact costs 0 if true in the state, else the cheapest ``cost(a) + agg(pre(a))`` over its achievers, with
``agg = max`` (h_max, admissible) or ``sum`` (h_add). h_FF extracts a relaxed plan from the h_add best
supporters and sums its action costs [Keyder & Geffner 2008]; helpful actions are the applicable actions
that add a subgoal of that relaxed plan [Hoffmann & Nebel 2001].

Numeric conditions ``sum(c*v) + k >= 0`` (Metric-FF restriction: linear, constant effects) are extra
nodes. The relaxation ignores delete effects, negative preconditions and value-decreasing effects: an
achiever is an action whose increase/decrease effects raise the condition's left side by ``contrib > 0``
per application, repeatable without limit; an ``assign`` counts once, other variables at their state
values. A condition with deficit ``d`` then costs, via achiever ``a``:
``agg(pre(a)) + ceil(d / contrib_a) * cost(a)`` for h_add/h_FF, and ``min agg(pre) + d * min_a(cost_a /
contrib_a)`` for h_max (still admissible). An infinite value proves a dead end.
"""
from __future__ import annotations

import math
from heapq import heapify, heappop, heappush
from typing import Literal

from ffjax.search._task import EPS, Operator, State, Task, iter_bits

__all__ = ["HEURISTICS", "Heuristic", "make_heuristic"]

INF = math.inf
HeuristicName = Literal["ff", "add", "max", "blind"]
HEURISTICS = ("ff", "add", "max", "blind")


def _contributions(task: Task) -> list[list[tuple[int, float, bool]]]:
    """Per operator: ``(condition, contribution per application, is_assign)`` for conditions it can raise."""
    out: list[list[tuple[int, float, bool]]] = [[] for _ in task.operators]
    for o, op in enumerate(task.operators):
        for c, cond in enumerate(task.conditions):
            coef = dict(cond.coefs)
            inc = sum(coef.get(v, 0.0) * val for v, is_assign, val in op.num_eff if not is_assign)
            assigns = [(v, val) for v, is_assign, val in op.num_eff if is_assign and v in coef]
            if assigns:
                out[o].append((c, 0.0, True))
            elif inc > EPS:
                out[o].append((c, inc, False))
    return out


class Heuristic:
    """A relaxation heuristic over ``task``; ``value(state)`` is h, ``value_and_helpful`` adds helpful actions."""

    def __init__(self, task: Task, name: HeuristicName):
        if name not in HEURISTICS:
            raise ValueError(f"heuristic must be one of {HEURISTICS}, got {name!r}")
        self.task, self.name = task, name
        nf, ops = len(task.facts), task.operators
        self.n_facts, self.n_nodes = nf, nf + len(task.conditions)
        self.pre_nodes = [list(iter_bits(op.pre)) + [nf + c for c in op.pre_num] for op in ops]
        self.pre_count = [len(p) for p in self.pre_nodes]
        self.pre_of: list[list[int]] = [[] for _ in range(self.n_nodes)]
        for o, pre in enumerate(self.pre_nodes):
            for v in pre:
                self.pre_of[v].append(o)
        self.add_of = [list(iter_bits(op.add)) for op in ops]
        self.cost = [op.cost for op in ops]
        self.free_ops = [o for o, n in enumerate(self.pre_count) if n == 0]
        self.contrib = _contributions(task)
        self.adders: list[list[int]] = [[] for _ in range(self.n_nodes)]
        for o, adds in enumerate(self.add_of):
            for v in adds:
                self.adders[v].append(o)
            for c, _, _ in self.contrib[o]:
                self.adders[nf + c].append(o)
        self.min_ratio = [min((self.cost[o] / k for o in self.adders[nf + c] for cc, k, a in self.contrib[o]
                               if cc == c and not a), default=0.0) for c in range(len(task.conditions))]
        self.goal_nodes = list(iter_bits(task.goal_pos)) + [nf + c for c in task.goal_num]

    # ------------------------------------------------------------------ the shared Dijkstra
    def _deficits(self, values: tuple[float, ...]) -> list[float]:
        """Per condition: 0 if it holds in ``values``, else how much its left side must rise."""
        out = []
        for cond in self.task.conditions:
            s = cond.slack(values)
            out.append(0.0 if (s > EPS if cond.strict else s >= -EPS) else -s + (EPS if cond.strict else 0.0))
        return out

    def _numeric_push(self, o: int, a: float, ctx: tuple) -> None:
        """Operator ``o`` fired at precondition cost ``a``: offer it for the numeric conditions it raises."""
        dist, sup, mult, heap, deficits, values = ctx
        nf, cost = self.n_facts, self.cost[o]
        for c, k, is_assign in self.contrib[o]:
            d = deficits[c]
            if d <= 0.0:
                continue
            if is_assign:
                if not self._assign_achieves(o, c, values):
                    continue
                n, val = 1.0, a + cost
            elif self.name == "max":
                n, val = 1.0, a + d * self.min_ratio[c]
            else:
                n = float(math.ceil(d / k - 1e-9))
                val = a + n * cost
            if val < dist[nf + c]:
                dist[nf + c], sup[nf + c], mult[nf + c] = val, o, n
                heappush(heap, (val, nf + c))

    def _assign_achieves(self, o: int, c: int, values: tuple[float, ...]) -> bool:
        vals = list(values)
        for v, is_assign, val in self.task.operators[o].num_eff:
            if is_assign:
                vals[v] = val
        return self.task.conditions[c].holds(tuple(vals))

    def explore(self, state: State) -> tuple[list[float], list[int], list[float], list[int], list[float]]:
        """Relaxed costs of all nodes (stops once every goal node is final): ``dist, sup, mult, unsat, acc``."""
        facts, values = state
        use_max = self.name == "max"
        dist, sup, mult = [INF] * self.n_nodes, [-1] * self.n_nodes, [1.0] * self.n_nodes
        heap = []
        for f in iter_bits(facts):
            dist[f] = 0.0
            heap.append((0.0, f))
        deficits = self._deficits(values) if self.task.conditions else []
        for c, d in enumerate(deficits):
            if d <= 0.0:
                dist[self.n_facts + c] = 0.0
                heap.append((0.0, self.n_facts + c))
        unsat, acc, cost, add_of = list(self.pre_count), [0.0] * len(self.cost), self.cost, self.add_of
        ctx = (dist, sup, mult, heap, deficits, values)
        for o in self.free_ops:
            for g in add_of[o]:
                if cost[o] < dist[g]:
                    dist[g], sup[g] = cost[o], o
                    heap.append((cost[o], g))
            if self.contrib[o]:
                self._numeric_push(o, 0.0, ctx)
        heapify(heap)
        is_goal = set(self.goal_nodes)
        remaining, closed = len(is_goal), bytearray(self.n_nodes)
        pre_of, contrib = self.pre_of, self.contrib
        while heap and remaining:
            d, v = heappop(heap)
            if closed[v]:
                continue
            closed[v] = 1
            if v in is_goal:
                remaining -= 1
            for o in pre_of[v]:
                a = d if use_max else acc[o] + d
                acc[o] = a
                unsat[o] -= 1
                if unsat[o] == 0:
                    val = a + cost[o]
                    for g in add_of[o]:
                        if val < dist[g]:
                            dist[g], sup[g] = val, o
                            heappush(heap, (val, g))
                    if contrib[o]:
                        self._numeric_push(o, a, ctx)
        return dist, sup, mult, unsat, acc

    # ------------------------------------------------------------------ public evaluation
    def value(self, state: State) -> float:
        """h(state); ``inf`` marks a dead end (for ``blind``: 0, or ``inf`` never)."""
        return self.value_and_helpful(state, helpful=False)[0]

    def value_and_helpful(self, state: State, *, helpful: bool = True) -> tuple[float, list[Operator]]:
        """h(state) and, if asked, the helpful actions (applicable, adding a relaxed-plan subgoal)."""
        task = self.task
        if self.name == "blind":
            h = 0.0 if task.is_goal(state) else min(self.cost, default=0.0)
            return h, (list(task.applicable(state)) if helpful else [])
        dist, sup, mult, _, _ = self.explore(state)
        goal = [dist[g] for g in self.goal_nodes]
        if any(x == INF for x in goal):
            return INF, []
        if self.name != "ff":
            h = (max(goal, default=0.0) if self.name == "max" else sum(goal))
            return h, (self._helpful(state, self._relaxed_plan(dist, sup, mult)[1]) if helpful else [])
        h, marked = self._relaxed_plan(dist, sup, mult)
        return h, (self._helpful(state, marked) if helpful else [])

    def _relaxed_plan(self, dist: list[float], sup: list[int], mult: list[float]) -> tuple[float, set[int]]:
        """Backchain from the goals through best supporters: (sum of action costs, subgoal nodes)."""
        chosen: dict[int, float] = {}
        marked = {g for g in self.goal_nodes if dist[g] > 0.0}
        stack = list(marked)
        while stack:
            v = stack.pop()
            o = sup[v]
            first = o not in chosen
            chosen[o] = max(chosen.get(o, 0.0), mult[v])
            if first:
                for p in self.pre_nodes[o]:
                    if dist[p] > 0.0 and p not in marked:
                        marked.add(p)
                        stack.append(p)
        return sum(self.cost[o] * m for o, m in chosen.items()), marked

    def _helpful(self, state: State, marked: set[int]) -> list[Operator]:
        facts, values = state
        ops, conds = self.task.operators, self.task.conditions
        out = {o for v in marked for o in self.adders[v]
               if facts & ops[o].pre == ops[o].pre and not facts & ops[o].neg
               and all(conds[c].holds(values) for c in ops[o].pre_num)}
        return [ops[o] for o in sorted(out)]


def make_heuristic(task: Task, name: HeuristicName = "ff") -> Heuristic:
    """Build the named heuristic (``"ff" | "add" | "max" | "blind"``) for ``task``."""
    return Heuristic(task, name)
