"""Action costs near the float limit: the search must not read an overflowing sum as a dead end."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ffjax.search import Operator, Task, ground, layered_driving_problem, solve

CONFIGS = [("wastar", "ff", 1.0), ("wastar", "ff", 2.0), ("gbfs", "ff", 1.0), ("gbfs", "add", 1.0),
           ("astar", "blind", 1.0), ("astar", "max", 1.0), ("ehc", "ff", 1.5)]


def shared_precondition_task(cost: float) -> Task:
    """Goal g needs q1, q2, q3; each qk needs p (free); p costs ``cost``. The optimum is ``cost`` while
    h_add / h_FF's precondition sums count p three times (3·0.7e308 overflows)."""
    ops = (Operator("get_p", (), 1, 0, 2, 0, cost),) \
        + tuple(Operator(f"q{k}", (), 2, 0, 1 << (k + 1), 0, 0.0) for k in (1, 2, 3)) \
        + (Operator("finish", (), 0b11100, 0, 1 << 5, 0, 0.0),)
    return Task(("i", "p", "q1", "q2", "q3", "g"), (), (), ops, init=(1, ()), goal_pos=1 << 5)


@pytest.mark.parametrize("algorithm,heuristic,weight", CONFIGS)
def test_costs_near_the_float_limit_are_solved(algorithm, heuristic, weight):
    result = solve(shared_precondition_task(0.7e308), algorithm=algorithm, heuristic=heuristic, weight=weight)
    assert result.solved, result.status              # was "unsolvable" for wastar / gbfs / ehc
    assert result.cost == 0.7e308
    assert [name for name, _ in result.plan][0] == "get_p"
    # initial_h is reported in the task's units: h_add's 3·0.7e308 is not a float.
    assert math.isfinite(result.initial_h) == (heuristic != "add")


def test_a_plan_whose_true_cost_overflows_is_still_found():
    ops = (Operator("a", (), 1, 0, 2, 1, 1e308), Operator("b", (), 2, 0, 4, 2, 1e308))
    task = Task(("i", "m", "g"), (), (), ops, init=(1, ()), goal_pos=4)
    for algorithm, heuristic, weight in CONFIGS:
        result = solve(task, algorithm=algorithm, heuristic=heuristic, weight=weight)
        assert result.solved and [n for n, _ in result.plan] == ["a", "b"]
        assert result.cost == math.inf                # 2e308 is not a float: the documented answer


def test_blind_astar_prefers_the_finite_route():
    # direct: 1.5e308; via m: 1e308 + 1e308 (inf).
    ops = (Operator("a", (), 1, 0, 2, 1, 1e308), Operator("b", (), 2, 0, 4, 2, 1e308),
           Operator("direct", (), 1, 0, 4, 1, 1.5e308))
    task = Task(("i", "m", "g"), (), (), ops, init=(1, ()), goal_pos=4)
    for heuristic in ("blind", "max", "ff"):
        result = solve(task, algorithm="astar", heuristic=heuristic)
        assert [n for n, _ in result.plan] == ["direct"] and result.cost == 1.5e308


@pytest.mark.parametrize("seed", range(4))
def test_scaling_every_cost_by_a_power_of_two_changes_no_plan(seed):
    """Invariance: costs ×2^1018 (up to ~1e307 per action) give the same plans, costs scaled exactly."""
    graph = layered_driving_problem(40, 3, seed=seed, goal=("target", "moved", "done", "target")[seed])
    task = ground(graph.problem)
    factor = 2.0 ** 1018
    big = replace(task, operators=tuple(op._replace(cost=op.cost * factor) for op in task.operators),
                  _by_first_pre={})
    assert max(op.cost for op in big.operators) > 1e306
    for algorithm, heuristic, weight in CONFIGS:
        small_result = solve(task, algorithm=algorithm, heuristic=heuristic, weight=weight)
        big_result = solve(big, algorithm=algorithm, heuristic=heuristic, weight=weight)
        assert big_result.status == small_result.status
        assert big_result.plan == small_result.plan
        if small_result.solved:
            assert big_result.cost == pytest.approx(small_result.cost * factor, rel=1e-12)
            assert np.isfinite(big_result.cost)
