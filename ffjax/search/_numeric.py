"""Folding numeric expressions during grounding: static functions → constants, fluents → linear forms.

``fold`` is the fast path for expressions over static functions only (``(+ 5 (traj_cost ?q1 ?q2))``);
``linear`` builds ``({fluent term: coef}, const)`` when fluents occur; ``compare`` turns a comparison into
normalised ``NumCondition`` indices (or decides it when nothing fluent is left).
"""
from __future__ import annotations

from typing import Any

from ffjax.search._compile import CExpr
from ffjax.search._sexpr import PDDLError
from ffjax.search._task import EPS, NumCondition

__all__ = ["FluentTerm", "compare", "fold", "linear", "linear_or_const"]

Linear = tuple[dict, float]  # ({ground fluent term: coef}, const)
Context = Any  # ffjax.search._ground._Context: numeric values, var()/condition() numbering, relevant fluents


def linear(ce: CExpr, b: tuple, ctx: Context) -> Linear | None:
    """Fold a compiled expression to a linear form over fluent terms; ``None`` if a static value is undefined."""
    kind = ce[0]
    if kind == "n":
        return {}, ce[1]
    if kind == "f":
        term = (ce[1],) + ce[2](b)
        if ce[3]:
            return {term: 1.0}, 0.0
        value = ctx.numeric.get(term)
        return None if value is None else ({}, value)
    left, right = linear(ce[2], b, ctx), linear(ce[3], b, ctx)
    if left is None or right is None:
        return None
    op = ce[1]
    if op in "+-":
        sign = 1.0 if op == "+" else -1.0
        coefs = dict(left[0])
        for t, c in right[0].items():
            coefs[t] = coefs.get(t, 0.0) + sign * c
        return coefs, left[1] + sign * right[1]
    if op == "*" and (not left[0] or not right[0]):
        k, (lin, c) = (left[1], right) if not left[0] else (right[1], left)
        return {t: k * v for t, v in lin.items()}, k * c
    if op == "/" and not right[0]:
        return None if right[1] == 0 else ({t: v / right[1] for t, v in left[0].items()}, left[1] / right[1])
    raise PDDLError(f"non-linear numeric expression ({op} ...) is not supported")


class FluentTerm(Exception):
    """Raised by ``_fold`` when an expression reads a fluent (then ``_linear`` is needed)."""


def fold(ce: CExpr, b: tuple, numeric) -> float | None:
    """Value of an expression over static functions only (fast path); ``None`` if a value is undefined."""
    kind = ce[0]
    if kind == "n":
        return ce[1]
    if kind == "f":
        if ce[3]:
            raise FluentTerm
        return numeric.get((ce[1],) + ce[2](b))
    left, right = fold(ce[2], b, numeric), fold(ce[3], b, numeric)
    if left is None or right is None:
        return None
    op = ce[1]
    if op == "+":
        return left + right
    if op == "-":
        return left - right
    if op == "*":
        return left * right
    return None if right == 0 else left / right


def linear_or_const(ce: CExpr, b: tuple, ctx: Context) -> Linear | None:
    try:
        value = fold(ce, b, ctx.numeric)
    except FluentTerm:
        return linear(ce, b, ctx)
    return None if value is None else ({}, value)


def compare(op: str, left: Linear | None, right: Linear | None, ctx: Context) -> list[int] | None:
    """Condition indices for ``left op right``; ``[]`` if it holds statically, ``None`` if it cannot hold."""
    if left is None or right is None:
        return None
    coefs = dict(left[0])
    for t, c in right[0].items():
        coefs[t] = coefs.get(t, 0.0) - c
    coefs = {t: c for t, c in coefs.items() if c != 0.0}
    const = left[1] - right[1]
    forms = {">=": [(1.0, False)], ">": [(1.0, True)], "<=": [(-1.0, False)], "<": [(-1.0, True)],
             "=": [(1.0, False), (-1.0, False)]}[op]
    out = []
    for sign, strict in forms:
        if not coefs:
            if (sign * const <= EPS) if strict else (sign * const < -EPS):
                return None
            continue
        ctx.relevant.update(t[0] for t in coefs)
        key = tuple(sorted((ctx.var(t), sign * c) for t, c in coefs.items()))
        out.append(ctx.condition(NumCondition(key, sign * const, strict)))
    return out
