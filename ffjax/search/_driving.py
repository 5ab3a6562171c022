"""The packaged driving domain and a generator of layered random driving problems (tests, benchmarks).

``maneuvers(domain)`` reads the domain's maneuver actions (their type fact and cost constant): the
domain file is where those are defined; ``MANEUVER_COST`` is that table for the packaged domain.

The generator builds what the streams would certify: configurations in layers ahead of the ego, each
trajectory ``qi → qj`` between consecutive layers typed by the lanes it connects, its cost J and
duration, and ``checked_traj`` for each obstacle it clears (random coverage).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib import resources
from typing import TYPE_CHECKING

import numpy as np

from ffjax.search._model import And, Atom, BinOp, Domain, FTerm, Num, NumEffect, Problem
from ffjax.search._parse import parse_domain
from ffjax.search._sexpr import PDDLError

__all__ = ["GOALS", "MANEUVER_COST", "DrivingGraph", "Maneuver", "driving_domain", "layered_driving_problem",
           "maneuvers"]

if TYPE_CHECKING:
    MANEUVER_COST: dict[str, float]  # provided by the module __getattr__ below

LANE_WIDTH = 3.5  # m
GOALS = ("target", "moved", "done")


@functools.lru_cache(maxsize=1)
def driving_domain() -> Domain:
    """The packaged ``domains/driving.pddl``, parsed on the first call and cached."""
    path = resources.files("ffjax.search") / "domains" / "driving.pddl"
    return parse_domain(path.read_text(), source="driving.pddl")


@dataclass(frozen=True)
class Maneuver:
    """A maneuver action of a driving domain: it needs ``(<type_fact> ?q1 ?q2)`` and adds
    ``cost`` + the trajectory's J to ``(cost)``."""

    action: str
    type_fact: str
    cost: float


def _maneuver_of(action) -> Maneuver | None:
    if len(action.params) != 2 or not isinstance(action.pre, And):
        return None
    pair = tuple(var for var, _ in action.params)
    atoms = [c.pred for c in action.pre.parts if isinstance(c, Atom) and c.args == pair]
    if "traj" not in atoms:
        return None                                     # not a move along a certified trajectory
    facts = [a for a in atoms if a != "traj" and a.endswith("_traj")]
    constants = [e.expr.left.value for e in action.effects
                 if isinstance(e, NumEffect) and e.op == "increase" and e.term == FTerm("cost")
                 and isinstance(e.expr, BinOp) and e.expr.op == "+" and isinstance(e.expr.left, Num)
                 and e.expr.right == FTerm("traj_cost", pair)]
    if len(facts) != 1 or len(constants) != 1:
        raise PDDLError(f"maneuver action {action.name!r} needs exactly one (<maneuver>_traj ?q1 ?q2) precondition "
                        f"(found {facts}) and one (increase (cost) (+ c (traj_cost ?q1 ?q2))) effect "
                        f"(found {len(constants)})", line=action.line)
    return Maneuver(action.name, facts[0], float(constants[0]))


def maneuvers(domain: Domain) -> dict[str, Maneuver]:
    """The maneuver actions of ``domain`` (those needing ``(traj ?q1 ?q2)``), by action name, in domain order.

    Raises:
        PDDLError: a maneuver action without exactly one type fact or one ``(+ c (traj_cost ...))`` cost.
    """
    found = (_maneuver_of(a) for a in domain.actions)
    return {m.action: m for m in found if m is not None}


def __getattr__(name: str):
    # ``MANEUVER_COST``: the packaged domain's maneuver constants (added to the trajectory cost J), read from
    # driving.pddl on first use (importing the package reads no file).
    if name == "MANEUVER_COST":
        return {action: m.cost for action, m in maneuvers(driving_domain()).items()}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class DrivingGraph:
    """The generator's ground truth: ``edges[(qi, qj)] = (maneuver, J, clears_all_obstacles)``."""

    problem: Problem
    edges: dict[tuple[str, str], tuple[str, float, bool]]
    lane: dict[str, int]  # conf -> 0 (initial lane) or 1 (second lane)
    target: str | None  # conf the goal asks for, if any
    safe_end: frozenset[str] = frozenset()  # confs certified (safe_end q) (goal "done" only)
    goal: str = "target"  # one of GOALS


def _maneuver(rng: np.random.Generator, lane_from: int, lane_to: int, intersection: bool) -> str:
    """The generator's own choice of a maneuver between two lanes (the packaged domain's action names)."""
    if lane_from != lane_to:
        return "left_change" if lane_to == 1 else "right_change"
    options = ["keep_speed", "keep_lane_yield"] + (["overtake"] if lane_from == 1 else []) \
        + (["stop"] if intersection else [])
    return str(rng.choice(options))


def layered_driving_problem(n_confs: int, n_obstacles: int, *, seed: int, p_checked: float = 0.9,
                            out_degree: int = 3, goal: str = "target", front_obs: bool = True,
                            intersection: bool = False, p_safe_end: float = 0.3) -> DrivingGraph:
    """A random layered configuration graph as a driving ``Problem`` (``n_confs`` includes ``q0``).

    ``goal="target"`` asks for ``(ego_at q*)`` and ``(moved_forward)`` with ``q*`` a random last-layer conf
    (multi-step plans); ``goal="moved"`` asks for ``(moved_forward)`` and ``(on_init_lane)`` as the
    original planner does; ``goal="done"`` asks for ``(done)``, reached by ``finish`` at a conf certified
    ``safe_end`` (each non-initial conf with probability ``p_safe_end``). Each edge clears each obstacle
    with probability ``p_checked``.
    """
    if n_confs < 2 or n_obstacles < 0 or out_degree < 1:
        raise ValueError(f"need n_confs >= 2, n_obstacles >= 0, out_degree >= 1; got {n_confs}, {n_obstacles}, "
                         f"{out_degree}")
    if goal not in GOALS:
        raise ValueError(f"goal must be one of {GOALS}, got {goal!r}")
    rng = np.random.default_rng(seed)
    type_fact = {name: m.type_fact for name, m in maneuvers(driving_domain()).items()}
    n_layers = max(1, int(round(np.sqrt(n_confs - 1) / 1.5)))
    layer_of = np.sort(rng.integers(1, n_layers + 1, size=n_confs - 1))
    layers = [["q0"]] + [[f"q{i + 1}" for i in np.flatnonzero(layer_of == k)] for k in range(1, n_layers + 1)]
    layers = [lay for lay in layers if lay]
    lane = {q: int(rng.random() < 0.5) for lay in layers[1:] for q in lay} | {"q0": 0}
    confs = [q for lay in layers for q in lay]
    obstacles = [f"o{k}" for k in range(n_obstacles)]
    init = {("ego_at", "q0"), ("on_init_lane",), ("idle",)} | ({("there_is_front_obs",)} if front_obs else set()) \
        | ({("before_intersection",)} if intersection else set())
    numeric: dict[tuple[str, ...], float] = {("cost",): 0.0, ("curr_time",): 0.0}
    edges: dict[tuple[str, str], tuple[str, float, bool]] = {}
    for depth, (src_layer, dst_layer) in enumerate(zip(layers, layers[1:]), start=1):
        for qi in src_layer:
            for qj in rng.choice(dst_layer, size=min(out_degree, len(dst_layer)), replace=False):
                kind = _maneuver(rng, lane[qi], lane[str(qj)], intersection)
                cleared = rng.random(n_obstacles) < p_checked
                edges[(qi, str(qj))] = (kind, float(rng.uniform(0.0, 3.0)), bool(cleared.all()))
                init |= {("traj", qi, str(qj)), (type_fact[kind], qi, str(qj))}
                init |= {("checked_traj", qi, str(qj), o) for o, ok in zip(obstacles, cleared) if ok}
                numeric[("traj_cost", qi, str(qj))] = edges[(qi, str(qj))][1]
                numeric[("time_of_traj", qi, str(qj))] = float(rng.uniform(2.0, 5.0))
        for q in dst_layer:
            numeric |= {("at_x", q): 20.0 * depth + float(rng.normal(0, 2)), ("at_y", q): -LANE_WIDTH * lane[q],
                        ("at_time", q): 5.0 * depth}
    numeric |= {("at_x", "q0"): 0.0, ("at_y", "q0"): 0.0, ("at_time", "q0"): 0.0}
    for o in obstacles:
        numeric |= {("obst_at_x", o): float(rng.uniform(0, 100)), ("obst_at_y", o): float(rng.uniform(-7, 0))}
    target = str(rng.choice(layers[-1])) if goal == "target" else None
    goal_facts = {"target": [("moved_forward",), ("ego_at", target)], "done": [("done",)],
                  "moved": [("moved_forward",), ("on_init_lane",)]}[goal]
    safe_end = frozenset(q for q in confs[1:] if rng.random() < p_safe_end) if goal == "done" else frozenset()
    init |= {("safe_end", q) for q in safe_end}
    objects = {q: "conf" for q in confs} | {o: "obstacles" for o in obstacles}
    problem = Problem(driving_domain(), objects, frozenset(init), numeric, goal_facts,
                      name=f"layered_c{n_confs}_o{n_obstacles}_s{seed}")
    return DrivingGraph(problem, edges, lane, target, safe_end, goal)
