"""h_max / h_add / h_FF / helpful actions on tiny hand-built tasks, with the expected values worked out."""
from __future__ import annotations

import math

import pytest

from ffjax.search import Problem, ground, make_heuristic, parse_domain, solve

TINY = """
(define (domain tiny)
  (:requirements :strips :action-costs)
  (:predicates (a) (b) (c) (g) (h) (locked))
  (:functions (total-cost))
  (:action op1 :parameters () :precondition (and) :effect (and (a) (increase (total-cost) 1)))
  (:action op2 :parameters () :precondition (and) :effect (and (b) (increase (total-cost) 2)))
  (:action op3 :parameters () :precondition (and (a) (b)) :effect (and (g) (increase (total-cost) 3)))
  (:action op4 :parameters () :precondition (a) :effect (and (c) (increase (total-cost) 1)))
  (:action op5 :parameters () :precondition (c) :effect (and (g) (increase (total-cost) 5)))
  (:action op6 :parameters () :precondition (a) :effect (and (h) (increase (total-cost) 1))))
"""


def _task(goal, init=()):
    dom = parse_domain(TINY)
    return ground(Problem(dom, {}, frozenset(init), {("total-cost",): 0.0}, goal, metric=("total-cost",)))


def _h(task, name, state=None):
    return make_heuristic(task, name).value(task.init if state is None else state)


def test_shared_subgoal_separates_hmax_hadd_hff():
    # From the empty state, goal {g, h}:
    #   a = 1 (op1), b = 2 (op2), c = a + 1 = 2 (op4).
    #   g: op3 = agg(a, b) + 3, op5 = c + 5 = 7.  h: op6 = a + 1 = 2.
    #   h_max: g = max(1, 2) + 3 = 5; goal = max(5, 2) = 5.
    #   h_add: g = 1 + 2 + 3 = 6 (< 7 via op5); h = 2; goal = 6 + 2 = 8 (a is counted twice).
    #   h_FF:  relaxed plan {op1, op2, op3, op6} = 1 + 2 + 3 + 1 = 7 (a is counted once).
    task = _task([("g",), ("h",)])
    assert _h(task, "max") == pytest.approx(5.0)
    assert _h(task, "add") == pytest.approx(8.0)
    assert _h(task, "ff") == pytest.approx(7.0)
    # The optimum is exactly that relaxed plan (no deletes): 7.
    result = solve(task, algorithm="astar", heuristic="max")
    assert result.status == "solved" and result.cost == pytest.approx(7.0)


def test_helpful_actions_are_applicable_achievers_of_relaxed_plan_subgoals():
    # Relaxed plan {op1, op2, op3, op6}; of its subgoals a, b, g, h only a and b have achievers applicable in
    # the empty state: op1 and op2. op4/op6 need a, op3 needs a and b.
    task = _task([("g",), ("h",)])
    _, helpful = make_heuristic(task, "ff").value_and_helpful(task.init)
    assert sorted(op.name for op in helpful) == ["op1", "op2"]


def test_goal_already_true_gives_zero():
    # Edge case: the goal holds in the initial state, so every heuristic is 0 and the plan is empty.
    task = _task([("a",)], init=[("a",)])
    for name in ("max", "add", "ff", "blind"):
        assert _h(task, name) == 0.0
    result = solve(task)
    assert result.status == "solved" and result.plan == () and result.cost == 0.0


def test_unreachable_goal_is_infinite_and_unsolvable():
    # Edge case: nothing adds (locked), so the relaxation proves a dead end and search stops at once.
    task = _task([("locked",)])
    for name in ("max", "add", "ff"):
        assert math.isinf(_h(task, name))
    for algorithm in ("astar", "wastar", "gbfs", "ehc"):
        result = solve(task, algorithm=algorithm)
        assert result.status == "unsolvable" and result.plan == () and result.expansions == 0


def test_intermediate_state_values():
    # Edge case: evaluate a non-initial state. With a true: b = 2, c = 1, g = min(op3: 0+2+3, op5: 1+5) = 5.
    #   h_max(g) = max(0, 2) + 3 = 5, h_add(g) = 5, h_FF = op2 + op3 = 5.
    task = _task([("g",)])
    a = task.facts.index(("a",))
    state = (1 << a, ())
    assert [_h(task, n, state) for n in ("max", "add", "ff")] == pytest.approx([5.0, 5.0, 5.0])


COUNTER = """
(define (domain counter)
  (:requirements :strips :numeric-fluents :negative-preconditions)
  (:predicates (done) (locked))
  (:functions (x) (total-cost))
  (:action inc1 :parameters () :precondition (not (locked))
     :effect (and (increase (x) 1) (increase (total-cost) 1)))
  (:action inc2 :parameters () :precondition (and)
     :effect (and (increase (x) 2) (increase (total-cost) 3)))
  (:action unlock :parameters () :precondition (locked)
     :effect (and (not (locked)) (increase (total-cost) 10)))
  (:action finish :parameters () :precondition (>= (x) 3)
     :effect (and (done) (increase (total-cost) 1))))
"""


def _counter(locked: bool):
    dom = parse_domain(COUNTER)
    init = {("locked",)} if locked else set()
    return ground(Problem(dom, {}, frozenset(init), {("x",): 0.0, ("total-cost",): 0.0}, [("done",)],
                          metric=("total-cost",)))


def test_numeric_condition_relaxation():
    # Condition x >= 3 from x = 0: deficit 3. Achievers inc1 (+1, cost 1, ratio 1) and inc2 (+2, cost 3, ratio 1.5).
    #   h_add: min(ceil(3/1)*1, ceil(3/2)*3) = 3, then finish + 1 = 4.  h_FF: 3 x inc1 + finish = 4.
    #   h_max: 3 * min ratio 1 = 3, then + 1 = 4.  The optimum is inc1 x 3 + finish = 4.
    task = _counter(locked=False)
    assert task.variables == (("x",),)
    assert [_h(task, n) for n in ("max", "add", "ff")] == pytest.approx([4.0, 4.0, 4.0])
    result = solve(task, algorithm="astar", heuristic="max")
    assert result.cost == pytest.approx(4.0)
    assert [name for name, _ in result.plan] == ["inc1", "inc1", "inc1", "finish"]


def test_negative_precondition_is_respected_by_search():
    # Edge case: (locked) blocks inc1 until unlock (cost 10). The relaxation ignores negative preconditions, so
    # h_add is still 4 (and h_max stays admissible); the real optimum is inc2 x 2 + finish = 7 (x = 4 >= 3),
    # cheaper than unlock + inc1 x 3 + finish = 14.
    task = _counter(locked=True)
    assert _h(task, "add") == pytest.approx(4.0)
    for algorithm, heuristic in (("astar", "max"), ("wastar", "ff"), ("ehc", "ff"), ("gbfs", "add")):
        result = solve(task, algorithm=algorithm, heuristic=heuristic)
        assert result.status == "solved" and [n for n, _ in result.plan] == ["inc2", "inc2", "finish"]
        assert result.cost == pytest.approx(7.0)


def test_unknown_heuristic_name_raises():
    with pytest.raises(ValueError, match="heuristic"):
        make_heuristic(_task([("g",)]), "lmcut")


def test_heuristic_ordering_and_admissibility_along_optimal_plans():
    # On generated driving tasks, at every state of an optimal plan: h_max <= h* (admissible, h* = remaining
    # optimal cost), h_max <= h_FF (a relaxed plan costs at least h+ >= h_max) and h_FF <= h_add (each
    # supporter is counted once instead of once per use).
    from ffjax.search import layered_driving_problem

    checked = 0
    for seed in range(12):
        task = ground(layered_driving_problem(60, 3, seed=seed, p_checked=0.95, goal="done").problem)
        result = solve(task, algorithm="astar", heuristic="max")
        if not result.solved:
            continue
        heuristics = {n: make_heuristic(task, n) for n in ("max", "add", "ff")}
        state, remaining = task.init, result.cost
        for name, args in result.plan:
            h = {n: hh.value(state) for n, hh in heuristics.items()}
            assert h["max"] <= remaining + 1e-9
            assert h["max"] <= h["ff"] + 1e-9 <= h["add"] + 2e-9
            op = task.operator(name, args)
            state, remaining = op.apply(state), remaining - op.cost
            checked += 1
        assert all(hh.value(state) == 0.0 for hh in heuristics.values())
    assert checked >= 10
