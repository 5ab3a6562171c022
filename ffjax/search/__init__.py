"""ffjax.search: a compact FF planner for PDDL2.1 (numeric fluents), built for per-cycle use in the planner.

Text → ``Domain``/``Problem`` (or a ``Problem`` built in memory from stream outputs) → ``ground`` →
``Task`` → ``solve`` (weighted A*, A*, GBFS, EHC with h_FF/h_add/h_max) → ``SearchResult``;
``validate_plan`` re-checks any plan, ``run_enhsp`` cross-checks against ENHSP. See DESIGN.md.
"""
from typing import TYPE_CHECKING

from ffjax.search._driving import DrivingGraph, Maneuver, driving_domain, layered_driving_problem, maneuvers
from ffjax.search._enhsp import EnhspResult, enhsp_available, run_enhsp
from ffjax.search._ground import ground
from ffjax.search._heuristics import Heuristic, make_heuristic
from ffjax.search._model import Action, Domain, Problem, goal_from_items
from ffjax.search._parse import parse_domain, parse_problem
from ffjax.search._plan import plan
from ffjax.search._search import SearchResult, solve
from ffjax.search._sexpr import PDDLError
from ffjax.search._task import NumCondition, Operator, State, Task
from ffjax.search._validate import validate_plan
from ffjax.search._write import write_domain, write_problem

if TYPE_CHECKING:
    MANEUVER_COST: dict[str, float]  # provided by the module __getattr__ below

__all__ = [
    "MANEUVER_COST", "Action", "Domain", "DrivingGraph", "EnhspResult", "Heuristic", "Maneuver", "NumCondition",
    "Operator", "PDDLError", "Problem", "SearchResult", "State", "Task", "driving_domain", "enhsp_available",
    "goal_from_items", "ground", "layered_driving_problem", "make_heuristic", "maneuvers", "parse_domain",
    "parse_problem", "plan", "run_enhsp", "solve", "validate_plan", "write_domain", "write_problem",
]


def __getattr__(name: str):
    # MANEUVER_COST (action -> maneuver constant of the packaged domain) is read from driving.pddl on first use.
    if name == "MANEUVER_COST":
        from ffjax.search import _driving
        return _driving.MANEUVER_COST
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
