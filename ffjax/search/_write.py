"""The lifted model → PDDL text, for inspection and for other planners (ENHSP).

Numbers are written with fixed decimals (``%.6f``), never ``repr`` (no exponents). Negative numbers are
written plainly (``-3.500000``): ENHSP and our own reader accept that; the ``pddl`` package does not
accept negative numbers in any form in ``:init`` (see ``shared/reference/pddl_tools.md``).
"""
from __future__ import annotations

from ffjax.search._model import (
    Add,
    And,
    Atom,
    Compare,
    Condition,
    Del,
    Domain,
    Effect,
    Expr,
    Forall,
    ForallEffect,
    FTerm,
    Not,
    Num,
    NumEffect,
    Problem,
)

__all__ = ["write_domain", "write_problem"]


def _num(value: float) -> str:
    return "%.6f" % value


def _expr(e: Expr) -> str:
    if isinstance(e, Num):
        return _num(e.value)
    if isinstance(e, FTerm):
        return "(" + " ".join((e.name,) + e.args) + ")"
    return f"({e.op} {_expr(e.left)} {_expr(e.right)})"


def _typed(params) -> str:
    return " ".join(f"{v} - {t}" for v, t in params)


def condition_text(c: Condition) -> str:
    if isinstance(c, Atom):
        return "(" + " ".join((c.pred,) + c.args) + ")"
    if isinstance(c, Not):
        return f"(not {condition_text(c.cond)})"
    if isinstance(c, And):
        return "(and " + " ".join(condition_text(p) for p in c.parts) + ")"
    if isinstance(c, Forall):
        return f"(forall ({_typed(c.params)}) {condition_text(c.body)})"
    if isinstance(c, Compare):
        return f"({c.op} {_expr(c.left)} {_expr(c.right)})"
    raise TypeError(f"not a condition: {c!r}")


def _eff(e: Effect) -> str:
    if isinstance(e, Add):
        return condition_text(e.atom)
    if isinstance(e, Del):
        return f"(not {condition_text(e.atom)})"
    if isinstance(e, NumEffect):
        return f"({e.op} {_expr(e.term)} {_expr(e.expr)})"
    if isinstance(e, ForallEffect):
        return f"(forall ({_typed(e.params)}) (and {' '.join(_eff(x) for x in e.effects)}))"
    raise TypeError(f"not an effect: {e!r}")


def _signature(name: str, types: tuple[str, ...]) -> str:
    params = " ".join(f"?x{i} - {t}" for i, t in enumerate(types))
    return f"({name}{' ' + params if params else ''})"


def write_domain(domain: Domain) -> str:
    """PDDL text of ``domain`` (reparses to an equal model)."""
    by_parent: dict[str, list[str]] = {}
    for child, parent in domain.types.items():
        by_parent.setdefault(parent, []).append(child)
    lines = [f"(define (domain {domain.name})", f"  (:requirements {' '.join(domain.requirements)})"]
    if domain.types:
        lines.append("  (:types " + " ".join(f"{' '.join(c)} - {p}" for p, c in by_parent.items()) + ")")
    if domain.constants:
        lines.append(f"  (:constants {_typed(domain.constants.items())})")
    lines.append("  (:predicates " + " ".join(_signature(n, t) for n, t in domain.predicates.items()) + ")")
    if domain.functions:
        lines.append("  (:functions " + " ".join(_signature(n, t) for n, t in domain.functions.items()) + ")")
    for act in domain.actions:
        lines += [f"  (:action {act.name}", f"    :parameters ({_typed(act.params)})",
                  f"    :precondition {condition_text(act.pre)}",
                  "    :effect (and " + " ".join(_eff(e) for e in act.effects) + "))"]
    return "\n".join(lines) + ")\n"


def write_problem(problem: Problem) -> str:
    """PDDL text of ``problem``: objects by type, facts and numeric values sorted, goal and metric."""
    dom = problem.domain
    by_type: dict[str, list[str]] = {}
    for obj, typ in problem.objects.items():
        if obj not in dom.constants:
            by_type.setdefault(typ, []).append(obj)
    lines = [f"(define (problem {problem.name}) (:domain {dom.name})", "  (:objects"]
    lines += [f"    {' '.join(objs)} - {typ}" for typ, objs in by_type.items()]
    lines += ["  )", "  (:init"]
    lines += ["    (" + " ".join(f) + ")" for f in sorted(problem.init)]
    lines += [f"    (= ({' '.join(k)}) {_num(v)})" for k, v in sorted(problem.numeric.items())]
    goal = problem.goal if not isinstance(problem.goal, And) or problem.goal.parts else None
    lines += ["  )", f"  (:goal {condition_text(goal) if goal is not None else '(and)'})"]
    if problem.metric is not None:
        lines.append(f"  (:metric minimize {_expr(problem.metric)})")
    return "\n".join(lines) + ")\n"
