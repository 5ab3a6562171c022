"""A tiny S-expression reader for PDDL text that remembers line numbers.

PDDL is case-insensitive; every symbol is lower-cased here. Comments run from
``;`` to the end of the line. The reader returns nested ``SList`` nodes whose
leaves are ``Sym`` strings; both carry the 1-based ``line`` they start on, so
later stages can raise errors such as ``line 12: unknown predicate 'foo'``.
"""
from __future__ import annotations

import re

__all__ = ["PDDLError", "SList", "Sym", "read_sexpr"]

_TOKEN = re.compile(r"\(|\)|[^\s()]+")


class PDDLError(ValueError):
    """Malformed or inconsistent PDDL (text or in-memory), naming the symbol and, from text, the line."""

    def __init__(self, message: str, *, line: int | None = None, source: str = "<string>"):
        self.line = line
        self.source = source
        where = f"{source}:{line}: " if line is not None else ""
        super().__init__(where + message)


class Sym(str):
    """A lower-cased symbol (or number literal) with the line it was read on."""

    line: int

    def __new__(cls, text: str, line: int) -> Sym:
        sym = super().__new__(cls, text.lower())
        sym.line = line
        return sym


class SList(list):
    """A parenthesised list with the line of its opening parenthesis."""

    def __init__(self, items: list, line: int):
        super().__init__(items)
        self.line = line


def _tokens(text: str):
    for lineno, raw in enumerate(text.splitlines(), start=1):
        code = raw.split(";", 1)[0]
        for match in _TOKEN.finditer(code):
            yield match.group(0), lineno


def read_sexpr(text: str, *, source: str = "<string>") -> SList:
    """Read exactly one top-level S-expression from ``text``."""
    stack: list[SList] = []
    result: SList | None = None
    for tok, line in _tokens(text):
        if result is not None:
            raise PDDLError(f"unexpected text {tok!r} after the closing parenthesis", line=line, source=source)
        if tok == "(":
            stack.append(SList([], line))
        elif tok == ")":
            if not stack:
                raise PDDLError("unbalanced ')'", line=line, source=source)
            node = stack.pop()
            if stack:
                stack[-1].append(node)
            else:
                result = node
        elif not stack:
            raise PDDLError(f"expected '(' but found {tok!r}", line=line, source=source)
        else:
            stack[-1].append(Sym(tok, line))
    if stack:
        raise PDDLError("unbalanced '(': missing ')'", line=stack[-1].line, source=source)
    if result is None:
        raise PDDLError("empty PDDL text", source=source)
    return result
