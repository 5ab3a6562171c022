"""The grounded task: integer-indexed facts, operators as bitmasks, linear numeric conditions.

A state is ``(facts, values)``: ``facts`` is an ``int`` bitset over ``Task.facts`` and ``values`` a tuple
over ``Task.variables`` (the numeric fluents some condition reads; empty for the driving domain, where
``cost`` and ``curr_time`` only accumulate). Numeric effects are constants after grounding.
"""
from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field
from typing import Iterator, NamedTuple

__all__ = ["NumCondition", "Operator", "State", "Task", "iter_bits"]

State = tuple[int, tuple[float, ...]]
EPS = 1e-9


def iter_bits(mask: int) -> Iterator[int]:
    """Indices of the set bits of ``mask``, lowest first."""
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


class NumCondition(NamedTuple):
    """``sum(coef * values[var]) + const >= 0`` (``> 0`` when ``strict``)."""

    coefs: tuple[tuple[int, float], ...]
    const: float
    strict: bool

    def slack(self, values: tuple[float, ...]) -> float:
        return self.const + sum(c * values[v] for v, c in self.coefs)

    def holds(self, values: tuple[float, ...]) -> bool:
        s = self.slack(values)
        return s > EPS if self.strict else s >= -EPS


class Operator(NamedTuple):
    """A ground action. ``pre``/``neg``/``add``/``dele`` are fact bitmasks; ``cost`` is its metric increase."""

    name: str
    args: tuple[str, ...]
    pre: int
    neg: int
    add: int
    dele: int
    cost: float
    pre_num: tuple[int, ...] = ()  # indices into Task.conditions
    num_eff: tuple[tuple[int, bool, float], ...] = ()  # (variable, is_assign, value)

    def apply(self, state: State) -> State:
        return ((state[0] & ~self.dele) | self.add, _apply_num(state[1], self.num_eff) if self.num_eff else state[1])

    def __repr__(self) -> str:
        return f"({' '.join((self.name,) + self.args)})"


def _apply_num(values: tuple[float, ...], effects: tuple[tuple[int, bool, float], ...]) -> tuple[float, ...]:
    out = list(values)
    for var, is_assign, value in effects:
        out[var] = value if is_assign else out[var] + value
    return tuple(out)


@dataclass(frozen=True, eq=False)
class Task:
    """A grounded planning task (facts, numeric variables, operators, initial state and goal)."""

    facts: tuple[tuple[str, ...], ...]
    variables: tuple[tuple[str, ...], ...]
    conditions: tuple[NumCondition, ...]
    operators: tuple[Operator, ...]
    _: KW_ONLY
    init: State
    goal_pos: int
    goal_neg: int = 0
    goal_num: tuple[int, ...] = ()
    name: str = "task"
    _by_first_pre: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        index: dict[int, list[Operator]] = {}
        for op in self.operators:
            key = (op.pre & -op.pre).bit_length() - 1  # -1: no positive precondition
            index.setdefault(key, []).append(op)
        self._by_first_pre.update({k: tuple(v) for k, v in index.items()})

    def applicable(self, state: State) -> Iterator[Operator]:
        """Operators applicable in ``state``, indexed by their lowest positive precondition."""
        facts, values = state
        conds = self.conditions
        by_pre = self._by_first_pre
        for key in (-1, *iter_bits(facts)):
            for op in by_pre.get(key, ()):
                if facts & op.pre == op.pre and not facts & op.neg and \
                        all(conds[c].holds(values) for c in op.pre_num):
                    yield op

    def is_goal(self, state: State) -> bool:
        facts, values = state
        return facts & self.goal_pos == self.goal_pos and not facts & self.goal_neg and \
            all(self.conditions[c].holds(values) for c in self.goal_num)

    def state_facts(self, state: State) -> list[tuple[str, ...]]:
        """The true facts of ``state`` as tuples (for logging and tests)."""
        return [self.facts[i] for i in iter_bits(state[0])]

    def operator(self, name: str, args: tuple[str, ...]) -> Operator:
        for op in self.operators:
            if op.name == name and op.args == tuple(args):
                return op
        raise KeyError(f"no ground operator ({name} {' '.join(args)}) in task {self.name!r}")
