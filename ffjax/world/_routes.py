"""Routes of CommonRoad planning problems on any lane graph: the lanes the planner's ``WorldView`` carries.

``scenario_route(network, problem)`` asks ``commonroad-route-planner`` for the lanelet route from the
problem's initial state to its goal (goal lanelets, or the lanelets containing the goal shapes) and turns
it into what the planner consumes (``LaneGeometry``): the route *lane* is the lane the route ends in (the
goal lane), extended backwards beside the lanes the route starts on and forwards past the goal, so that a
route that needs a lane change starts on a neighbour of the route lane (the planner's left/right-change
streams bring it over); its same-direction neighbours come from ``lane_geometry``. Where the route lane begins
ahead of the ego (it starts beside the start lane's successor), the start lane's road edges bound the ego until
it does (``approach_edges``: ``LaneGeometry.corridor`` uses them). Where the route lane begins ahead of the ego
*and* the lanes the route starts on turn away from it (a turn into the lane beside the route lane: the route
lane's start, extended backwards straight, says nothing about where the ego is), the lane's path is joined
instead: the start lanes' centre line, a smooth connector across to the route lane, then the route lane
(``_joined_lane``); the route's lane changes up to there are the connector's. Also derived here: the first conflict zone
where the route lane crosses an intersection lanelet that is not part of it, where the goal region begins on
the route lane, and the map's speed limit along the route.

The paper's set-ups do not use this module (their routes are fixed in ``_setups``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
from commonroad.scenario.lanelet import LaneletNetwork

from ._errors import ScenarioError
from ._frenet import project
from ._lanes import (
    LaneGeometry,
    _lanelet,
    approach_edges,
    intersection_lanelets,
    lane_geometry,
    lane_sequence,
    locate_lanelet,
    path_crossing,
    reference_path,
    with_missing_neighbours,
)
from ._reference import ReferencePath, reference_path_from_polyline

__all__ = ["ScenarioRoute", "scenario_route", "route_speed_limit", "goal_positions"]

AHEAD = 150.0          # m of lane kept past the goal lanelet (plans reach beyond the goal region)
CONFLICT_HALF = 4.0    # m: half length of a conflict zone on the route lane around a crossing
#: rad: the start lanes turn away from the route lane when their heading at the ego and the route lane's heading
#: where it begins differ by more than this (USA_Peach-3_1: a right turn into the lane left of the turn's end)
JOIN_TURN = np.pi / 6
#: m of connector per m of lateral offset between the start lanes and the route lane, on each side of the point
#: where the route lane begins (a lane change of 3.5 m over about 20 m)
JOIN_SLOPE = 3.0
#: m: a goal region whose lateral extent holds the route lane's centre line less than this far inside it on
#: either side gets its own lateral target (USA_US101-6_1: a region 1.73 m wide from l = -1.85 to -0.09; the ego
#: on the centre line drove through its length without reaching it). Not more: a target moved 0.73 m towards a
#: car alongside in the next lane (USA_US101-4_1, its region reaching 0.16 m past the centre line) left no
#: candidate at level 3, and the fallback's braking had a follower run into the ego.
GOAL_CENTRE_MARGIN = 0.1


@dataclass(frozen=True)
class ScenarioRoute:
    """A planning problem's route as the planner consumes it.

    Attributes:
        route: the lanelet ids the route planner returned (lane changes are adjacent pairs).
        lanes: ``LaneGeometry`` of the route lane (the lane holding the goal) and its neighbours.
        lane_changes: signed number of lane changes the route needs (+ left, - right).
        conflict_s: (start, end) arclength on ``lanes.path`` of the first crossing with an intersection
            lanelet that is not on the route lane, or None.
        goal_s: arclength on ``lanes.path`` where the goal region begins (inf when the goal has no position).
        goal_s_end: arclength on ``lanes.path`` where it ends (inf when the goal has no position).
        goal_l: the lateral offset (m, on ``lanes.path``) the ego aims for in the goal region: the middle of the
            region's lateral extent where that extent leaves the route lane's centre line less than
            ``GOAL_CENTRE_MARGIN`` m inside it, else None (the lane's centre will do).
    """

    route: tuple[int, ...]
    lanes: LaneGeometry
    lane_changes: int
    conflict_s: tuple[float, float] | None
    goal_s: float
    goal_s_end: float = float("inf")
    goal_l: float | None = None


def goal_positions(goal) -> list:
    """The goal region's position shapes (a goal state may carry none)."""
    shapes = []
    for state in goal.state_list:
        position = getattr(state, "position", None)
        if position is None:
            continue
        shapes.extend(getattr(position, "shapes", None) or [position])
    return shapes


def _planned_route(network: LaneletNetwork, problem, start_id: int) -> list[int]:
    """The route planner's shortest route from ``start_id`` (its first route when none starts there)."""
    from commonroad_route_planner.route_planner import RoutePlanner  # noqa: PLC0415  (slow import)

    try:
        routes = RoutePlanner(network, problem, logging_level=logging.ERROR).plan_routes()
    except (ValueError, KeyError, IndexError, AttributeError) as err:
        raise ScenarioError("route planner", f"no route to the goal ({type(err).__name__}: {err})") from err
    ids = [list(r.lanelet_ids) for r in routes if len(r.lanelet_ids)]
    if not ids:
        raise ScenarioError("route planner", "returned only empty routes")
    length = lambda seq: sum(float(np.linalg.norm(np.diff(_lanelet(network, i).center_vertices, axis=0),  # noqa: E731
                                                  axis=1).sum()) for i in seq)
    mine = [seq for seq in ids if seq[0] == start_id]
    return min(mine or ids, key=length)


def _side(network: LaneletNetwork, a: int, b: int) -> int:
    """+1 when ``b`` is the same-direction left neighbour of ``a``, -1 right, 0 otherwise."""
    lanelet = _lanelet(network, a)
    if lanelet.adj_left == b and lanelet.adj_left_same_direction:
        return 1
    if lanelet.adj_right == b and lanelet.adj_right_same_direction:
        return -1
    return 0


def _sections(network: LaneletNetwork, route: list[int]) -> tuple[list[list[int]], int]:
    """The route's lane sections (successor chains, split at each lane change) and the signed number of lane
    changes."""
    sections, changes = [[route[0]]], 0
    for a, b in zip(route, route[1:]):
        side = _side(network, a, b)
        if side and b not in _lanelet(network, a).successor:
            sections.append([b])
            changes += side
        else:
            sections[-1].append(b)
    return sections, changes


def _route_lane(network: LaneletNetwork, sections: list[list[int]]) -> list[int]:
    """The successor chain of the route's last lane section (``_sections``), extended backwards beside the
    earlier sections and forwards ``AHEAD`` m."""
    lane = list(sections[-1])
    earlier = {i for sec in sections[:-1] for i in sec}
    while True:      # prepend predecessors that run beside the route's earlier sections
        preds = [p for p in _lanelet(network, lane[0]).predecessor if p not in lane]
        beside = [p for p in preds if any(_side(network, e, p) or _side(network, p, e) for e in earlier)]
        if not beside:
            break
        lane.insert(0, beside[0])
    ahead = lane_sequence(network, lane[-1], max_length=AHEAD)
    lane += [i for i in ahead[1:] if i not in lane]
    return lane


def _conflict(network: LaneletNetwork, lanes: LaneGeometry) -> tuple[float, float] | None:
    """First crossing of the route lane with an intersection lanelet off it (not at a shared joint)."""
    on_route = set(lanes.sequence)
    best = None
    for lanelet_id in sorted(intersection_lanelets(network) - on_route):
        lanelet = _lanelet(network, lanelet_id)
        if on_route & (set(lanelet.predecessor) | set(lanelet.successor)):
            continue        # diverges from / merges into the route: shares a joint, not a crossing
        other = reference_path(network, [lanelet_id], smoothing=0.0)
        crossing = path_crossing(lanes.path, other)
        if crossing is not None and (best is None or crossing[0] < best):
            best = crossing[0]
    return None if best is None else (best - CONFLICT_HALF, best + CONFLICT_HALF)


def _goal_points(lanes: LaneGeometry, goal) -> tuple[np.ndarray, np.ndarray]:
    """(s, l) on ``lanes.path`` of the goal shapes' vertices (a circle's centre and its two sides), each
    ``[V]``; empty when the goal has no position."""
    s_all, l_all = [np.zeros(0)], [np.zeros(0)]
    for shape in goal_positions(goal):
        vertices = getattr(shape, "vertices", None)
        if vertices is not None:
            s, l = project(lanes.path, np.asarray(vertices)[:, 0], np.asarray(vertices)[:, 1])
        else:
            s, l = project(lanes.path, np.asarray([shape.center[0]]), np.asarray([shape.center[1]]))
            radius = float(getattr(shape, "radius", 0.0))
            s, l = np.repeat(s, 3), l + np.array([-radius, 0.0, radius])
        s_all.append(np.asarray(s, float))
        l_all.append(np.asarray(l, float))
    return np.concatenate(s_all), np.concatenate(l_all)


def _goal_span(lanes: LaneGeometry, goal) -> tuple[float, float]:
    """(first, last) arclength on ``lanes.path`` of the goal shapes' vertices (centres for circles), m."""
    s, _ = _goal_points(lanes, goal)
    if not len(s):
        return float("inf"), float("inf")
    return float(s.min()), float(s.max())


def _goal_lateral(lanes: LaneGeometry, goal) -> float | None:
    """``ScenarioRoute.goal_l``: the middle of the goal shapes' lateral extent on ``lanes.path`` where the route
    lane's centre line lies less than ``GOAL_CENTRE_MARGIN`` m inside it, else None."""
    _, l = _goal_points(lanes, goal)
    if not len(l) or (l.min() <= -GOAL_CENTRE_MARGIN and l.max() >= GOAL_CENTRE_MARGIN):
        return None
    return float(0.5 * (l.min() + l.max()))


def _hermite(p0: np.ndarray, t0: np.ndarray, p1: np.ndarray, t1: np.ndarray, step: float) -> np.ndarray:
    """``[K, 2]`` points (ends excluded) about ``step`` m apart on the cubic Hermite curve from ``p0`` (unit
    tangent ``t0``) to ``p1`` (``t1``), its tangents scaled by the chord."""
    chord = float(np.linalg.norm(p1 - p0))
    u = np.linspace(0.0, 1.0, max(int(np.ceil(chord / step)), 2) + 1)[1:-1, None]
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
    return h00 * p0 + h10 * chord * t0 + h01 * p1 + h11 * chord * t1


def _tangent(path: ReferencePath, s: float) -> tuple[np.ndarray, np.ndarray]:
    x, y, theta, _, _ = path.interpolate(s)
    return np.array([float(x), float(y)]), np.array([np.cos(float(theta)), np.sin(float(theta))])


def _joined_lane(network: LaneletNetwork, start_ids: list[int], lane: list[int], x: float, y: float,
                 goal_span: tuple[float, float], ds: float = 0.5) -> LaneGeometry | None:
    """The route lane joined onto the lanes the route starts on (the module docstring), or None where the
    ego's start lanes do not turn away from it (``JOIN_TURN``) or the route lane does not begin ahead.

    ``start_ids``: the route's first successor chain (the ego's lanelet first), without the route lane's
    lanelets; ``lane``: the route lane; (x, y): the ego's start, m; ``goal_span``: the goal region's extent on the
    route lane's own path (``_goal_span``; inf without a position). The connector, a cubic Hermite curve, leaves
    the start lanes ``JOIN_SLOPE`` m per m of offset before the point beside the route lane's start (not behind
    the ego) and meets the route lane as far after it (not past the middle of the goal region).
    """
    if not start_ids:
        return None
    start = reference_path(network, start_ids, ds=ds, smoothing=2.0)
    route = reference_path(network, lane, ds=ds, smoothing=2.0)
    s_ego, _ = project(start, x, y)
    s_beside, offset = project(start, route.x[0], route.y[0])
    s_ego, s_beside, offset = float(s_ego), float(s_beside), float(offset)
    _, _, theta_ego, _, _ = start.interpolate(s_ego)
    turn = abs((float(theta_ego) - float(route.theta[0]) + np.pi) % (2 * np.pi) - np.pi)
    if turn <= JOIN_TURN or s_beside <= s_ego:
        return None
    span = JOIN_SLOPE * max(abs(offset), 1.0)
    s_leave = min(max(s_beside - span, s_ego), start.s[-1])
    s_meet = span if not np.isfinite(goal_span[1]) else min(span, max(0.5 * (goal_span[0] + goal_span[1]), ds))
    s_meet = min(s_meet, route.s[-1] - ds)
    p0, t0 = _tangent(start, s_leave)
    p1, t1 = _tangent(route, s_meet)
    before, after = start.s < s_leave, route.s > s_meet
    connector = _hermite(p0, t0, p1, t1, ds)
    xy = np.concatenate([np.stack([start.x[before], start.y[before]], 1), p0[None], connector, p1[None],
                         np.stack([route.x[after], route.y[after]], 1)])
    ids = np.concatenate([start.lanelet_ids[before], np.full(len(connector) + 2, lane[0]), route.lanelet_ids[after]])
    path = reference_path_from_polyline(xy, ds=ds, smoothing=2.0, lanelet_ids=ids)
    driven = set(int(i) for i in start.lanelet_ids[before])
    sequence = [i for i in start_ids if i in driven] + list(lane)
    return lane_geometry(network, sequence, ds=ds, path=path)


def scenario_route(network: LaneletNetwork, problem) -> ScenarioRoute:
    """The route of ``problem`` (a CommonRoad ``PlanningProblem``) on ``network`` (see the module docstring).

    Lanelets whose bounds are one line but which the map leaves unlinked are neighbours here
    (``with_missing_neighbours``). Raises ``ScenarioError`` when the initial state is on no lanelet or no route
    reaches the goal.
    """
    network, _ = with_missing_neighbours(network)
    init = problem.initial_state
    x, y = (float(v) for v in init.position)
    start_id = locate_lanelet(network, x, y, float(getattr(init, "orientation", 0.0)))
    route = _planned_route(network, problem, start_id)
    sections, changes = _sections(network, route)
    lane = _route_lane(network, sections)
    lanes = lane_geometry(network, lane)
    joined = _joined_lane(network, [i for i in sections[0] if i not in lane], lane, x, y,
                          _goal_span(lanes, problem.goal))
    if joined is not None:
        lanes, changes = joined, 0          # the connector makes the route's lane changes
    else:
        # The section the last change onto the route lane starts from (the planner's neighbour lane) may begin
        # where the route lane does not exist yet: its road edges bound the ego there. Earlier sections (two or
        # more changes) lie beyond the lanes the planner models.
        before = [i for i in sections[-2] if i not in lane] if len(sections) > 1 else []
        if before:
            left, right = approach_edges(network, before, lanes.path)
            lanes = replace(lanes, approach_left=left, approach_right=right)
    goal_s, goal_s_end = _goal_span(lanes, problem.goal)
    return ScenarioRoute(route=tuple(route), lanes=lanes, lane_changes=changes,
                         conflict_s=_conflict(network, lanes), goal_s=goal_s, goal_s_end=goal_s_end,
                         goal_l=_goal_lateral(lanes, problem.goal))


def route_speed_limit(network: LaneletNetwork, lanelet_ids) -> float | None:
    """The lowest speed limit (m/s) that the map's traffic signs set on ``lanelet_ids``, or None."""
    from commonroad.scenario.traffic_sign import TrafficSignIDGermany  # noqa: PLC0415

    limits = []
    for lanelet_id in lanelet_ids:
        for sign_id in _lanelet(network, lanelet_id).traffic_signs or ():
            sign = network.find_traffic_sign_by_id(sign_id)
            for element in getattr(sign, "traffic_sign_elements", ()) or ():
                kind = getattr(element.traffic_sign_element_id, "value", "")
                if kind in (TrafficSignIDGermany.MAX_SPEED.value, "R2-1", "274") and element.additional_values:
                    try:
                        limits.append(float(element.additional_values[0]))
                    except ValueError:
                        continue
    limits = [v for v in limits if 0.0 < v < 70.0]
    return min(limits) if limits else None
