"""PDDL2.1 text → the lifted model of ``_model.py`` (own reader: gives line numbers, accepts negative numbers).

Supported: ``:strips :typing :negative-preconditions :universal-preconditions :fluents :numeric-fluents
:action-costs :equality`` (``=`` between numbers only); conjunctive preconditions with ``not``, ``forall``
over typed variables and ``< <= > >= =`` comparisons; effects ``and``/``not``/``forall``/``increase``/
``decrease``/``assign``; ``(:metric minimize <expr>)``. Not supported (clear ``PDDLError``): ``or``,
``imply``, ``exists``, ``when``, ``either`` types, durative actions, ``:derived``.
"""
from __future__ import annotations

from typing import Mapping

from ffjax.search._model import (
    COMPARATORS,
    NUM_OPS,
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
    Problem,
)
from ffjax.search._sexpr import PDDLError, SList, Sym, read_sexpr

__all__ = ["parse_domain", "parse_problem"]

Scope = Mapping[str, str]  # ?var -> type


class _Reader:
    """Shared helpers; ``self.domain`` is ``None`` while the domain itself is being read."""

    def __init__(self, source: str):
        self.source = source
        self.types: dict[str, str] = {}
        self.predicates: dict[str, tuple[str, ...]] = {}
        self.functions: dict[str, tuple[str, ...]] = {}
        self.constants: dict[str, str] = {}

    def error(self, message: str, node: object) -> PDDLError:
        return PDDLError(message, line=getattr(node, "line", None), source=self.source)

    def sym(self, node: object, what: str) -> Sym:
        if not isinstance(node, Sym):
            raise self.error(f"expected {what}, found a list", node)
        return node

    def typed_list(self, items: list, *, variables: bool) -> list[tuple[str, str]]:
        out: list[tuple[str, str]] = []
        pending: list[Sym] = []
        i = 0
        while i < len(items):
            tok = self.sym(items[i], "a name")
            if tok == "-":
                if i + 1 >= len(items) or isinstance(items[i + 1], SList):
                    raise self.error("expected a type name after '-' (either-types are not supported)", tok)
                typ = self.check_type(self.sym(items[i + 1], "a type"))
                out += [(p, typ) for p in pending]
                pending, i = [], i + 2
                continue
            if variables != tok.startswith("?"):
                raise self.error(f"{'variable' if variables else 'name'} expected, found {tok!r}", tok)
            pending.append(tok)
            i += 1
        return out + [(p, "object") for p in pending]

    def check_type(self, typ: Sym) -> str:
        if typ != "object" and typ not in self.types:
            raise self.error(f"undefined type {typ!r}", typ)
        return str(typ)

    def is_subtype(self, child: str, parent: str) -> bool:
        while child != parent:
            if child == "object" or child not in self.types:
                return False
            child = self.types[child]
        return True

    def check_args(self, kind: str, head: Sym, args: list, scope: Scope, objects: Scope) -> tuple[str, ...]:
        table = self.predicates if kind == "predicate" else self.functions
        if head not in table:
            raise self.error(f"unknown {kind} {head!r}", head)
        if len(args) != len(table[head]):
            raise self.error(f"{kind} {head!r} takes {len(table[head])} argument(s), got {len(args)}", head)
        out = []
        for arg, want in zip(args, table[head]):
            arg = self.sym(arg, "an argument")
            typ = scope.get(arg) if arg.startswith("?") else objects.get(arg)
            if typ is None:
                what = "undeclared variable" if arg.startswith("?") else "unknown object"
                raise self.error(f"{what} {arg!r} in ({head} ...)", arg)
            if not (self.is_subtype(typ, want) or self.is_subtype(want, typ)):
                raise self.error(f"argument {arg!r} of type {typ!r} does not fit {want!r} in ({head} ...)", arg)
            out.append(str(arg))
        return tuple(out)

    def number(self, tok: Sym) -> float:
        try:
            return float(tok)
        except ValueError:
            raise self.error(f"expected a number, found {tok!r}", tok) from None

    def expr(self, node: object, scope: Scope, objects: Scope) -> Expr:
        if isinstance(node, Sym):
            return Num(self.number(node))
        if not isinstance(node, SList):
            raise self.error(f"expected a numeric expression, found {node!r}", node)
        if not node:
            raise self.error("empty numeric expression '()'", node)
        head = self.sym(node[0], "an operator or function name")
        if head in ("+", "-", "*", "/"):
            args = [self.expr(a, scope, objects) for a in node[1:]]
            if not args or (head in "*/" and len(args) < 2):
                raise self.error(f"operator {head!r} needs more arguments", head)
            if head == "-" and len(args) == 1:
                return BinOp("-", Num(0.0), args[0])
            out = args[0]
            for arg in args[1:]:
                out = BinOp(str(head), out, arg)
            return out
        return FTerm(str(head), self.check_args("function", head, node[1:], scope, objects))

    def condition(self, node: object, scope: Scope, objects: Scope) -> Condition:
        if not isinstance(node, SList):
            raise self.error(f"expected a condition, found {node!r}", node)
        if not node:
            return And(())
        head = self.sym(node[0], "a predicate or connective")
        if head == "and":
            return And(tuple(self.condition(c, scope, objects) for c in node[1:]))
        if head == "not":
            if len(node) != 2:
                raise self.error("'not' takes exactly one condition", head)
            return Not(self.condition(node[1], scope, objects))
        if head == "forall":
            params = self.typed_list(self._list(node, 1, "forall variables"), variables=True)
            return Forall(tuple(params), self.condition(self._item(node, 2), {**scope, **dict(params)}, objects))
        if head in COMPARATORS and len(node) == 3 and head not in self.predicates:
            return Compare(str(head), self.expr(node[1], scope, objects), self.expr(node[2], scope, objects))
        if head in ("or", "imply", "exists", "when"):
            raise self.error(f"unsupported connective {head!r}", head)
        return Atom(str(head), self.check_args("predicate", head, node[1:], scope, objects))

    def effects(self, node: object, scope: Scope, objects: Scope) -> tuple[Effect, ...]:
        if not isinstance(node, SList):
            raise self.error(f"expected an effect, found {node!r}", node)
        if not node:
            return ()
        head = self.sym(node[0], "an effect")
        if head == "and":
            return tuple(e for part in node[1:] for e in self.effects(part, scope, objects))
        if head == "not":
            atom = self.condition(self._item(node, 1), scope, objects)
            if not isinstance(atom, Atom):
                raise self.error("'not' in an effect must wrap an atom", head)
            return (Del(atom),)
        if head == "forall":
            params = self.typed_list(self._list(node, 1, "forall variables"), variables=True)
            inner = self.effects(self._item(node, 2), {**scope, **dict(params)}, objects)
            return (ForallEffect(tuple(params), inner),)
        if head in NUM_OPS:
            term = self.expr(self._list(node, 1, "a function term"), scope, objects)
            if not isinstance(term, FTerm):
                raise self.error(f"{head} needs a function term", head)
            return (NumEffect(str(head), term, self.expr(self._item(node, 2), scope, objects)),)
        if head in ("when", "scale-up", "scale-down"):
            raise self.error(f"unsupported effect {head!r}", head)
        return (Add(Atom(str(head), self.check_args("predicate", head, node[1:], scope, objects))),)

    def _item(self, node: SList, i: int) -> object:
        if len(node) <= i:
            raise self.error(f"{node[0]!r} is missing an argument", node)
        return node[i]

    def _list(self, node: SList, i: int, what: str) -> SList:
        item = self._item(node, i)
        if not isinstance(item, SList):
            raise self.error(f"expected {what} in parentheses", item)
        return item


def _sections(reader: _Reader, root: SList, kind: str) -> tuple[str, list[SList]]:
    if len(root) < 2 or root[0] != "define" or not isinstance(root[1], SList) or len(root[1]) != 2 \
            or root[1][0] != kind:
        raise reader.error(f"expected (define ({kind} <name>) ...)", root)
    for sec in root[2:]:
        if not isinstance(sec, SList) or not sec or not isinstance(sec[0], Sym) or not sec[0].startswith(":"):
            raise reader.error("expected a section such as (:init ...)", sec)
    return str(root[1][1]), list(root[2:])


def _read_signatures(reader: _Reader, items: list, table: dict[str, tuple[str, ...]]) -> None:
    i = 0
    while i < len(items):
        item = items[i]
        if isinstance(item, Sym):
            if item == "-" and i + 1 < len(items) and items[i + 1] == "number":
                i += 2  # PDDL 3.1 "- number" function type
                continue
            raise reader.error(f"expected a (name ?args) declaration, found {item!r}", item)
        if not item:
            raise reader.error("empty declaration '()'", item)
        name = reader.sym(item[0], "a name")
        table[str(name)] = tuple(t for _, t in reader.typed_list(item[1:], variables=True))
        i += 1


def parse_domain(text: str, *, source: str = "<string>") -> Domain:
    """Parse PDDL domain text into a ``Domain`` (errors name the line and the symbol)."""
    reader = _Reader(source)
    name, sections = _sections(reader, read_sexpr(text, source=source), "domain")
    requirements: tuple[str, ...] = ()
    actions = []
    for sec in sections:
        key = sec[0]
        if key == ":requirements":
            requirements = tuple(str(r) for r in sec[1:])
        elif key == ":types":
            _declare_types(reader, sec)
        elif key == ":constants":
            reader.constants.update(reader.typed_list(list(sec[1:]), variables=False))
        elif key == ":predicates":
            _read_signatures(reader, list(sec[1:]), reader.predicates)
        elif key == ":functions":
            _read_signatures(reader, list(sec[1:]), reader.functions)
        elif key == ":action":
            actions.append(_read_action(reader, sec))
        else:
            raise reader.error(f"unsupported domain section {key!r}", key)
    return Domain(name, requirements, dict(reader.types), dict(reader.constants), dict(reader.predicates),
                  dict(reader.functions), tuple(actions), source)


def _declare_types(reader: _Reader, sec: SList) -> None:
    """Types may be used before they are declared in the same list: register every name first."""
    for tok in sec[1:]:
        if isinstance(tok, Sym) and tok != "-" and tok != "object":
            reader.types.setdefault(str(tok), "object")
    for child, parent in reader.typed_list(list(sec[1:]), variables=False):
        if child != "object":
            reader.types[child] = parent


def _read_action(reader: _Reader, sec: SList) -> Action:
    name = reader.sym(reader._item(sec, 1), "an action name")
    fields = {}
    for i in range(2, len(sec) - 1, 2):
        fields[reader.sym(sec[i], "a keyword")] = sec[i + 1]
    unknown = set(fields) - {":parameters", ":precondition", ":effect"}
    if unknown or len(sec) % 2:
        raise reader.error(f"malformed action {name!r}: unexpected {sorted(unknown) or 'trailing item'}", sec)
    params = reader.typed_list(list(fields.get(":parameters", [])), variables=True)
    scope = dict(params)
    pre = reader.condition(fields.get(":precondition", SList([], sec.line)), scope, reader.constants)
    eff = reader.effects(fields.get(":effect", SList([], sec.line)), scope, reader.constants)
    return Action(str(name), tuple(params), pre, eff, sec.line)


def parse_problem(text: str, domain: Domain, *, source: str = "<string>") -> Problem:
    """Parse PDDL problem text against ``domain`` (for tests and inspection, not the planning loop)."""
    reader = _Reader(source)
    reader.types, reader.predicates, reader.functions = dict(domain.types), dict(domain.predicates), \
        dict(domain.functions)
    name, sections = _sections(reader, read_sexpr(text, source=source), "problem")
    objects = dict(domain.constants)
    init, numeric, goal, metric = set(), {}, And(()), None
    for sec in sections:
        key = sec[0]
        if key == ":domain":
            if reader._item(sec, 1) != domain.name:
                raise reader.error(f"problem is for domain {sec[1]!r}, not {domain.name!r}", sec[1])
        elif key == ":objects":
            objects.update(reader.typed_list(list(sec[1:]), variables=False))
        elif key == ":init":
            for item in sec[1:]:
                _read_init_item(reader, item, objects, init, numeric)
        elif key == ":goal":
            goal = reader.condition(reader._item(sec, 1), {}, objects)
        elif key == ":metric":
            if reader._item(sec, 1) != "minimize":
                raise reader.error("only (:metric minimize <expr>) is supported", sec[1])
            metric = reader.expr(reader._item(sec, 2), {}, objects)
        else:
            raise reader.error(f"unsupported problem section {key!r}", key)
    try:
        return Problem(domain, objects, frozenset(init), numeric, goal, metric=metric, name=name)
    except PDDLError as exc:
        raise PDDLError(str(exc), source=source) from None


def _read_init_item(reader: _Reader, item: object, objects: dict, init: set, numeric: dict) -> None:
    if not isinstance(item, SList) or not item:
        raise reader.error(f"expected an init fact in parentheses, found {item!r}", item)
    if item[0] == "=" and "=" not in reader.predicates:
        if len(item) != 3 or not isinstance(item[1], SList) or not item[1]:
            raise reader.error("expected (= (function args) number)", item)
        head = reader.sym(item[1][0], "a function name")
        args = reader.check_args("function", head, item[1][1:], {}, objects)
        numeric[(str(head),) + args] = reader.number(reader.sym(item[2], "a number"))
        return
    head = reader.sym(item[0], "a predicate name")
    init.add((str(head),) + reader.check_args("predicate", head, item[1:], {}, objects))
