"""Best-first tree search over motion primitives (commonroad-search's ``best_first_search``).

One search, four priorities (``SearchConfig.algorithm``):

* ``"ucs"``:   f = g
* ``"gbfs"``:  f = h                 (greedy best-first, commonroad-search's GBFS)
* ``"astar"``: f = g + h
* ``"wastar"``: f = g + weight * h   (weighted A*, weight > 1)

g is the elapsed time in seconds (5 states x 0.1 s per primitive). h, in
seconds, is 0 once the goal is reached, else (``SearchConfig.heuristic``):

* ``"time_to_go"`` (default, the original's): the distance from the footprint
  centre of the segment's last state to the nearest goal-position bounding
  box (per axis, 0 inside) divided by the current speed, i.e. the time to go
  at the current speed (h = inf at standstill outside the box);
* ``"distance"``: that distance divided by a fixed ``v_ref`` (speed no longer
  lowers h; the old GS A*'s Euclidean term);
* ``"route"`` (not in the original; a lane-aware variant in the spirit of the
  tutorial's student heuristic): the time along the episode's route to where
  it enters the goal, driving each curve at most at sqrt(a_lat / kappa), plus
  the lateral offset from the route, plus the time to shed any speed that
  cannot be braked below a curve's limit before the curve.

With no goal position: the time left until the goal's time interval starts
(the original counts it in time steps; here in seconds, the unit of g).

Like the original, ties in f go to the earlier inserted node and successors
of a node are exactly its last primitive's successor list. Departure: the
original is a pure tree search (no closed set, duplicates re-expanded); here,
by default, a successor whose end state falls into an already generated
lattice cell (x, y per ``lattice_cell`` = 2 m, yaw per ``lattice_yaw`` =
0.2 rad, exact speed and steering angle; optionally a time bin
``lattice_time``) is dropped (``lattice_cell = 0`` restores the pure tree).
Measured on the real left turn from its start state (GBFS, time-to-go h):
the pure tree reaches no goal in 50 000 expansions (47 s; every expanded node
drives straight north at 12-20 m/s, h = 1.6-2.5 s), nor does a 1 m / 0.1 rad
lattice in 10 000; the 2 m / 0.2 rad lattice reaches it after 3762 (1.4 s).
Without the steering angle in the key it needed 6630, and it pruned the lane
changes of the 167 set (a straight node claims the cell first). The pruning
is incomplete (a stopped-and-waiting state is pruned by the cell it stopped
in; a 1 s time bin, which keeps it, found no more goals on seeds 1003-1012
and was slower, measured with the steering-free key).

The goal is tested when a node is popped, on the states of its newest
segment; states after the first goal state are trimmed. Budgets: expansions (the one that binds; the
original has none, only its 30 s timeout, kept here as the wall-clock
guard), wall-clock seconds, tree depth;
successors starting after the goal's last admissible time step are pruned.
"""
from __future__ import annotations

import functools
import heapq
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from ffjax.vehicle import EGO_VEHICLE
from ffjax.world import project

if TYPE_CHECKING:
    import commonroad_dc.pycrcc as pycrcc

    from ffjax.world import ReferencePath

from ._checks import GoalTest, ObstacleChecker, boundary_free
from ._primitives import MotionPrimitives

__all__ = ["SearchConfig", "SearchProblem", "SearchResult", "search"]

Status = Literal["goal", "exhausted", "budget"]


@dataclass(frozen=True)
class SearchConfig:
    """Search variant, heuristic, duplicate pruning and budgets (defaults: one full search to the goal).

    The expansion budget, not the wall clock, is meant to bind, so that a run can be repeated exactly
    on another machine or under another load.
    """

    algorithm: Literal["gbfs", "astar", "wastar", "ucs"] = "gbfs"
    weight: float = 3.0            # weighted A*: f = g + weight * h
    max_expansions: int = 10000    # the budget that binds (reproducible); see the module doc for the measurement
    time_budget: float = 30.0      # s of wall-clock time per search (the original's batch timeout): a guard only
    max_depth: int = 100           # primitives (50 s), as commonroad-search's batch config
    partial_depth: int = 2         # a returned partial branch should hold at least this many primitives
    heuristic: Literal["time_to_go", "distance", "route"] = "time_to_go"
    v_ref: float = 20.0            # m/s, speed that turns the "distance" / "route" heuristics into seconds
    lateral_weight: float = 10.0   # "route": metres of progress one metre of lateral offset costs
    route_lat_acc: float = 2.5     # "route": m/s², lateral acceleration that sets the speed limit in curves
    route_decel: float = 4.0       # "route": m/s², braking assumed when judging overspeed before a curve
    lattice_cell: float = 2.0      # m; > 0: prune a successor whose end state falls into an already generated
    lattice_yaw: float = 0.2       # rad;    cell (x, y per lattice_cell, yaw per lattice_yaw, v, t per
    lattice_steer: bool = True     # the key holds the exact steering angle too
    lattice_time: float = 0.0      # s;      lattice_time s); lattice_cell = 0: pure tree; lattice_time = 0: no t

    def __post_init__(self):
        if self.heuristic not in ("time_to_go", "distance", "route"):
            raise ValueError(f"SearchConfig.heuristic: unknown {self.heuristic!r}")
        if self.v_ref <= 0:
            raise ValueError(f"SearchConfig.v_ref must be positive, got {self.v_ref}")
        if self.algorithm not in ("gbfs", "astar", "wastar", "ucs"):
            raise ValueError(f"SearchConfig.algorithm: unknown {self.algorithm!r}")
        if self.algorithm == "wastar" and self.weight <= 1.0:
            raise ValueError(f"SearchConfig.weight: weighted A* needs weight > 1, got {self.weight}")
        if self.max_expansions < 1 or self.time_budget <= 0 or self.max_depth < 1:
            raise ValueError("SearchConfig: max_expansions, time_budget and max_depth must be positive")

    def priority(self, g: np.ndarray, h: np.ndarray) -> np.ndarray:
        if self.algorithm == "gbfs":
            return h
        if self.algorithm == "ucs":
            return g
        return g + (self.weight if self.algorithm == "wastar" else 1.0) * h


@dataclass(frozen=True, eq=False)
class SearchProblem:
    """One search: start (rear axle), goal, primitives, checks.

    ``start`` = (x m, y m, yaw rad, v m/s, steer rad) of the rear axle, with v and steer on the
    primitives' grid; ``first`` the primitives allowed from it; ``start_step`` the absolute time
    step (the goal's time intervals count from the scenario start); obstacle steps are counted
    from ``prediction_step`` (the prediction's t = 0; default ``start_step``).
    """

    primitives: MotionPrimitives
    start: tuple[float, float, float, float, float]
    first: np.ndarray
    goal: GoalTest
    start_step: int = 0
    obstacles: ObstacleChecker | None = None
    boundary: pycrcc.ShapeGroup | None = None  # the road boundary, or None
    ego_length: float = EGO_VEHICLE.length
    ego_width: float = EGO_VEHICLE.width
    rear_to_center: float = 1.4227170936       # b, m (CommonRoad KS convention)
    prediction_step: int | None = None         # absolute step of the prediction's t = 0 (None: start_step)
    route: ReferencePath | None = None         # the path to the goal (the "route" heuristic)
    route_goal_s: float | None = None          # arclength (m) on ``route`` where the goal region begins


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The plan (to the goal, or the most promising branch when ``status != "goal"``).

    ``x, y`` centre position (m), ``yaw`` (rad), ``v`` (m/s), ``steer`` (rad), each ``[S']`` at dt with
    ``[0]`` the start state; ``primitives [D]`` the primitive indices used.
    """

    status: Status
    primitives: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    steer: np.ndarray
    expansions: int
    generated: int
    time: float
    stats: dict = field(default_factory=dict)

    @property
    def reached_goal(self) -> bool:
        return self.status == "goal"


@dataclass
class _Tree:
    """Node storage (parallel lists); node 0 is the start."""

    parent: list = field(default_factory=list)
    prim: list = field(default_factory=list)
    seg: list = field(default_factory=list)      # [5,S] rear x, y, yaw, v, steer of the new states
    step: list = field(default_factory=list)     # absolute time step of the node's last state
    g: list = field(default_factory=list)
    h: list = field(default_factory=list)
    depth: list = field(default_factory=list)
    goal_at: list = field(default_factory=list)  # index into seg of the first goal state, -1 if none

    def add(self, parent, prim, *, seg, step, g, h, depth, goal_at) -> int:
        for name, value in zip(("parent", "prim", "seg", "step", "g", "h", "depth", "goal_at"),
                               (parent, prim, seg, step, g, h, depth, goal_at)):
            getattr(self, name).append(value)
        return len(self.parent) - 1


def _heuristic(problem: SearchProblem, config: SearchConfig, x, y, v, last_step: int) -> np.ndarray:
    """h of segment ends (centre ``x, y`` m, speed ``v`` m/s), seconds (see module doc)."""
    goal = problem.goal
    if not goal.has_position:
        return np.maximum(goal.times[:, 0].min() - last_step, 0.0) * problem.primitives.dt * np.ones(len(x))
    if config.heuristic == "route":
        return _route_heuristic(problem, config, x, y, v)
    distance = goal.distance(x, y)
    if config.heuristic == "distance":
        return distance / config.v_ref
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isclose(v, 0.0), np.where(distance > 0, np.inf, 0.0), distance / np.abs(v))


@functools.lru_cache(maxsize=8)
def _route_profile(route, goal_s: float, v_ref: float, lat_acc: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Route samples ``s [P]`` (m), their speed limit ``v_lim [P]`` = min(v_ref, sqrt(lat_acc / |kappa|))
    and the time to the goal entry ``goal_s`` at that limit ``t_go [P]`` (s). Memoised: one route serves
    every search of an episode (a ``ReferencePath`` hashes by identity)."""
    s = np.asarray(route.s, dtype=np.float64)
    kappa = np.abs(np.asarray(route.kappa, dtype=np.float64))
    v_lim = np.minimum(v_ref, np.sqrt(lat_acc / np.maximum(kappa, 1e-9)))
    dt = np.where(s < goal_s, np.diff(s, append=s[-1]) / v_lim, 0.0)
    return s, v_lim, np.cumsum(dt[::-1])[::-1]


def _route_heuristic(problem: SearchProblem, config: SearchConfig, x, y, v) -> np.ndarray:
    """Time to the goal entry along the route at its curve speed limits, plus the lateral offset
    (``lateral_weight`` metres of route per metre, at v_ref), plus the time needed to shed the speed that
    braking at ``route_decel`` cannot bring under a limit ahead (a greedy search otherwise arrives at a
    curve too fast to turn)."""
    if problem.route is None or problem.route_goal_s is None:
        raise ValueError("SearchConfig.heuristic='route' needs SearchProblem.route and route_goal_s")
    s_route, v_lim, t_go = _route_profile(problem.route, float(problem.route_goal_s), config.v_ref,
                                          config.route_lat_acc)
    s, l = project(problem.route, x, y)
    ahead = np.maximum(s_route[None, :] - s[:, None], 0.0)                       # [n,P]
    reachable = np.sqrt(np.maximum(np.asarray(v)[:, None] ** 2 - 2 * config.route_decel * ahead, 0.0))
    excess = np.where(s_route[None, :] >= s[:, None], reachable - v_lim[None, :], 0.0).max(axis=1)
    return np.interp(s, s_route, t_go) + config.lateral_weight * np.abs(l) / config.v_ref + \
        np.maximum(excess, 0.0) / config.route_decel


def _children(problem: SearchProblem, config: SearchConfig, tree: _Tree, node: int, succ: np.ndarray) -> dict:
    """Place the successor primitives at the node, run all checks, score survivors."""
    p, last = problem.primitives, tree.seg[node][:, -1]
    c, s = np.cos(last[2]), np.sin(last[2])
    px, py = p.x[succ, 1:], p.y[succ, 1:]
    xr, yr = last[0] + c * px - s * py, last[1] + s * px + c * py
    yaw, v, steer = last[2] + p.yaw[succ, 1:], p.v[succ, 1:], p.steer[succ, 1:]
    b = problem.rear_to_center
    xc, yc = xr + b * np.cos(yaw), yr + b * np.sin(yaw)
    steps = tree.step[node] + 1 + np.arange(px.shape[1])
    ok = np.ones(len(succ), dtype=bool)
    if problem.obstacles is not None:
        step0 = problem.start_step if problem.prediction_step is None else problem.prediction_step
        ok &= problem.obstacles.free(xc, yc, yaw, int(steps[0] - step0))
    keep = np.flatnonzero(ok)
    ok[keep] = boundary_free(problem.boundary, xc[keep], yc[keep], yaw[keep],
                             ego_length=problem.ego_length, ego_width=problem.ego_width)
    keep = np.flatnonzero(ok)
    goal_at = problem.goal.first_reached(xc[keep], yc[keep], yaw[keep], v[keep], steer[keep], steps=steps)
    h = np.where(goal_at >= 0, 0.0, _heuristic(problem, config, xc[keep, -1], yc[keep, -1], v[keep, -1],
                                                int(steps[-1])))
    seg = np.stack([xr[keep], yr[keep], yaw[keep], v[keep], steer[keep]], axis=1)   # [n,5,S]
    return dict(prim=succ[keep], seg=seg, h=h, goal_at=goal_at, step=int(steps[-1]),
                g=tree.g[node] + px.shape[1] * p.dt, rejected=int(len(succ) - len(keep)))


def _lattice_key(config: SearchConfig, end: np.ndarray, t: float) -> tuple:
    """The lattice cell of a segment's end state (rear x, y, yaw, v, steer ``[5]``) at time ``t`` (s)."""
    return (int(np.floor(end[0] / config.lattice_cell)), int(np.floor(end[1] / config.lattice_cell)),
            int(np.floor(end[2] / config.lattice_yaw)), round(float(end[3]), 2),
            round(float(end[4]), 2) if config.lattice_steer else 0.0,
            int(t // config.lattice_time) if config.lattice_time > 0 else 0)


def _path(problem: SearchProblem, tree: _Tree, node: int, status: Status, counters: dict) -> SearchResult:
    chain = []
    while node > 0:
        chain.append(node)
        node = tree.parent[node]
    chain.reverse()
    segs = [tree.seg[0]] + [tree.seg[n] for n in chain]
    if status == "goal" and chain:
        segs[-1] = segs[-1][:, :tree.goal_at[chain[-1]] + 1]
    states = np.concatenate(segs, axis=1)
    b = problem.rear_to_center
    x, y = states[0] + b * np.cos(states[2]), states[1] + b * np.sin(states[2])
    return SearchResult(status, np.asarray([tree.prim[n] for n in chain], dtype=np.int64), x, y, states[2],
                        states[3], states[4], counters["expansions"], counters["generated"],
                        time.perf_counter() - counters["t0"],
                        stats=dict(rejected=counters["rejected"], depth=len(chain)))


def _rank(tree: _Tree, node: int, config: SearchConfig) -> tuple:
    """Order of returned branches: goal nodes (h = 0) shallowest first; else long enough first, then
    lowest h, then deepest."""
    if tree.goal_at[node] >= 0:
        return (False, 0.0, tree.depth[node])
    return (tree.depth[node] < config.partial_depth, tree.h[node], -tree.depth[node])


def search(problem: SearchProblem, config: SearchConfig = SearchConfig()) -> SearchResult:
    """Best-first search from ``problem.start`` to ``problem.goal`` (see module doc).

    Returns the goal path (``status="goal"``), or, when the tree is exhausted or a budget runs
    out, the most promising branch found so far: among nodes at least ``partial_depth`` deep
    (if any), the one with the lowest h, deepest on ties (a generated goal node has h = 0, so it
    is returned with ``status="goal"`` even when it was not popped yet).
    """
    counters = dict(expansions=0, generated=0, rejected=0, t0=time.perf_counter())
    tree = _Tree()
    x0, y0, yaw0, v0, steer0 = problem.start
    tree.add(-1, -1, seg=np.array([[x0], [y0], [yaw0], [v0], [steer0]], dtype=np.float64),
             step=problem.start_step, g=0.0, h=np.inf, depth=0, goal_at=-1)
    heap: list = [(0.0, 0, 0)]
    seen: set = set()
    best, status = 0, "exhausted"
    while heap:
        if counters["expansions"] >= config.max_expansions or \
                time.perf_counter() - counters["t0"] > config.time_budget:
            status = "budget"
            break
        _, _, node = heapq.heappop(heap)
        if tree.goal_at[node] >= 0:
            return _path(problem, tree, node, "goal", counters)
        if tree.depth[node] >= config.max_depth or tree.step[node] + 1 > problem.goal.last_step:
            continue
        counters["expansions"] += 1
        succ = problem.first if node == 0 else problem.primitives.successors(tree.prim[node])
        kids = _children(problem, config, tree, node, succ)
        counters["rejected"] += kids["rejected"]
        f = config.priority(np.full(len(kids["h"]), kids["g"]), kids["h"])
        for i in range(len(kids["prim"])):
            if config.lattice_cell > 0:
                key = _lattice_key(config, kids["seg"][i][:, -1], kids["step"] * problem.primitives.dt)
                if key in seen:
                    continue
                seen.add(key)
            child = tree.add(node, int(kids["prim"][i]), seg=kids["seg"][i], step=kids["step"], g=kids["g"],
                             h=float(kids["h"][i]), depth=tree.depth[node] + 1, goal_at=int(kids["goal_at"][i]))
            counters["generated"] += 1
            heapq.heappush(heap, (float(f[i]), child, child))
            if _rank(tree, child, config) < _rank(tree, best, config):
                best = child
    if tree.goal_at[best] >= 0:         # a generated goal node not popped before the budget ran out
        status = "goal"
    return _path(problem, tree, best, status, counters)
