"""Ground a ``Problem`` into a ``Task``.

- **Bindings by join**: action parameters are bound by joining the positive static preconditions over
  the facts present (e.g. the ``(keep_speed_traj ?q1 ?q2)`` facts), not by the cross product of objects;
  only parameters no static atom mentions are enumerated over their type.
- **Static pruning**: static literals (predicates no action changes) are checked against ``init`` and
  dropped; ``forall`` is expanded over the typed objects.
- **Constant folding**: static functions (``traj_cost``, ``time_of_traj``) are replaced by their values; a
  comparison over static functions only is decided now; an undefined value makes the instance inapplicable.
- **Numerics** (Metric-FF restriction): after folding, numeric effects must be constants and comparisons
  linear in the fluents. The metric's fluents (``cost``) become the operator cost; fluents read by some
  condition or goal become state variables; other fluents (``curr_time`` here) only accumulate and are
  not tracked (``validate_plan`` on a ``Problem`` still computes them).
- **Reachability**: operators unreachable in the delete relaxation from ``init`` are removed.
"""
from __future__ import annotations

import logging
from itertools import product

from ffjax.search._compile import Block, Schema, Slots, compile_domain, compile_expr
from ffjax.search._model import And, Atom, Compare, Condition, Not, Problem
from ffjax.search._numeric import compare, linear, linear_or_const
from ffjax.search._sexpr import PDDLError
from ffjax.search._task import EPS, NumCondition, Operator, Task, iter_bits

__all__ = ["ground"]

log = logging.getLogger(__name__)


class _Context:
    """Per-problem tables shared by all schemas."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.info = compile_domain(problem.domain)
        dom = problem.domain
        self.static = problem.init  # static literals are looked up here; fluent facts never collide with them
        self.numeric = problem.numeric
        self.objs_by_type: dict[str, list[str]] = {t: [] for t in (*dom.types, "object")}
        ancestors: dict[str, list[str]] = {}
        for obj, typ in problem.objects.items():
            if typ not in ancestors:
                ancestors[typ] = [t for t in self.objs_by_type if dom.is_subtype(typ, t)]
            for t in ancestors[typ]:
                self.objs_by_type[t].append(obj)
        self.type_sets = {t: frozenset(v) for t, v in self.objs_by_type.items()}
        self.by_pred: dict[str, list[tuple]] = {}
        fluent_preds = self.info.fluent_preds
        by_pred = self.by_pred
        for fact in problem.init:
            bucket = by_pred.get(fact[0])
            if bucket is None:
                bucket = by_pred[fact[0]] = []
            bucket.append(fact[1:])
        for pred in fluent_preds:
            by_pred.pop(pred, None)
        self._combos: dict[tuple[str, ...], list[tuple]] = {}
        self._indexes: dict[tuple, dict] = {}
        self.fact_ids: dict[tuple, int] = {}
        self.var_ids: dict[tuple, int] = {}
        self.cond_ids: dict[NumCondition, int] = {}
        self.relevant = set(self.info.cond_funcs)
        self.metric: dict[tuple, float] = {}  # fluent term -> metric coefficient, filled by _metric

    def join_index(self, pred: str, key_pos: tuple[int, ...]) -> dict[tuple, list[tuple]]:
        idx = self._indexes.get((pred, key_pos))
        if idx is None and not key_pos:
            idx = self._indexes[(pred, key_pos)] = {(): self.by_pred.get(pred, [])}
        elif idx is None:
            idx = {}
            for args in self.by_pred.get(pred, ()):
                idx.setdefault(tuple(args[i] for i in key_pos), []).append(args)
            self._indexes[(pred, key_pos)] = idx
        return idx

    def combos(self, types: tuple[str, ...]) -> list[tuple]:
        """All object tuples for the typed variables of a ``forall``."""
        out = self._combos.get(types)
        if out is None:
            out = self._combos[types] = list(product(*(self.objs_by_type[t] for t in types)))
        return out

    def fact(self, fact: tuple) -> int:
        i = self.fact_ids.get(fact)
        if i is None:
            i = self.fact_ids[fact] = len(self.fact_ids)
        return i

    def var(self, term: tuple) -> int:
        i = self.var_ids.get(term)
        if i is None:
            i = self.var_ids[term] = len(self.var_ids)
        return i

    def condition(self, cond: NumCondition) -> int:
        i = self.cond_ids.get(cond)
        if i is None:
            i = self.cond_ids[cond] = len(self.cond_ids)
        return i


def _check(block: Block, b: tuple, ctx: _Context, out: tuple[list, list, list]) -> bool:
    """Check static literals of ``block`` under binding ``b``; collect fluent literals/conditions in ``out``."""
    pos, neg, nums = out
    static = ctx.static
    for lit in block.lits:
        fact = (lit.pred,) + lit.get(b)
        if lit.static:
            if (fact in static) != lit.positive:
                return False
        else:
            (pos if lit.positive else neg).append(fact)
    for op, left, right in block.cmps:
        ids = compare(op, linear_or_const(left, b, ctx), linear_or_const(right, b, ctx), ctx)
        if ids is None:
            return False
        nums += ids
    return True


def _bindings(sc: Schema, ctx: _Context):
    """Yield parameter+constant tuples satisfying the positive static top-level preconditions."""
    n = len(sc.param_types)
    rows = [[None] * n + list(sc.consts)]
    bound = set(range(n, n + len(sc.consts)))
    atoms = list(sc.join)
    while atoms and rows:
        atom = min(atoms, key=lambda a: (not bound.intersection(a.slots), len(ctx.by_pred.get(a.pred, ()))))
        atoms.remove(atom)
        key_pos = tuple(i for i, s in enumerate(atom.slots) if s in bound)
        key_slots = [atom.slots[i] for i in key_pos]
        free = [(i, s) for i, s in enumerate(atom.slots) if s not in bound]
        index = ctx.join_index(atom.pred, key_pos)
        new_rows = []
        for row in rows:
            for args in index.get(tuple([row[s] for s in key_slots]), ()):
                r = row.copy()
                for i, s in free:
                    if r[s] is None:
                        r[s] = args[i]
                    elif r[s] != args[i]:
                        break
                else:
                    new_rows.append(r)
        rows = new_rows
        bound.update(s for _, s in free)
    checks = [(p, ctx.type_sets[t]) for p, t in enumerate(sc.param_types) if p in bound]
    rest = [p for p in range(n) if p not in bound]
    for row in rows:
        if all(row[p] in objs for p, objs in checks):
            for combo in product(*(ctx.objs_by_type[sc.param_types[p]] for p in rest)):
                for p, v in zip(rest, combo):
                    row[p] = v
                yield tuple(row)


def _effects(sc: Schema, b: tuple, ctx: _Context):
    """``(add, dele, cost, num_eff)`` of one instance, or ``None`` if a static value is undefined."""
    add = dele = 0
    cost, num_eff = 0.0, []
    fact_ids = ctx.fact_ids
    blocks = [(sc.eff, b)]
    for fe in sc.eff_foralls:
        blocks += [(fe, b + combo) for combo in ctx.combos(fe.types)]
    for block, bb in blocks:
        for pred, get in block.adds:
            fact = (pred,) + get(bb)
            add |= 1 << (fact_ids[fact] if fact in fact_ids else ctx.fact(fact))
        for pred, get in block.dels:
            fact = (pred,) + get(bb)
            dele |= 1 << (fact_ids[fact] if fact in fact_ids else ctx.fact(fact))
        for op, fname, get, expr in block.numeffs:
            lin = linear_or_const(expr, bb, ctx)
            if lin is None:
                return None
            if lin[0]:
                raise PDDLError(f"action {sc.action.name!r}: ({op} ({fname} ...)) must be constant once static "
                                f"functions are folded", line=sc.action.line)
            term, value = (fname,) + get(bb), (-lin[1] if op == "decrease" else lin[1])
            if term in ctx.metric:
                if op == "assign":
                    raise PDDLError(f"action {sc.action.name!r}: assign to metric fluent {term} is not supported",
                                    line=sc.action.line)
                cost += ctx.metric[term] * value
            if fname in ctx.relevant:
                num_eff.append((ctx.var(term), op == "assign", value))
    return add, dele, cost, tuple(num_eff)


def _instantiate(sc: Schema, b: tuple, ctx: _Context, unit_cost: bool) -> Operator | None:
    pos, neg, nums = out = [], [], []
    if not _check(sc.pre, b, ctx, out):
        return None
    static = ctx.static
    for fa in sc.pre_foralls:
        if fa.suffix is not None:  # the common case: (forall (?o) (checked_traj ?q1 ?q2 ?o))
            head = (fa.suffix[0],) + fa.suffix[1](b)
            for combo in ctx.combos(fa.types):
                if head + combo not in static:
                    return None
            continue
        for combo in ctx.combos(fa.types):
            if not _check(fa, b + combo, ctx, out):
                return None
    eff = _effects(sc, b, ctx)
    if eff is None:
        log.debug("dropping %s%s: undefined static function value", sc.action.name, b)
        return None
    pre = negm = 0
    fact_ids = ctx.fact_ids
    for f in pos:
        pre |= 1 << (fact_ids[f] if f in fact_ids else ctx.fact(f))
    for f in neg:
        negm |= 1 << (fact_ids[f] if f in fact_ids else ctx.fact(f))
    if pre & negm:
        return None
    add, dele, cost, num_eff = eff
    if cost < -EPS:
        raise PDDLError(f"action {sc.action.name!r} has negative cost {cost} for {b}", line=sc.action.line)
    args = b[:len(sc.param_types)]
    return Operator(sc.action.name, args, pre, negm, add, dele, 1.0 if unit_cost else max(cost, 0.0),
                    tuple(sorted(set(nums))) if nums else (), num_eff)


def _conjuncts(cond: Condition) -> list[Condition]:
    """The literals and comparisons of a goal, nested ``and``s flattened."""
    if isinstance(cond, And):
        return [c for part in cond.parts for c in _conjuncts(part)]
    return [cond]


def _ground_goal(problem: Problem, ctx: _Context) -> tuple[int, int, tuple[int, ...]]:
    parts = _conjuncts(problem.goal)
    slots = Slots(())
    fluents = ctx.info.fluent_funcs
    cmps = [(c.op, compile_expr(c.left, slots, fluents), compile_expr(c.right, slots, fluents))
            for c in parts if isinstance(c, Compare)]
    pos, neg, nums = [], [], []
    for op, left, right in cmps:
        b = tuple(slots.consts)
        ids = compare(op, linear_or_const(left, b, ctx), linear_or_const(right, b, ctx), ctx)
        nums += [-1] if ids is None else ids
    for c in parts:
        negated = isinstance(c, Not)
        atom = c.cond if isinstance(c, Not) else c
        if not isinstance(atom, Atom):
            continue  # a comparison (above); Problem rejects other goal conditions
        fact = (atom.pred,) + atom.args
        static = atom.pred not in ctx.info.fluent_preds
        if static and (fact in ctx.static) != negated:
            continue  # statically true
        if static or not negated:
            pos.append(fact)  # a false static goal is a fact nothing adds: unsolvable
        else:
            neg.append(fact)
    if -1 in nums:
        pos.append(("<false numeric goal>",))
        nums = [n for n in nums if n >= 0]
    mask = lambda fs: sum(1 << i for i in {ctx.fact(f) for f in fs})  # noqa: E731
    return mask(pos), mask(neg), tuple(sorted(set(nums)))


def _metric(problem: Problem, ctx: _Context) -> bool:
    """Fill ``ctx.metric`` (fluent term → coefficient); return True when plans are ranked by length."""
    if problem.metric is None:
        ctx.metric = {}
        return True
    slots = Slots(())
    ce = compile_expr(problem.metric, slots, ctx.info.fluent_funcs)
    lin = linear(ce, tuple(slots.consts), ctx)
    if lin is None:
        raise PDDLError("the metric refers to an undefined static function value")
    ctx.metric = lin[0]
    return False


def _reachable(ops: list[Operator], init: int) -> list[Operator]:
    """Operators reachable in the delete relaxation (numeric and negative preconditions ignored)."""
    reached, waiting, missing, fired = init, {}, [0] * len(ops), []
    for o, op in enumerate(ops):
        need = op.pre & ~init
        missing[o] = need.bit_count()
        if not need:
            fired.append(o)
        for f in iter_bits(need):
            waiting.setdefault(f, []).append(o)
    todo = list(fired)
    while todo:
        new = ops[todo.pop()].add & ~reached
        reached |= new
        for f in iter_bits(new):
            for o in waiting.get(f, ()):
                missing[o] -= 1
                if missing[o] == 0:
                    fired.append(o)
                    todo.append(o)
    keep = set(fired)
    return [op for o, op in enumerate(ops) if o in keep]


def ground(problem: Problem, *, prune: bool = True) -> Task:
    """Ground ``problem`` into an integer-indexed ``Task`` (see the module docstring for what is folded)."""
    ctx = _Context(problem)
    unit_cost = _metric(problem, ctx)
    goal_pos, goal_neg, goal_num = _ground_goal(problem, ctx)
    ops = [op for sc in ctx.info.schemas for b in _bindings(sc, ctx)
           if (op := _instantiate(sc, b, ctx, unit_cost)) is not None]
    init = 0
    for fact in problem.init:
        if fact[0] in ctx.info.fluent_preds:
            init |= 1 << ctx.fact(fact)
    missing = [t for t in ctx.var_ids if t not in problem.numeric]
    if missing:
        raise PDDLError(f"fluent {missing[0]} is read by a condition but has no initial value")
    values = tuple(problem.numeric[t] for t in ctx.var_ids)
    if prune:
        ops = _reachable(ops, init)
    return Task(tuple(ctx.fact_ids), tuple(ctx.var_ids), tuple(ctx.cond_ids), tuple(ops), init=(init, values),
                goal_pos=goal_pos, goal_neg=goal_neg, goal_num=goal_num, name=problem.name)
