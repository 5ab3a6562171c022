"""Plan validation: apply every action and check its preconditions and, at the end, the goal.

On a ``Problem`` this interprets the *lifted* domain directly (substitution, ``forall`` over typed
objects, numeric expressions; all effects read the state before the action), so it is an independent
check of the grounder. On a ``Task`` it applies the ground operators.
"""
from __future__ import annotations

import math
from itertools import product
from typing import Iterable, Mapping

from ffjax.search._model import (
    Add,
    And,
    Atom,
    Condition,
    Del,
    Expr,
    Forall,
    ForallEffect,
    FTerm,
    Not,
    Num,
    NumEffect,
    Problem,
)
from ffjax.search._task import Task
from ffjax.search._write import condition_text

__all__ = ["validate_plan"]

PlanStep = tuple[str, tuple[str, ...]]
_CMP = {"<": lambda a, b: a < b - 1e-9, "<=": lambda a, b: a <= b + 1e-9, ">": lambda a, b: a > b + 1e-9,
        ">=": lambda a, b: a >= b - 1e-9, "=": lambda a, b: abs(a - b) <= 1e-9}


class _Lifted:
    def __init__(self, problem: Problem):
        self.problem = problem
        dom = problem.domain
        self.objs = {t: [o for o, ot in problem.objects.items() if dom.is_subtype(ot, t)] for t in (*dom.types,
                                                                                                       "object")}

    def value(self, expr: Expr, env: Mapping[str, str], nums: Mapping[tuple, float]) -> float | None:
        if isinstance(expr, Num):
            return expr.value
        if isinstance(expr, FTerm):
            return nums.get((expr.name,) + tuple(env.get(a, a) for a in expr.args))
        left, right = self.value(expr.left, env, nums), self.value(expr.right, env, nums)
        if left is None or right is None or (expr.op == "/" and right == 0):
            return None
        if expr.op == "+":
            return left + right
        if expr.op == "-":
            return left - right
        return left * right if expr.op == "*" else left / right

    def holds(self, cond: Condition, env: Mapping[str, str], facts: frozenset, nums: Mapping) -> bool:
        if isinstance(cond, Atom):
            return (cond.pred,) + tuple(env.get(a, a) for a in cond.args) in facts
        if isinstance(cond, Not):
            return not self.holds(cond.cond, env, facts, nums)
        if isinstance(cond, And):
            return all(self.holds(p, env, facts, nums) for p in cond.parts)
        if isinstance(cond, Forall):
            return all(self.holds(cond.body, {**env, **dict(zip([v for v, _ in cond.params], combo))}, facts, nums)
                       for combo in product(*(self.objs[t] for _, t in cond.params)))
        left, right = self.value(cond.left, env, nums), self.value(cond.right, env, nums)
        return left is not None and right is not None and _CMP[cond.op](left, right)

    def effects(self, effects, env, facts, nums, out: tuple[set, set, list]) -> bool:
        adds, dels, updates = out
        for eff in effects:
            if isinstance(eff, (Add, Del)):
                fact = (eff.atom.pred,) + tuple(env.get(a, a) for a in eff.atom.args)
                (adds if isinstance(eff, Add) else dels).add(fact)
            elif isinstance(eff, NumEffect):
                term = (eff.term.name,) + tuple(env.get(a, a) for a in eff.term.args)
                val, old = self.value(eff.expr, env, nums), nums.get(term)
                if val is None:
                    return False
                if eff.op == "assign":
                    updates.append((term, val))
                elif old is None:       # increase / decrease of an undefined fluent
                    return False
                else:
                    updates.append((term, old + (val if eff.op == "increase" else -val)))
            elif isinstance(eff, ForallEffect):
                for combo in product(*(self.objs[t] for _, t in eff.params)):
                    inner = {**env, **dict(zip([v for v, _ in eff.params], combo))}
                    if not self.effects(eff.effects, inner, facts, nums, out):
                        return False
        return True


def _first_failure(lifted: _Lifted, cond: Condition, env, facts, nums) -> str:
    parts = cond.parts if isinstance(cond, And) else (cond,)
    for part in parts:
        if not lifted.holds(part, env, facts, nums):
            return condition_text(part) + " with " + ", ".join(f"{k}={v}" for k, v in env.items())
    return condition_text(cond)


def _validate_lifted(problem: Problem, plan: list[PlanStep]) -> tuple[bool, float, str]:
    lifted, dom = _Lifted(problem), problem.domain
    facts, nums = problem.init, dict(problem.numeric)
    start = lifted.value(problem.metric, {}, nums) if problem.metric is not None else 0.0
    for i, (name, args) in enumerate(plan):
        acts = [a for a in dom.actions if a.name == name]
        if not acts or len(acts[0].params) != len(args):
            return False, math.inf, f"step {i}: no action ({name} {' '.join(args)}) with {len(args)} argument(s)"
        act = acts[0]
        for (var, typ), obj in zip(act.params, args):
            if obj not in problem.objects or not dom.is_subtype(problem.objects[obj], typ):
                return False, math.inf, f"step {i}: argument {obj!r} of ({name} ...) is not a {typ}"
        env = {v: o for (v, _), o in zip(act.params, args)}
        if not lifted.holds(act.pre, env, facts, nums):
            why = _first_failure(lifted, act.pre, env, facts, nums)
            return False, math.inf, f"step {i}: ({name} {' '.join(args)}) precondition {why} is false"
        out: tuple[set, set, list] = (set(), set(), [])
        if not lifted.effects(act.effects, env, facts, nums, out):
            return False, math.inf, f"step {i}: ({name} {' '.join(args)}) reads an undefined numeric value"
        facts = (facts - out[1]) | out[0]
        nums.update(out[2])
    if not lifted.holds(problem.goal, {}, facts, nums):
        return False, math.inf, f"goal {_first_failure(lifted, problem.goal, {}, facts, nums)} is false at the end"
    end = lifted.value(problem.metric, {}, nums) if problem.metric is not None else float(len(plan))
    if end is None or start is None:
        return False, math.inf, "the metric is undefined"
    return True, end - start, f"valid plan of {len(plan)} step(s), cost {end - start:.6f}"


def _validate_ground(task: Task, plan: list[PlanStep]) -> tuple[bool, float, str]:
    state, cost = task.init, 0.0
    index = {(op.name, op.args): op for op in task.operators}
    for i, (name, args) in enumerate(plan):
        op = index.get((name, tuple(args)))
        if op is None:
            return False, math.inf, f"step {i}: ({name} {' '.join(args)}) is not a ground operator of the task"
        if op not in task.applicable(state):
            return False, math.inf, f"step {i}: ({name} {' '.join(args)}) is not applicable"
        state, cost = op.apply(state), cost + op.cost
    if not task.is_goal(state):
        return False, math.inf, "the goal does not hold at the end"
    return True, cost, f"valid plan of {len(plan)} step(s), cost {cost:.6f}"


def validate_plan(problem_or_task: Problem | Task, plan: Iterable[PlanStep]) -> tuple[bool, float, str]:
    """Apply ``plan`` (``[(action, args), ...]``); return ``(ok, cost, message)``, never raising on a bad plan."""
    steps = [(str(name), tuple(args)) for name, args in plan]
    if isinstance(problem_or_task, Problem):
        return _validate_lifted(problem_or_task, steps)
    if isinstance(problem_or_task, Task):
        return _validate_ground(problem_or_task, steps)
    raise TypeError(f"validate_plan needs a Problem or a Task, got {type(problem_or_task).__name__}")
