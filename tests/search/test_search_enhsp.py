"""Cross-check against ENHSP (``-planner opt-hrmax``, cost-optimal) on generated driving problems.

ENHSP reads the PDDL text our writer emits (negative numbers included) and must agree with our optimal
cost. Skipped when java or the up-enhsp jar is absent. Each call starts a JVM (~0.3-0.7 s).
"""
from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest

from ffjax.search import Problem, enhsp_available, layered_driving_problem, parse_domain, plan, run_enhsp

pytestmark = pytest.mark.skipif(not enhsp_available(), reason="ENHSP oracle needs java and the up-enhsp jar")


def _cases(count: int):
    rng = np.random.default_rng(42)
    for i in range(count):
        yield layered_driving_problem(int(rng.integers(5, 41)), int(rng.integers(1, 9)), seed=500 + i,
                                      p_checked=float(rng.uniform(0.8, 1.0)), front_obs=bool(rng.random() < 0.7),
                                      intersection=bool(rng.random() < 0.3),
                                      goal=str(rng.choice(["target", "target", "moved", "done"]))).problem


CASES = list(_cases(50))


def test_cases_include_unsolvable_ones():
    assert any(plan(p, algorithm="astar", heuristic="max").status == "unsolvable" for p in CASES)


@pytest.mark.parametrize("index", range(len(CASES)))
def test_optimal_cost_matches_enhsp(index):
    problem = CASES[index]
    ours = plan(problem, algorithm="astar", heuristic="max")
    theirs = run_enhsp(problem)
    if math.isinf(ours.cost):
        assert ours.status == "unsolvable" and theirs.status == "unsolvable"
    else:
        assert theirs.status == "solved"
        assert ours.cost == pytest.approx(theirs.cost, abs=1e-5)


def test_enhsp_honours_a_fluent_time_budget_like_we_do():
    text = (resources.files("ffjax.search") / "domains" / "driving.pddl").read_text()
    dom = parse_domain(text.replace("(keep_speed_traj ?q1 ?q2) (idle)",
                                    "(keep_speed_traj ?q1 ?q2) (idle) (< (curr_time) 6)", 1))
    base = layered_driving_problem(25, 2, seed=3, p_checked=1.0).problem
    problem = Problem(dom, base.objects, base.init, base.numeric, base.goal)
    ours, theirs = plan(problem, algorithm="astar", heuristic="max"), run_enhsp(problem)
    assert ours.status == theirs.status
    if ours.solved:
        assert ours.cost == pytest.approx(theirs.cost, abs=1e-5)
