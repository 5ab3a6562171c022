"""The lifted PDDL2.1 model: numeric expressions, conditions, effects, actions, domains and problems.

Everything here is immutable data. ``Problem`` checks itself against its
``Domain`` on construction (unknown predicate/function/object/type, wrong
arity, ill-typed argument → ``PDDLError`` naming the symbol).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Union

from ffjax.search._sexpr import PDDLError

__all__ = [
    "Action", "Add", "And", "Atom", "BinOp", "Compare", "Condition", "Del", "Domain", "Effect", "Expr",
    "FTerm", "Forall", "ForallEffect", "NumEffect", "Not", "Num", "Problem",
]

COMPARATORS = ("<", "<=", ">", ">=", "=")
NUM_OPS = ("increase", "decrease", "assign")
Fact = tuple[str, ...]


# ----------------------------------------------------------------------------- numeric expressions
@dataclass(frozen=True)
class Num:
    value: float


@dataclass(frozen=True)
class FTerm:
    """A function term such as ``(traj_cost ?q1 ?q2)``; args are variables (``?x``) or objects."""

    name: str
    args: tuple[str, ...] = ()


@dataclass(frozen=True)
class BinOp:
    op: str  # one of + - * /
    left: "Expr"
    right: "Expr"


Expr = Union[Num, FTerm, BinOp]


# ----------------------------------------------------------------------------- conditions
@dataclass(frozen=True)
class Atom:
    pred: str
    args: tuple[str, ...] = ()


@dataclass(frozen=True)
class Not:
    cond: "Condition"


@dataclass(frozen=True)
class And:
    parts: tuple["Condition", ...] = ()


@dataclass(frozen=True)
class Forall:
    params: tuple[tuple[str, str], ...]  # ((?var, type), ...)
    body: "Condition"


@dataclass(frozen=True)
class Compare:
    op: str  # one of COMPARATORS
    left: Expr
    right: Expr


Condition = Union[Atom, Not, And, Forall, Compare]


# ----------------------------------------------------------------------------- effects
@dataclass(frozen=True)
class Add:
    atom: Atom


@dataclass(frozen=True)
class Del:
    atom: Atom


@dataclass(frozen=True)
class NumEffect:
    op: str  # one of NUM_OPS
    term: FTerm
    expr: Expr


@dataclass(frozen=True)
class ForallEffect:
    params: tuple[tuple[str, str], ...]
    effects: tuple["Effect", ...]


Effect = Union[Add, Del, NumEffect, ForallEffect]


@dataclass(frozen=True)
class Action:
    name: str
    params: tuple[tuple[str, str], ...]  # ((?var, type), ...)
    pre: Condition
    effects: tuple[Effect, ...]
    line: int | None = None


# ----------------------------------------------------------------------------- domain
@dataclass(frozen=True, eq=False)
class Domain:
    """A typed PDDL2.1 domain. ``types`` maps each type to its parent (``object`` is the root)."""

    name: str
    requirements: tuple[str, ...]
    types: Mapping[str, str]
    constants: Mapping[str, str]
    predicates: Mapping[str, tuple[str, ...]]  # name -> parameter types
    functions: Mapping[str, tuple[str, ...]]
    actions: tuple[Action, ...]
    source: str = "<string>"

    def action(self, name: str) -> Action:
        for act in self.actions:
            if act.name == name:
                return act
        raise PDDLError(f"unknown action {name!r} in domain {self.name!r}")

    def is_subtype(self, child: str, parent: str) -> bool:
        while True:
            if child == parent:
                return True
            if child == "object" or child not in self.types:
                return False
            child = self.types[child]


# ----------------------------------------------------------------------------- problem
def check_symbol_args(domain: Domain, kind: str, name: str, args: Iterable[str], objects: Mapping[str, str], *,
                      line: int | None = None) -> None:
    """Check a ground predicate/function application: known symbol, arity, object names, argument types."""
    table = domain.predicates if kind == "predicate" else domain.functions
    if name not in table:
        raise PDDLError(f"unknown {kind} {name!r}", line=line, source=domain.source)
    args = tuple(args)
    types = table[name]
    if len(args) != len(types):
        raise PDDLError(f"{kind} {name!r} takes {len(types)} argument(s), got {len(args)}: {args}", line=line,
                        source=domain.source)
    for arg, typ in zip(args, types):
        if arg not in objects:
            raise PDDLError(f"unknown object {arg!r} in ({name} {' '.join(args)})", line=line, source=domain.source)
        if not domain.is_subtype(objects[arg], typ):
            raise PDDLError(f"object {arg!r} of type {objects[arg]!r} is not a {typ!r} in ({name} ...)",
                            line=line, source=domain.source)


def check_ground_expr(domain: Domain, expr: Expr, objects: Mapping[str, str]) -> None:
    if isinstance(expr, FTerm):
        check_symbol_args(domain, "function", expr.name, expr.args, objects)
    elif isinstance(expr, BinOp):
        check_ground_expr(domain, expr.left, objects)
        check_ground_expr(domain, expr.right, objects)


def check_ground_condition(domain: Domain, cond: Condition, objects: Mapping[str, str]) -> None:
    if isinstance(cond, Atom):
        check_symbol_args(domain, "predicate", cond.pred, cond.args, objects)
    elif isinstance(cond, Not) and isinstance(cond.cond, Atom):   # goals negate atoms only
        check_ground_condition(domain, cond.cond, objects)
    elif isinstance(cond, And):
        for part in cond.parts:
            check_ground_condition(domain, part, objects)
    elif isinstance(cond, Compare):
        check_ground_expr(domain, cond.left, objects)
        check_ground_expr(domain, cond.right, objects)
    else:
        raise PDDLError(f"unsupported goal condition {cond!r} (use a conjunction of literals and comparisons)",
                        source=domain.source)


def _expr_from_tuple(item: object) -> Expr:
    if isinstance(item, (Num, FTerm, BinOp)):
        return item
    if isinstance(item, (int, float)):
        return Num(float(item))
    if isinstance(item, tuple) and item and all(isinstance(a, str) for a in item):
        return FTerm(item[0], tuple(item[1:]))
    raise PDDLError(f"bad numeric expression {item!r}: expected a number or a function tuple")


def goal_from_items(items: Iterable[object]) -> And:
    """``[("ego_at", "q3"), ("not", ("idle",)), ("<", ("curr_time",), 10.0)]`` → an ``And`` condition."""
    parts: list[Condition] = []
    for item in items:
        if isinstance(item, (Atom, Not, And, Compare)):
            parts.append(item)
        elif isinstance(item, tuple) and len(item) == 2 and item[0] == "not" and isinstance(item[1], tuple):
            parts.append(Not(Atom(item[1][0], tuple(item[1][1:]))))
        elif isinstance(item, tuple) and len(item) == 3 and item[0] in COMPARATORS:
            parts.append(Compare(item[0], _expr_from_tuple(item[1]), _expr_from_tuple(item[2])))
        elif isinstance(item, tuple) and item and all(isinstance(a, str) for a in item):
            parts.append(Atom(item[0], tuple(item[1:])))
        else:
            raise PDDLError(f"bad goal item {item!r}: expected a fact tuple, ('not', fact) or (op, lhs, rhs)")
    return And(tuple(parts))


@dataclass(frozen=True, eq=False)
class Problem:
    """A ground problem over ``domain``: objects (name → type), facts, numeric values, goal and metric.

    ``goal`` is an iterable of fact tuples, ``("not", fact)`` and ``(op, lhs, rhs)`` comparisons, or a
    ``Condition``. ``metric`` is the expression to *minimise*; the default is ``(cost)`` when the domain
    declares a 0-ary function ``cost`` and plan length otherwise.
    """

    domain: Domain
    objects: Mapping[str, str]
    init: frozenset[Fact] = field(default_factory=frozenset)
    numeric: Mapping[Fact, float] = field(default_factory=dict)
    goal: Condition = field(default_factory=And)
    metric: Expr | None = field(default=None, kw_only=True)
    name: str = field(default="problem", kw_only=True)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "objects", {**self.domain.constants, **dict(self.objects)})
        set_(self, "init", frozenset(tuple(f) for f in self.init))
        set_(self, "numeric", {tuple(k): float(v) for k, v in dict(self.numeric).items()})
        if not isinstance(self.goal, (Atom, Not, And, Forall, Compare)):   # a Forall goal: PDDLError below
            set_(self, "goal", goal_from_items(self.goal))
        if self.metric is None and self.domain.functions.get("cost") == ():
            set_(self, "metric", FTerm("cost"))
        elif self.metric is not None:
            set_(self, "metric", _expr_from_tuple(self.metric))
        self._validate()

    def _validate(self) -> None:
        dom = self.domain
        for obj, typ in self.objects.items():
            if typ != "object" and typ not in dom.types:
                raise PDDLError(f"object {obj!r} has undefined type {typ!r}", source=dom.source)
        for fact in self.init:
            check_symbol_args(dom, "predicate", fact[0], fact[1:], self.objects)
        for key, value in self.numeric.items():
            check_symbol_args(dom, "function", key[0], key[1:], self.objects)
            if not math.isfinite(value):
                raise PDDLError(f"numeric value of {key} is not finite: {value}")
        check_ground_condition(dom, self.goal, self.objects)
        if self.metric is not None:
            check_ground_expr(dom, self.metric, self.objects)
