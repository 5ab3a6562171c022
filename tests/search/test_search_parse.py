"""PDDL text I/O: the packaged driving domain, round trips, and errors naming line and symbol."""
from __future__ import annotations

import re
from importlib import resources

import pytest

from ffjax.search import (
    PDDLError,
    Problem,
    driving_domain,
    layered_driving_problem,
    parse_domain,
    parse_problem,
    write_domain,
    write_problem,
)

DRIVING_TEXT = (resources.files("ffjax.search") / "domains" / "driving.pddl").read_text()


def test_driving_domain_contents_and_cache():
    dom = driving_domain()
    assert dom is driving_domain()  # parsed once, cached
    assert set(dom.types) == {"conf", "obstacles"}
    assert [a.name for a in dom.actions] == ["keep_speed", "keep_lane_yield", "left_change", "right_change",
                                             "left_return", "overtake", "stop", "finish"]
    for name in ("ego_at", "traj", "next", "checked_traj", "idle", "moved_forward", "there_is_front_obs",
                 "on_init_lane", "on_second_lane", "before_intersection", "safe_end", "done", "yield_traj",
                 "keep_speed_traj", "overtake_traj", "left_traj", "right_traj", "stop_traj"):
        assert name in dom.predicates
    assert dom.predicates["checked_traj"] == ("conf", "conf", "obstacles")
    for name in ("cost", "curr_time", "time_of_traj", "traj_cost", "at_x", "at_y", "at_time", "obst_at_x",
                 "obst_at_y"):
        assert name in dom.functions
    assert set(dom.requirements) == {":strips", ":typing", ":negative-preconditions", ":universal-preconditions",
                                     ":fluents"}


def test_driving_domain_parses_with_the_pddl_package():
    pytest.importorskip("pddl")
    from pddl.parser.domain import DomainParser

    parsed = DomainParser()(DRIVING_TEXT)
    assert sorted(a.name for a in parsed.actions) == sorted(a.name for a in driving_domain().actions)


def test_domain_round_trip():
    dom = driving_domain()
    again = parse_domain(write_domain(dom))
    assert again.predicates == dom.predicates and again.functions == dom.functions and again.types == dom.types
    assert [a.pre for a in again.actions] == [a.pre for a in dom.actions]
    assert [a.effects for a in again.actions] == [a.effects for a in dom.actions]


def test_problem_round_trip_with_negative_numbers():
    problem = layered_driving_problem(15, 3, seed=4).problem
    text = write_problem(problem)
    assert "-3.500000" in text and "e-" not in text  # plain negatives, fixed decimals
    again = parse_problem(text, problem.domain)
    assert again.init == problem.init and again.objects == problem.objects and again.goal == problem.goal
    assert again.numeric.keys() == problem.numeric.keys()
    assert all(abs(again.numeric[k] - v) <= 1e-6 for k, v in problem.numeric.items())
    assert again.metric == problem.metric


BAD_DOMAIN = """(define (domain bad)
  (:requirements :strips :typing)
  (:types conf)
  (:predicates (at ?q - conf) (link ?a - conf ?b - conf))
  (:action move
    :parameters (?a - conf ?b - conf)
    :precondition (and (at ?a) {pre})
    :effect (and (at ?b) (not (at ?a)))))
"""


@pytest.mark.parametrize("pre, line, symbol", [
    ("(lnk ?a ?b)", 7, "unknown predicate 'lnk'"),
    ("(link ?a)", 7, "'link' takes 2 argument(s), got 1"),
    ("(link ?a ?c)", 7, "undeclared variable '?c'"),
    ("(or (link ?a ?b) (at ?b))", 7, "unsupported connective 'or'"),
])
def test_bad_domain_text_names_line_and_symbol(pre, line, symbol):
    with pytest.raises(PDDLError, match=f":{line}: .*{re.escape(symbol)}") as info:
        parse_domain(BAD_DOMAIN.format(pre=pre), source="bad.pddl")
    assert info.value.line == line


def test_undefined_type_and_unbalanced_parentheses():
    text = BAD_DOMAIN.format(pre="(link ?a ?b)").replace("?b - conf)\n", "?b - road)\n")
    with pytest.raises(PDDLError, match=r":6: undefined type 'road'"):
        parse_domain(text)
    with pytest.raises(PDDLError, match="unbalanced"):
        parse_domain(BAD_DOMAIN.format(pre="(link ?a ?b"))


def test_bad_problem_text_names_line_and_symbol():
    dom = driving_domain()
    good = write_problem(layered_driving_problem(5, 1, seed=0).problem)
    lines = good.splitlines()
    init_at = lines.index("  (:init") + 2  # 1-based line of the first init fact
    for bad, symbol in (("(ego_at q99)", "unknown object 'q99'"), ("(flying q0)", "unknown predicate 'flying'"),
                        ("(traj q0)", "'traj' takes 2 argument")):
        text = "\n".join(lines[:init_at - 1] + ["    " + bad] + lines[init_at - 1:])
        with pytest.raises(PDDLError, match=f"prob.pddl:{init_at}: .*{re.escape(symbol)}"):
            parse_problem(text, dom, source="prob.pddl")


@pytest.mark.parametrize("kwargs, symbol", [
    (dict(init=[("flying", "q0")]), "unknown predicate 'flying'"),
    (dict(init=[("traj", "q0")]), "'traj' takes 2"),
    (dict(init=[("ego_at", "q7")]), "unknown object 'q7'"),
    (dict(init=[("ego_at", "o0")]), "not a 'conf'"),
    (dict(numeric={("speed", "q0"): 1.0}), "unknown function 'speed'"),
    (dict(numeric={("at_x", "q0"): float("nan")}), "not finite"),
    (dict(goal=[("ego_at", "q0", "q1")]), "'ego_at' takes 1"),
    (dict(objects={"q0": "conf", "o0": "truck"}), "undefined type 'truck'"),
])
def test_in_memory_problem_validation(kwargs, symbol):
    base = dict(objects={"q0": "conf", "o0": "obstacles"}, init=[("ego_at", "q0")], numeric={("cost",): 0.0},
                goal=[("moved_forward",)])
    with pytest.raises(PDDLError, match=re.escape(symbol)):
        Problem(driving_domain(), **{**base, **kwargs})


def test_metric_defaults_to_cost_and_goal_items():
    p = Problem(driving_domain(), {"q0": "conf"}, [("ego_at", "q0")], {("cost",): 0.0, ("curr_time",): 0.0},
                [("moved_forward",), ("not", ("on_second_lane",)), ("<", ("curr_time",), 10.0)])
    assert "(:metric minimize (cost))" in write_problem(p)
    assert "(not (on_second_lane))" in write_problem(p) and "(< (curr_time) 10.000000)" in write_problem(p)


def test_import_reads_no_files(tmp_path):
    # Nothing happens at import: with open() patched to raise, importing ffjax.search still works and the
    # packaged domain is only read on the first driving_domain() call.
    import subprocess
    import sys

    code = ("import builtins, io\n"
            "def deny(*a, **k): raise AssertionError(f'file read at import: {a}')\n"
            "real = builtins.open; builtins.open = io.open = deny\n"
            "import ffjax.search as s\n"
            "builtins.open = io.open = real\n"
            "assert s.driving_domain().name == 'driving'\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
