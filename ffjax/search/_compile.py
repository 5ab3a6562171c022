"""Compile a lifted ``Domain`` once into grounding schemas (cached per domain object).

A binding is a tuple of objects: the action parameters, then the constants the action mentions, then
the variables of the ``forall`` being expanded. Every argument list becomes a getter over those slots,
so grounding an action instance is a few tuple look-ups, not a walk over the syntax tree.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from operator import itemgetter
from typing import Callable

from ffjax.search._model import (
    Action,
    Add,
    And,
    Atom,
    BinOp,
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
)
from ffjax.search._sexpr import PDDLError

__all__ = ["CExpr", "DomainInfo", "Lit", "Schema", "compile_domain", "compile_expr"]

Getter = Callable[[tuple], tuple]
CExpr = tuple  # ("n", value) | ("f", name, getter, is_fluent) | ("o", op, CExpr, CExpr)


def make_getter(slots: tuple[int, ...]) -> Getter:
    if not slots:
        return lambda b: ()
    if len(slots) == 1:
        i = slots[0]
        return lambda b: (b[i],)
    return itemgetter(*slots)


@dataclass(frozen=True)
class Lit:
    pred: str
    slots: tuple[int, ...]
    get: Getter
    positive: bool
    static: bool


@dataclass(frozen=True)
class Block:
    """A conjunction of literals/comparisons or effects, possibly under ``forall`` (``types`` non-empty)."""

    types: tuple[str, ...]
    lits: tuple[Lit, ...] = ()
    cmps: tuple[tuple[str, CExpr, CExpr], ...] = ()
    adds: tuple[tuple[str, Getter], ...] = ()
    dels: tuple[tuple[str, Getter], ...] = ()
    numeffs: tuple[tuple[str, str, Getter, CExpr], ...] = ()  # (op, function, getter, expr)
    # fast path for (forall (?o) (p ?x .. ?o)): one static positive atom whose last slots are the forall's
    # variables in order; then the fact is (p,) + prefix(b) + combo
    suffix: tuple[str, Getter] | None = None


@dataclass(frozen=True)
class Schema:
    action: Action
    param_types: tuple[str, ...]
    consts: tuple[str, ...]  # values of the constant slots
    join: tuple[Lit, ...]  # positive static atoms over parameters/constants: the binding generators
    pre: Block  # the other top-level precondition literals and comparisons
    pre_foralls: tuple[Block, ...]
    eff: Block
    eff_foralls: tuple[Block, ...]


@dataclass(frozen=True)
class DomainInfo:
    fluent_preds: frozenset[str]
    fluent_funcs: frozenset[str]
    cond_funcs: frozenset[str]  # fluent functions read by some precondition
    schemas: tuple[Schema, ...]


class Slots:
    """Variable/constant → slot numbering for one action."""

    def __init__(self, params: tuple[tuple[str, str], ...]):
        self.index = {v: i for i, (v, _) in enumerate(params)}
        self.consts: list[str] = []

    def slot(self, name: str) -> int:
        if name not in self.index:
            if name.startswith("?"):
                raise PDDLError(f"unbound variable {name!r}")
            self.index[name] = len(self.index)
            self.consts.append(name)
        return self.index[name]

    def slots(self, args: tuple[str, ...]) -> tuple[int, ...]:
        return tuple(self.slot(a) for a in args)


def compile_expr(expr: Expr, slots: Slots, fluent_funcs: frozenset[str]) -> CExpr:
    if isinstance(expr, Num):
        return ("n", expr.value)
    if isinstance(expr, FTerm):
        return ("f", expr.name, make_getter(slots.slots(expr.args)), expr.name in fluent_funcs)
    return ("o", expr.op, compile_expr(expr.left, slots, fluent_funcs), compile_expr(expr.right, slots, fluent_funcs))


def _flatten(cond: Condition, out: list[Condition]) -> list[Condition]:
    if isinstance(cond, And):
        for part in cond.parts:
            _flatten(part, out)
    elif isinstance(cond, Forall) and isinstance(cond.body, Forall):
        _flatten(Forall(cond.params + cond.body.params, cond.body.body), out)
    else:
        out.append(cond)
    return out


def _flatten_effects(effects: tuple[Effect, ...], out: list[Effect]) -> list[Effect]:
    for eff in effects:
        if isinstance(eff, ForallEffect) and any(isinstance(e, ForallEffect) for e in eff.effects):
            inner = _flatten_effects(eff.effects, [])
            for e in inner:
                out.append(ForallEffect(eff.params + e.params, e.effects) if isinstance(e, ForallEffect)
                           else ForallEffect(eff.params, (e,)))
        else:
            out.append(eff)
    return out


class _Compiler:
    def __init__(self, info: tuple[frozenset, frozenset], action: Action):
        self.fluent_preds, self.fluent_funcs = info
        self.action = action
        self.slots = Slots(action.params)

    def lit(self, cond: Condition) -> Lit:
        positive = not isinstance(cond, Not)
        atom = cond if positive else cond.cond
        if not isinstance(atom, Atom):
            raise PDDLError(f"action {self.action.name!r}: only literals, comparisons and forall over them are "
                            f"supported in preconditions, found {cond!r}", line=self.action.line)
        slots = self.slots.slots(atom.args)
        return Lit(atom.pred, slots, make_getter(slots), positive, atom.pred not in self.fluent_preds)

    def pre_block(self, parts: list[Condition], types: tuple[str, ...], base: int = 0) -> Block:
        lits = tuple(self.lit(c) for c in parts if not isinstance(c, Compare))
        cmps = tuple((c.op, compile_expr(c.left, self.slots, self.fluent_funcs),
                      compile_expr(c.right, self.slots, self.fluent_funcs)) for c in parts if isinstance(c, Compare))
        suffix = None
        if types and len(lits) == 1 and not cmps and lits[0].static and lits[0].positive:
            slots, k = lits[0].slots, len(types)
            if slots[len(slots) - k:] == tuple(range(base, base + k)) and all(s < base for s in slots[:-k]):
                suffix = (lits[0].pred, make_getter(slots[:-k]))
        return Block(types, lits, cmps, suffix=suffix)

    def eff_block(self, effects: list[Effect], types: tuple[str, ...]) -> Block:
        adds, dels, nums = [], [], []
        for eff in effects:
            if isinstance(eff, (Add, Del)):
                (adds if isinstance(eff, Add) else dels).append(
                    (eff.atom.pred, make_getter(self.slots.slots(eff.atom.args))))
            elif isinstance(eff, NumEffect):
                nums.append((eff.op, eff.term.name, make_getter(self.slots.slots(eff.term.args)),
                             compile_expr(eff.expr, self.slots, self.fluent_funcs)))
        return Block(types, adds=tuple(adds), dels=tuple(dels), numeffs=tuple(nums))

    def forall_slots(self, params: tuple[tuple[str, str], ...]) -> tuple[str, ...]:
        """Forall variables take the slots after parameters and constants (re-used by each forall)."""
        base = len(self.action.params) + len(self.slots.consts)
        for i, (var, _) in enumerate(params):
            self.slots.index[var] = base + i
        return tuple(t for _, t in params)

    def schema(self) -> Schema:
        parts = _flatten(self.action.pre, [])
        top = [c for c in parts if not isinstance(c, Forall)]
        join = tuple(self.lit(c) for c in top if isinstance(c, Atom) and c.pred not in self.fluent_preds)
        pre = self.pre_block([c for c in top if not (isinstance(c, Atom) and c.pred not in self.fluent_preds)], ())
        effects = _flatten_effects(self.action.effects, [])
        eff = self.eff_block([e for e in effects if not isinstance(e, ForallEffect)], ())
        # constants must all have slots before forall slots are numbered
        for fa in [c for c in parts if isinstance(c, Forall)]:
            _collect_consts(fa.body, self.slots)
        for fe in [e for e in effects if isinstance(e, ForallEffect)]:
            _collect_consts_eff(fe.effects, self.slots)
        base = len(self.action.params) + len(self.slots.consts)
        pre_fa = tuple(self.pre_block(_flatten(c.body, []), self.forall_slots(c.params), base)
                       for c in parts if isinstance(c, Forall))
        eff_fa = tuple(self.eff_block(list(e.effects), self.forall_slots(e.params))
                       for e in effects if isinstance(e, ForallEffect))
        return Schema(self.action, tuple(t for _, t in self.action.params), tuple(self.slots.consts), join, pre,
                      pre_fa, eff, eff_fa)


def _collect_consts(cond: Condition, slots: Slots) -> None:
    if isinstance(cond, Atom):
        for a in cond.args:
            if not a.startswith("?"):
                slots.slot(a)
    elif isinstance(cond, Not):
        _collect_consts(cond.cond, slots)
    elif isinstance(cond, (And, Forall)):
        for part in (cond.parts if isinstance(cond, And) else (cond.body,)):
            _collect_consts(part, slots)
    elif isinstance(cond, Compare):
        _collect_consts_expr(cond.left, slots)
        _collect_consts_expr(cond.right, slots)


def _collect_consts_expr(expr: Expr, slots: Slots) -> None:
    if isinstance(expr, FTerm):
        for a in expr.args:
            if not a.startswith("?"):
                slots.slot(a)
    elif isinstance(expr, BinOp):
        _collect_consts_expr(expr.left, slots)
        _collect_consts_expr(expr.right, slots)


def _collect_consts_eff(effects: tuple[Effect, ...], slots: Slots) -> None:
    for eff in effects:
        if isinstance(eff, (Add, Del)):
            _collect_consts(eff.atom, slots)
        elif isinstance(eff, NumEffect):
            _collect_consts_expr(eff.term, slots)
            _collect_consts_expr(eff.expr, slots)


def _effect_symbols(effects, preds: set, funcs: set) -> None:
    for eff in effects:
        if isinstance(eff, (Add, Del)):
            preds.add(eff.atom.pred)
        elif isinstance(eff, NumEffect):
            funcs.add(eff.term.name)
        elif isinstance(eff, ForallEffect):
            _effect_symbols(eff.effects, preds, funcs)


def _read_funcs(cond: Condition, out: set) -> None:
    if isinstance(cond, (And, Forall, Not)):
        for part in (cond.parts if isinstance(cond, And) else (cond.body if isinstance(cond, Forall) else cond.cond,)):
            _read_funcs(part, out)
    elif isinstance(cond, Compare):
        for e in (cond.left, cond.right):
            _expr_funcs(e, out)


def _expr_funcs(expr: Expr, out: set) -> None:
    if isinstance(expr, FTerm):
        out.add(expr.name)
    elif isinstance(expr, BinOp):
        _expr_funcs(expr.left, out)
        _expr_funcs(expr.right, out)


@functools.lru_cache(maxsize=16)
def compile_domain(domain: Domain) -> DomainInfo:
    """Fluent symbols and one ``Schema`` per action; computed once per ``Domain`` object."""
    preds: set[str] = set()
    funcs: set[str] = set()
    for act in domain.actions:
        _effect_symbols(act.effects, preds, funcs)
    read: set[str] = set()
    for act in domain.actions:
        _read_funcs(act.pre, read)
    info = (frozenset(preds), frozenset(funcs))
    schemas = tuple(_Compiler(info, act).schema() for act in domain.actions)
    return DomainInfo(info[0], info[1], frozenset(read & funcs), schemas)
