"""Grounding: join-based bindings, static pruning, forall expansion, constant folding, numeric conditions."""
from __future__ import annotations

from importlib import resources

import pytest

from ffjax.search import (
    MANEUVER_COST,
    PDDLError,
    Problem,
    driving_domain,
    ground,
    layered_driving_problem,
    maneuvers,
    parse_domain,
    parse_problem,
    solve,
    validate_plan,
)

TYPE_FACT = {"keep_speed": "keep_speed_traj", "keep_lane_yield": "yield_traj", "left_change": "left_traj",
             "right_change": "right_traj", "left_return": "left_traj", "overtake": "overtake_traj",
             "stop": "stop_traj"}


def _expected_ops(graph, *, front_obs: bool, intersection: bool) -> dict:
    """Every edge whose trajectory clears all obstacles and whose static preconditions hold."""
    out = {}
    for (qi, qj), (kind, j, cleared) in graph.edges.items():
        if cleared and (kind not in ("overtake", "left_change") or front_obs) and (kind != "stop" or intersection) \
                and (kind != "right_change" or not front_obs):
            out[(kind, (qi, qj))] = MANEUVER_COST[kind] + j
        # left_return consumes the same left_traj trajectories; its lane precondition is a fluent, so without
        # pruning it grounds wherever its static one (no front obstacle) holds.
        if cleared and kind == "left_change" and not front_obs:
            out[("left_return", (qi, qj))] = MANEUVER_COST["left_return"] + j
    out.update({("finish", (q,)): 0.0 for q in graph.safe_end})
    return out


@pytest.mark.parametrize("n_obstacles, front_obs, intersection", [(4, True, False), (0, False, True),
                                                                    (2, False, False)])
def test_ground_operators_are_exactly_the_certified_edges(n_obstacles, front_obs, intersection):
    # No reachability pruning: the ground operators must be exactly the edges the generator certified, with
    # cost = maneuver constant + J folded from (traj_cost); zero obstacles make the forall vacuously true.
    graph = layered_driving_problem(120, n_obstacles, seed=7, p_checked=0.8, front_obs=front_obs,
                                    intersection=intersection, goal="done")
    assert graph.safe_end
    task = ground(graph.problem, prune=False)
    got = {(op.name, op.args): op.cost for op in task.operators}
    want = _expected_ops(graph, front_obs=front_obs, intersection=intersection)
    assert got.keys() == want.keys()
    assert all(got[k] == pytest.approx(v) for k, v in want.items())
    # cost and curr_time only accumulate: nothing numeric is left in the state
    assert task.variables == () and task.conditions == ()
    # static facts (traj, *_traj, checked_traj, idle) are gone from the fact table
    assert {f[0] for f in task.facts} <= {"ego_at", "moved_forward", "on_init_lane", "on_second_lane", "done"}


def test_reachability_pruning_keeps_only_reachable_operators():
    graph = layered_driving_problem(60, 2, seed=3)
    full, pruned = ground(graph.problem, prune=False), ground(graph.problem)
    assert {op for op in pruned.operators} <= set(full.operators)
    # every pruned-away operator needs a lane flag or a conf the delete relaxation never reaches
    assert solve(full, algorithm="astar", heuristic="max").cost == pytest.approx(
        solve(pruned, algorithm="astar", heuristic="max").cost)


def _variant(old: str, new: str):
    text = (resources.files("ffjax.search") / "domains" / "driving.pddl").read_text()
    assert old in text
    return parse_domain(text.replace(old, new, 1))


def _tiny_problem(domain, *, x2: float, time_limit: float | None = None):
    objects = {"q0": "conf", "q1": "conf", "q2": "conf"}
    init = {("ego_at", "q0"), ("idle",), ("on_init_lane",)}
    numeric = {("cost",): 0.0, ("curr_time",): 0.0, ("at_x", "q0"): 0.0, ("at_x", "q1"): x2, ("at_x", "q2"): 3.0}
    for q, kind, j in (("q1", "keep_speed_traj", 0.0), ("q2", "yield_traj", 0.5)):
        init |= {("traj", "q0", q), (kind, "q0", q)}
        numeric |= {("traj_cost", "q0", q): j, ("time_of_traj", "q0", q): 4.0}
    goal = [("moved_forward",)] + ([("<", ("curr_time",), time_limit)] if time_limit is not None else [])
    return Problem(domain, objects, init, numeric, goal)


def test_static_numeric_precondition_is_folded():
    # keep_speed additionally requires at_x(q2) >= at_x(q1) + 1.0 (static fluents): decided at grounding.
    dom = _variant("(keep_speed_traj ?q1 ?q2) (idle)",
                   "(keep_speed_traj ?q1 ?q2) (idle) (>= (at_x ?q2) (+ (at_x ?q1) 1.0))")
    ok, blocked = ground(_tiny_problem(dom, x2=2.0)), ground(_tiny_problem(dom, x2=-0.5))
    assert [op.name for op in ok.operators] == ["keep_speed", "keep_lane_yield"] and ok.conditions == ()  # no finish
    assert [op.name for op in blocked.operators] == ["keep_lane_yield"]
    assert solve(ok).plan == (("keep_speed", ("q0", "q1")),)
    assert solve(blocked).plan == (("keep_lane_yield", ("q0", "q2")),)


def test_fluent_numeric_precondition_tracks_curr_time():
    # A time budget on curr_time (a fluent) makes curr_time a state variable with Metric-FF-style conditions.
    dom = _variant("(keep_speed_traj ?q1 ?q2) (idle)", "(keep_speed_traj ?q1 ?q2) (idle) (< (curr_time) 10)")
    task = ground(_tiny_problem(dom, x2=2.0))
    assert task.variables == (("curr_time",),) and len(task.conditions) == 1
    result = solve(task)
    assert result.plan == (("keep_speed", ("q0", "q1")),) and result.cost == pytest.approx(5.0)
    # goal curr_time < 3: every trajectory takes 4 s, so no plan exists
    late = ground(_tiny_problem(dom, x2=2.0, time_limit=3.0))
    assert solve(late).status == "unsolvable"
    problem = _tiny_problem(dom, x2=2.0, time_limit=3.0)
    ok, _, message = validate_plan(problem, [("keep_speed", ("q0", "q1"))])
    assert not ok and "goal" in message and "curr_time" in message


_TWO_FACTS = """(define (domain two) (:requirements :strips :typing :universal-preconditions :numeric-fluents)
  (:types thing) (:predicates (a) (b) (p ?x - thing)) (:functions (t))
  (:action make-a :parameters () :precondition (and) :effect (a))
  (:action make-b :parameters () :precondition (and) :effect (b)))"""


def _two_facts_problem(goal: str) -> Problem:
    return parse_problem(f"(define (problem g) (:domain two) (:objects x - thing) (:init (= (t) 0)) (:goal {goal}))",
                         parse_domain(_TWO_FACTS))


def test_a_nested_conjunction_in_the_goal_is_grounded():
    # Regression: the conjuncts of an inner (and ...) were dropped, so a plan reaching only (a) was returned.
    nested, flat = _two_facts_problem("(and (a) (and (b)))"), _two_facts_problem("(and (a) (b))")
    assert ground(nested).goal_pos == ground(flat).goal_pos
    plan = solve(ground(nested)).plan
    assert sorted(name for name, _ in plan) == ["make-a", "make-b"]
    assert validate_plan(nested, plan)[0] and not validate_plan(nested, [("make-a", ())])[0]


@pytest.mark.parametrize("goal", ["(forall (?x - thing) (p ?x))", "(not (and (a)))", "(not (< (t) 3))"])
def test_an_unsupported_goal_condition_is_a_pddl_error(goal):
    # Regression: a forall goal raised TypeError; a negated conjunction or comparison failed deep in grounding.
    with pytest.raises(PDDLError, match="unsupported goal condition"):
        _two_facts_problem(goal)


def test_undefined_static_value_drops_the_instance():
    problem = _tiny_problem(driving_domain(), x2=2.0)
    numeric = {k: v for k, v in problem.numeric.items() if k != ("traj_cost", "q0", "q1")}
    task = ground(Problem(problem.domain, problem.objects, problem.init, numeric, problem.goal))
    assert [op.name for op in task.operators] == ["keep_lane_yield"]


def test_unsupported_numeric_effect_raises_naming_the_action():
    dom = _variant("(increase (cost) (+ 5 (traj_cost ?q1 ?q2)))", "(increase (cost) (curr_time))")
    with pytest.raises(PDDLError, match="keep_speed"):
        ground(_tiny_problem(dom, x2=2.0))


def test_join_does_not_enumerate_the_cross_product():
    # 400 confs, ~1200 edges: the cross product would be 6 x 400^2 = 960k bindings; the join touches only facts.
    graph = layered_driving_problem(400, 4, seed=11)
    task = ground(graph.problem, prune=False)
    assert len(task.operators) <= len(graph.edges)


def test_maneuvers_reads_type_facts_and_paper_costs_from_the_domain():
    found = maneuvers(driving_domain())
    assert {name: m.type_fact for name, m in found.items()} == TYPE_FACT           # finish is no maneuver
    assert {name: m.cost for name, m in found.items()} == {"keep_speed": 5.0, "keep_lane_yield": 10.0,
                                                           "left_change": 1.0, "right_change": 1.0,
                                                           "left_return": 1.0,
                                                           "overtake": 3.0, "stop": 20.0}
    assert dict(MANEUVER_COST) == {name: m.cost for name, m in found.items()}


@pytest.mark.parametrize("pre, cost, message", [
    ("(traj ?a ?b) (yield_traj ?a ?b) (stop_traj ?a ?b)", "(+ 4 (traj_cost ?a ?b))", "exactly one"),
    ("(traj ?a ?b) (yield_traj ?a ?b)", "(traj_cost ?a ?b)", "found 0"),
])
def test_a_malformed_maneuver_action_names_itself(pre, cost, message):
    text = (resources.files("ffjax.search") / "domains" / "driving.pddl").read_text()
    head, tail = text.rsplit(")", 1)
    action = f"(:action odd :parameters (?a - conf ?b - conf) :precondition (and {pre}) " \
             f":effect (and (increase (cost) {cost})))"
    with pytest.raises(PDDLError, match=f"'odd'.*{message}"):
        maneuvers(parse_domain(head + action + ")" + tail))
