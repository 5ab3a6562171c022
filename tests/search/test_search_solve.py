"""Search on generated driving problems: optimal cost == an independent Dijkstra; every plan validates."""
from __future__ import annotations

import heapq
import math
from collections import defaultdict

import numpy as np
import pytest

from ffjax.search import (
    MANEUVER_COST,
    Problem,
    driving_domain,
    ground,
    layered_driving_problem,
    parse_domain,
    plan,
    solve,
    validate_plan,
)

LANE_AFTER = {"left_change": (0, 1), "right_change": (1, 0), "overtake": (1, 1)}  # required lane -> new lane
NEEDS_FRONT_OBS = ("overtake", "left_change")


def _goal_reached(graph, q: str, lane: int, moved: bool) -> bool:
    if graph.goal == "target":
        return moved and q == graph.target
    if graph.goal == "done":
        return moved and q in graph.safe_end  # then (finish q), cost 0
    return moved and lane == 0


def graph_optimum(graph, *, front_obs: bool, intersection: bool) -> float:
    """Dijkstra over (conf, lane, moved) straight from the generator's edge list (no grounding involved)."""
    out = defaultdict(list)
    for (qi, qj), (kind, j, cleared) in graph.edges.items():
        if cleared and (kind not in NEEDS_FRONT_OBS or front_obs) and (kind != "stop" or intersection) \
                and (kind != "right_change" or not front_obs):
            out[qi].append((qj, kind, MANEUVER_COST[kind] + j))
    start = ("q0", 0, False)
    best, heap = {start: 0.0}, [(0.0, start)]
    while heap:
        d, (q, lane, moved) = heapq.heappop(heap)
        if d > best[(q, lane, moved)]:
            continue
        if _goal_reached(graph, q, lane, moved):
            return d
        for qj, kind, c in out[q]:
            need, new = LANE_AFTER.get(kind, (lane, lane))
            if need != lane:
                continue
            node = (qj, new, True)
            if d + c < best.get(node, math.inf):
                best[node] = d + c
                heapq.heappush(heap, (d + c, node))
    return math.inf


def _cases(count: int, seed: int):
    rng = np.random.default_rng(seed)
    for i in range(count):
        kw = dict(front_obs=bool(rng.random() < 0.7), intersection=bool(rng.random() < 0.3))
        graph = layered_driving_problem(int(rng.integers(5, 201)), int(rng.integers(1, 9)), seed=1000 + i,
                                        p_checked=float(rng.uniform(0.8, 1)), out_degree=int(rng.integers(3, 6)),
                                        goal=str(rng.choice(["target", "moved", "done"])), **kw)
        yield graph, kw


CASES = list(_cases(60, seed=0))


def test_generated_cases_cover_solvable_and_unsolvable():
    optima = [graph_optimum(g, **kw) for g, kw in CASES]
    assert sum(math.isfinite(o) for o in optima) >= 30 and sum(math.isinf(o) for o in optima) >= 3
    assert max(len(g.problem.objects) for g, _ in CASES) > 150


@pytest.mark.parametrize("index", range(len(CASES)))
def test_optimal_cost_matches_dijkstra_and_plans_validate(index):
    graph, kw = CASES[index]
    optimum = graph_optimum(graph, **kw)
    task = ground(graph.problem)
    for algorithm, heuristic in (("astar", "max"), ("astar", "blind")):
        result = solve(task, algorithm=algorithm, heuristic=heuristic)
        if math.isinf(optimum):
            assert result.status == "unsolvable" and result.plan == ()
            continue
        assert result.status == "solved"
        assert result.cost == pytest.approx(optimum, abs=1e-9)
        ok, cost, message = validate_plan(graph.problem, result.plan)  # lifted, independent of grounding
        assert ok, message
        assert cost == pytest.approx(optimum, abs=1e-9)
        assert validate_plan(task, result.plan)[:2] == (True, pytest.approx(optimum))


@pytest.mark.parametrize("algorithm, heuristic, weight", [("wastar", "ff", 1.0), ("wastar", "ff", 3.0),
                                                          ("wastar", "add", 5.0), ("gbfs", "ff", 1.0),
                                                          ("ehc", "ff", 1.0), ("ehc", "add", 3.0)])
def test_satisficing_settings_find_valid_plans(algorithm, heuristic, weight):
    for graph, kw in CASES[:30]:
        optimum = graph_optimum(graph, **kw)
        result = plan(graph.problem, algorithm=algorithm, heuristic=heuristic, weight=weight)
        assert result.status == ("unsolvable" if math.isinf(optimum) else "solved")
        assert set(result.times) >= {"ground", "search"}
        if result.solved:
            ok, cost, message = validate_plan(graph.problem, result.plan)
            assert ok, message
            assert cost == pytest.approx(result.cost) and cost >= optimum - 1e-9


def test_no_collision_free_trajectory_is_unsolvable_without_search():
    # Every trajectory misses a checked_traj fact: grounding leaves no operator and h proves the dead end.
    graph = layered_driving_problem(200, 4, seed=5, p_checked=0.0)
    task = ground(graph.problem)
    assert task.operators == ()
    for algorithm in ("astar", "wastar", "gbfs", "ehc"):
        result = solve(task, algorithm=algorithm)
        assert result.status == "unsolvable" and result.expansions == 0 and math.isinf(result.cost)


def test_budgets_end_the_search_cleanly():
    graph = layered_driving_problem(200, 2, seed=2, p_checked=1.0)
    task = ground(graph.problem)
    assert solve(task, algorithm="astar", heuristic="blind", max_expansions=1).status == "budget"
    assert solve(task, algorithm="astar", heuristic="blind", time_limit=0.0).status == "budget"


def test_zero_obstacles_forall_is_vacuous():
    graph = layered_driving_problem(40, 0, seed=9)
    result = plan(graph.problem, algorithm="astar", heuristic="max")
    assert result.cost == pytest.approx(graph_optimum(graph, front_obs=True, intersection=False))


TRAP = """
(define (domain trap)
  (:requirements :strips :action-costs)
  (:predicates (ok) (m) (g))
  (:functions (total-cost))
  (:action trap :parameters () :precondition (and) :effect (and (m) (not (ok)) (increase (total-cost) 1)))
  (:action finish :parameters () :precondition (and (m) (ok)) :effect (and (g) (increase (total-cost) 1)))
  (:action slow :parameters () :precondition (ok) :effect (and (g) (increase (total-cost) 5))))
"""


def test_ehc_falls_back_to_best_first_when_stuck():
    # h_FF(init) = 2 via trap + finish, so the only helpful action is trap; trap deletes ok, which nothing adds,
    # so its successor is a dead end and EHC is stuck. The fallback finds the real plan: slow, cost 5.
    task = ground(Problem(parse_domain(TRAP), {}, [("ok",)], {("total-cost",): 0.0}, [("g",)],
                          metric=("total-cost",)))
    result = solve(task, algorithm="ehc")
    assert result.status == "solved" and result.plan == (("slow", ()),) and result.cost == 5.0
    assert "ehc" in result.times


def test_validator_reports_the_failing_step():
    graph = layered_driving_problem(30, 2, seed=1, p_checked=1.0)
    result = plan(graph.problem, algorithm="astar", heuristic="max")
    assert result.solved and len(result.plan) >= 2
    ok, cost, message = validate_plan(graph.problem, result.plan[1:])
    assert not ok and math.isinf(cost) and "step 0" in message and "ego_at" in message
    ok, _, message = validate_plan(graph.problem, result.plan[:-1])
    assert not ok and "goal" in message
    ok, _, message = validate_plan(graph.problem, [("fly", ("q0",))])
    assert not ok and "fly" in message
    assert not validate_plan(ground(graph.problem), result.plan[1:])[0]


def test_bad_search_arguments_raise():
    task = ground(layered_driving_problem(10, 1, seed=0).problem)
    with pytest.raises(ValueError, match="algorithm"):
        solve(task, algorithm="dfs")
    with pytest.raises(ValueError, match="weight"):
        solve(task, weight=0.5)
    with pytest.raises(TypeError):
        validate_plan("not a problem", [])


def test_driving_problem_built_in_memory_like_the_planner():
    # What the planner builds each cycle: certified trajectories from q0, goal (done) via finish at a safe end.
    # keep_speed to q1 costs 5 + 0.2; left_change to q2 (not a safe end) then overtake to q3 costs
    # (1 + 0.5) + (3 + 0.4) = 4.9, so the chained plan wins; finish adds nothing.
    dom = driving_domain()
    objects = {"q0": "conf", "q1": "conf", "q2": "conf", "q3": "conf", "o0": "obstacles"}
    init = {("ego_at", "q0"), ("idle",), ("on_init_lane",), ("there_is_front_obs",), ("safe_end", "q1"),
            ("safe_end", "q3")}
    numeric = {("cost",): 0.0, ("curr_time",): 0.0}
    for a, b, kind, j in (("q0", "q1", "keep_speed_traj", 0.2), ("q0", "q2", "left_traj", 0.5),
                          ("q2", "q3", "overtake_traj", 0.4)):
        init |= {("traj", a, b), (kind, a, b), ("checked_traj", a, b, "o0")}
        numeric |= {("traj_cost", a, b): j, ("time_of_traj", a, b): 2.5}
    problem = Problem(dom, objects, init, numeric, [("done",)])
    for algorithm, heuristic in (("astar", "max"), ("wastar", "ff"), ("ehc", "ff")):
        result = plan(problem, algorithm=algorithm, heuristic=heuristic)
        assert result.plan == (("left_change", ("q0", "q2")), ("overtake", ("q2", "q3")), ("finish", ("q3",)))
        assert result.cost == pytest.approx(4.9)
