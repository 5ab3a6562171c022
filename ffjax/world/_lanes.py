"""Lanelet sequences, neighbour lanes, lane widths and intersection distances.

Everything here reads a commonroad-io ``LaneletNetwork`` and returns plain
numbers, lanelet ids and ``ReferencePath`` objects.
"""
from __future__ import annotations

import copy
from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork

from ._errors import ScenarioError
from ._frenet import project
from ._reference import ReferencePath, reference_path_from_polyline

__all__ = ["LaneGeometry", "lane_sequence", "route_to", "neighbour_sequence", "reference_path",
           "lane_width", "lane_edges", "approach_edges", "intersection_lanelets", "distance_to_intersection",
           "path_crossing", "lane_geometry", "locate_lanelet"]


def _lanelet(network: LaneletNetwork, lanelet_id: int) -> Lanelet:
    lanelet = network.find_lanelet_by_id(lanelet_id)
    if lanelet is None:
        raise ScenarioError("lanelet network", f"no lanelet with id {lanelet_id}")
    return lanelet


def _heading_change(a: Lanelet, b: Lanelet) -> float:
    ta = a.center_vertices[-1] - a.center_vertices[-2]
    tb = b.center_vertices[-1] - b.center_vertices[0]
    ang = np.arctan2(tb[1], tb[0]) - np.arctan2(ta[1], ta[0])
    return float(abs((ang + np.pi) % (2 * np.pi) - np.pi))


def _length(lanelet: Lanelet) -> float:
    return float(np.linalg.norm(np.diff(lanelet.center_vertices, axis=0), axis=1).sum())


def lane_sequence(network: LaneletNetwork, start_id: int, *, max_length: float = 1000.0,
                  prefer: tuple[int, ...] = ()) -> list[int]:
    """Follow successors from ``start_id``: prefer ids in ``prefer``, else the straightest successor."""
    seq = [start_id]
    length = _length(_lanelet(network, start_id))
    while length < max_length:
        current = _lanelet(network, seq[-1])
        succ: list[int] = [i for i in current.successor if i not in seq]
        if not succ:
            break
        chosen = [i for i in succ if i in prefer]
        nxt = chosen[0] if chosen else min(succ, key=lambda i: _heading_change(current, _lanelet(network, i)))
        seq.append(nxt)
        length += _length(_lanelet(network, nxt))
    return seq


def route_to(network: LaneletNetwork, start_id: int, goal_ids) -> list[int]:
    """Shortest (by lanelet length) successor route from ``start_id`` to any of ``goal_ids``; lane
    changes are not part of a route. Raises ``ScenarioError`` when none exists."""
    goals = set(goal_ids)
    best = {start_id: 0.0}
    parent: dict[int, int] = {}
    queue = deque([start_id])
    while queue:
        cur = queue.popleft()
        for nxt in _lanelet(network, cur).successor:
            cost = best[cur] + _length(_lanelet(network, cur))
            if cost < best.get(nxt, np.inf):
                best[nxt], parent[nxt] = cost, cur
                queue.append(nxt)
    reached = [g for g in goals if g in best]
    if not reached:
        raise ScenarioError("lanelet network", f"no successor route from lanelet {start_id} to {sorted(goals)}")
    node = min(reached, key=lambda g: best[g])
    route = [node]
    while route[-1] != start_id:
        route.append(parent[route[-1]])
    return route[::-1]


def _adjacent(lanelet: Lanelet, side: str) -> int | None:
    if side == "left" and lanelet.adj_left is not None and lanelet.adj_left_same_direction:
        return lanelet.adj_left
    if side == "right" and lanelet.adj_right is not None and lanelet.adj_right_same_direction:
        return lanelet.adj_right
    return None


#: m: two lanelet bounds are one (a shared lane marking) when their ends and midpoints lie this close
SHARED_BOUND_TOL = 0.05
#: m: the grid cell bound start points are hashed into; ≥ SHARED_BOUND_TOL, so two points within it are in the
#: same or neighbouring cells
_BOUND_CELL = 1.0


def _bound_key(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A bound's first, middle (by arclength) and last point, ``[2]`` each, m."""
    seg = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    mid = np.array([np.interp(0.5 * s[-1], s, vertices[:, k]) for k in range(2)])
    return vertices[0], mid, vertices[-1]


def missing_neighbours(network: LaneletNetwork) -> list[tuple[int, int]]:
    """``(left, right)`` pairs of lanelets whose bounds are one line (the left lanelet's right bound is the right
    one's left bound, in the same direction: ends and arclength midpoints within ``SHARED_BOUND_TOL``) but
    whose adjacency the map leaves out on both sides. DEU_Muc-2_1 has two such parallel lanelets, the ego
    on one and the goal on the other: without the link no route reaches the goal."""
    lefts: dict[tuple[int, int], list[tuple[int, tuple]]] = {}
    for lanelet in network.lanelets:
        key = _bound_key(np.asarray(lanelet.left_vertices, float))
        lefts.setdefault(tuple(np.round(key[0] / _BOUND_CELL).astype(int)), []).append((lanelet.lanelet_id, key))
    pairs = []
    for lanelet in network.lanelets:
        if lanelet.adj_right is not None:
            continue
        key = _bound_key(np.asarray(lanelet.right_vertices, float))
        cell = np.round(key[0] / _BOUND_CELL).astype(int)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for other_id, other in lefts.get((int(cell[0]) + dx, int(cell[1]) + dy), ()):
                    if other_id == lanelet.lanelet_id or _lanelet(network, other_id).adj_left is not None:
                        continue
                    if all(np.linalg.norm(a - b) <= SHARED_BOUND_TOL for a, b in zip(key, other)):
                        pairs.append((lanelet.lanelet_id, other_id))
    return pairs


def with_missing_neighbours(network: LaneletNetwork) -> tuple[LaneletNetwork, list[tuple[int, int]]]:
    """``network`` with the same-direction adjacency of ``missing_neighbours`` filled in (a copy; ``network``
    itself when none is missing) and the pairs it filled in."""
    pairs = missing_neighbours(network)
    if not pairs:
        return network, []
    linked = copy.deepcopy(network)
    for left_id, right_id in pairs:
        left, right = _lanelet(linked, left_id), _lanelet(linked, right_id)
        left.adj_right, left.adj_right_same_direction = right_id, True
        right.adj_left, right.adj_left_same_direction = left_id, True
    return linked, pairs


def neighbour_sequence(network: LaneletNetwork, sequence: list[int], side: str) -> list[int]:
    """The same-direction neighbour lane of ``sequence`` on ``side`` ("left"/"right"), as a lanelet
    sequence starting beside the first lanelet that has such a neighbour; [] if there is none."""
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    for lanelet_id in sequence:
        adj = _adjacent(_lanelet(network, lanelet_id), side)
        if adj is not None:
            beside = {a for i in sequence if (a := _adjacent(_lanelet(network, i), side)) is not None}
            return lane_sequence(network, adj, prefer=tuple(beside))
    return []


STRAIGHT_SMOOTHING = 8.0    # m, for nearly straight routes (all curvature below STRAIGHT_KAPPA)
STRAIGHT_KAPPA = 0.02       # 1/m (radius 50 m)


def reference_path(network: LaneletNetwork, sequence: list[int], *, ds: float = 0.5,
                   smoothing: float | Literal["auto"] = "auto") -> ReferencePath:
    """``ReferencePath`` along the centre lines of a lanelet sequence.

    ``smoothing`` is the Gaussian smoothing of the centre line in metres; ``"auto"`` uses 2 m, and
    ``STRAIGHT_SMOOTHING`` for routes without turns (|κ| < ``STRAIGHT_KAPPA`` everywhere): recorded
    highway maps have jagged vertices whose curvature noise would otherwise reach the jerk of every
    trajectory planned in their Frenet frame.
    """
    if smoothing == "auto":
        path = reference_path(network, sequence, ds=ds, smoothing=2.0)
        if np.abs(path.kappa).max() >= STRAIGHT_KAPPA:
            return path
        smoothing = STRAIGHT_SMOOTHING
    if not sequence:
        raise ScenarioError("lanelet network", "empty lanelet sequence")
    pts, ids = [], []
    for lanelet_id in sequence:
        centre = _lanelet(network, lanelet_id).center_vertices
        pts.append(centre)
        ids.append(np.full(len(centre), lanelet_id))
    return reference_path_from_polyline(np.concatenate(pts), ds=ds, smoothing=smoothing,
                                        lanelet_ids=np.concatenate(ids))


def lane_width(network: LaneletNetwork, lanelet_id: int) -> float:
    """Median distance between the left and right boundary vertices, m."""
    lanelet = _lanelet(network, lanelet_id)
    n = min(len(lanelet.left_vertices), len(lanelet.right_vertices))
    return float(np.median(np.linalg.norm(lanelet.left_vertices[:n] - lanelet.right_vertices[:n], axis=1)))


#: m, the boundary polylines are resampled at this step before they are projected (recorded highway lanelets
#: have vertices 100 m apart, between which a taper would be invisible).
EDGE_STEP = 1.0


def lane_edges(network: LaneletNetwork, sequence: list[int], path: ReferencePath, *,
               owned_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Where the lane's boundaries lie along ``path`` (normally the lane's own reference path).

    Returns ``(left, right)``, each ``[P]``: the Frenet offset l (m, positive to the left) of the left and the
    right boundary of the lanelets in ``sequence`` at every point of ``path``, from the boundary vertices
    resampled every ``EDGE_STEP`` m and projected onto ``path``; beyond the boundaries' ends the nearest value
    holds. ``owned_only``: each lanelet's boundary counts only on the stretch of ``path`` it owns
    (``_owned_boundary``; for a path that leaves a lanelet sideways, a joined route's connector). A lane that
    narrows (a taper, a merge) narrows here, unlike ``lane_width``'s one median width.
    """
    edges = []
    for side in ("left_vertices", "right_vertices"):
        if owned_only:
            s, l = _owned_boundary(network, sequence, side, path)
        else:
            s, l, _ = _projected_boundary(np.concatenate([getattr(_lanelet(network, i), side) for i in sequence]),
                                          path)
        order = np.argsort(s, kind="stable")
        edges.append(np.interp(path.s, s[order], l[order]))
    return edges[0], edges[1]


def _owned_boundary(network: LaneletNetwork, sequence: list[int], side: str, path: ReferencePath
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(s, l)``: the ``side`` boundary (``"left_vertices"`` / ``"right_vertices"``) of ``sequence``'s lanelets as
    one polyline, resampled and projected onto ``path`` (``_projected_boundary``), each lanelet's points kept only
    on the stretch of ``path`` that lanelet owns (``path.segments``, ± ``EDGE_STEP``): where a path leaves a
    lanelet sideways (a connector into the lane beside it), the rest of that lanelet's boundary lies across the
    path, not beside it. Along a plain successor chain every point lies on its own lanelet's stretch."""
    owned: dict[int, list[tuple[float, float]]] = {}
    for lanelet_id, start, end in path.segments:
        owned.setdefault(int(lanelet_id), []).append((start - EDGE_STEP, end + EDGE_STEP))
    pieces = [np.asarray(getattr(_lanelet(network, i), side), float) for i in sequence]
    labels = np.concatenate([np.full(len(p), i) for p, i in zip(pieces, sequence)])
    s, l, vertex = _projected_boundary(np.concatenate(pieces), path)
    point_labels = labels[vertex]
    keep = np.ones(len(s), bool)
    for lanelet_id in set(sequence) & set(owned):
        inside = np.zeros(len(s), bool)
        for lo, hi in owned[lanelet_id]:
            inside |= (s >= lo) & (s <= hi)
        keep &= (point_labels != lanelet_id) | inside
    return (s[keep], l[keep]) if keep.sum() >= 2 else (s, l)


def _projected_boundary(xy: np.ndarray, path: ReferencePath) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(s, l, vertex)``, each ``[Q]``: the boundary polyline ``xy`` (``[V, 2]``) resampled every ``EDGE_STEP`` m
    and projected onto ``path`` (before the path's start and past its end the projection extrapolates), and the
    index into ``xy`` of the vertex each point follows."""
    distinct = np.flatnonzero(np.concatenate([[True], np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-6]))
    xy = xy[distinct]
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    dense = np.linspace(0.0, along[-1], max(int(np.ceil(along[-1] / EDGE_STEP)) + 1, 2))
    s, l = project(path, np.interp(dense, along, xy[:, 0]), np.interp(dense, along, xy[:, 1]))
    follows = np.clip(np.searchsorted(along, dense, side="right") - 1, 0, len(along) - 1)
    return np.asarray(s, float), np.asarray(l, float), distinct[follows]


def approach_edges(network: LaneletNetwork, lanelet_ids, path: ReferencePath) -> tuple[np.ndarray, np.ndarray]:
    """The road's edges beside the lanes a route drives *before* its route lane, on the route lane's ``path``.

    A route that starts with a lane change can start where the route lane does not exist yet (it begins
    ahead, beside the start lane's successor; an on-ramp may lie beyond a gore on that side). There the
    route lane's own edges say nothing; what bounds the ego is its start lane. Returns ``(left, right)``,
    each ``[Q, 2]`` rows (s, l) in m: the left (right) boundary of every lanelet in ``lanelet_ids`` that has no
    same-direction neighbour on its left (right), resampled and projected onto ``path``; ``[0, 2]`` when none.
    """
    found: dict[str, list[np.ndarray]] = {"left": [], "right": []}
    for lanelet_id in lanelet_ids:
        lanelet = _lanelet(network, lanelet_id)
        for side in ("left", "right"):
            if getattr(lanelet, f"adj_{side}") is not None and getattr(lanelet, f"adj_{side}_same_direction"):
                continue
            s, l, _ = _projected_boundary(np.asarray(getattr(lanelet, f"{side}_vertices"), float), path)
            found[side].append(np.stack([s, l], axis=1))
    left, right = (np.concatenate(found[k]) if found[k] else np.zeros((0, 2)) for k in ("left", "right"))
    return left, right


def intersection_lanelets(network: LaneletNetwork) -> set[int]:
    """Lanelets inside intersections: the successors (left/straight/right) of every incoming."""
    inside: set[int] = set()
    for intersection in network.intersections:
        for incoming in intersection.incomings:
            for group in (incoming.successors_left, incoming.successors_straight, incoming.successors_right):
                inside |= set(group or ())
    return inside


def distance_to_intersection(network: LaneletNetwork, path: ReferencePath, s: float) -> float:
    """Arclength from ``s`` to the next intersection entry or stop line along ``path`` (inf if none)."""
    inside = intersection_lanelets(network)
    for lanelet_id, start, end in path.segments:
        if end <= s:
            continue
        if lanelet_id in inside:
            return max(start - s, 0.0)
        stop = _lanelet(network, lanelet_id).stop_line
        if stop is not None and stop.start is not None:
            s_stop, _ = project(path, stop.start[0], stop.start[1])
            if s_stop >= s:
                return float(s_stop - s)
    return float("inf")


def path_crossing(a: ReferencePath, b: ReferencePath) -> tuple[float, float] | None:
    """First crossing of two paths' centre lines: (s on a, s on b), or None."""
    pa = np.stack([a.x, a.y], 1)
    pb = np.stack([b.x, b.y], 1)
    for i in range(len(pa) - 1):
        p, r = pa[i], pa[i + 1] - pa[i]
        q, sv = pb[:-1], pb[1:] - pb[:-1]
        denom = r[0] * sv[:, 1] - r[1] * sv[:, 0]
        ok = np.abs(denom) > 1e-12
        qp = q - p
        t = np.where(ok, (qp[:, 0] * sv[:, 1] - qp[:, 1] * sv[:, 0]) / np.where(ok, denom, 1), -1)
        u = np.where(ok, (qp[:, 0] * r[1] - qp[:, 1] * r[0]) / np.where(ok, denom, 1), -1)
        hit = np.flatnonzero(ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1))
        if len(hit):
            j = hit[0]
            return float(a.s[i] + t[j] * a.ds), float(b.s[j] + u[j] * b.ds)
    return None


def _nearest_lanelet(network: LaneletNetwork, x: float, y: float) -> tuple[int, float] | None:
    """(id, distance in m) of the lanelet whose polygon lies nearest to (x, y); None for an empty network."""
    from shapely.geometry import Point  # noqa: PLC0415  (shapely comes with commonroad-io)

    if not network.lanelets:
        return None
    point = Point(x, y)
    distance, lanelet_id = min((float(lanelet.polygon.shapely_object.distance(point)), int(lanelet.lanelet_id))
                               for lanelet in network.lanelets)
    return lanelet_id, distance


def locate_lanelet(network: LaneletNetwork, x: float, y: float, yaw: float | None = None) -> int:
    """The lanelet containing (x, y), preferring the one whose direction best matches ``yaw``."""
    ids = network.find_lanelet_by_position([np.array([x, y])])[0]
    if not ids:
        nearest = _nearest_lanelet(network, x, y)
        where = "" if nearest is None else f" (the nearest, lanelet {nearest[0]}, is {nearest[1]:.2f} m away)"
        raise ScenarioError("lanelet network", f"position ({x:.2f}, {y:.2f}) is on no lanelet{where}")
    if yaw is None or len(ids) == 1:
        return int(ids[0])

    def misalignment(lid: int) -> float:
        c = _lanelet(network, lid).center_vertices
        k = int(np.argmin(np.linalg.norm(c - [x, y], axis=1)))
        k = min(k, len(c) - 2)
        d = c[k + 1] - c[k]
        return float(abs((np.arctan2(d[1], d[0]) - yaw + np.pi) % (2 * np.pi) - np.pi))

    return int(min(ids, key=misalignment))


@dataclass(frozen=True)
class LaneGeometry:
    """The ego's lane and its neighbours, as the planner consumes them.

    ``width`` is the first lanelet's median width (m); ``left_edge`` / ``right_edge`` are ``[P]``, the offsets l
    of the lane's boundaries at each point of ``path`` (``lane_edges``; None where unknown);
    ``approach_left`` / ``approach_right`` are ``[Q, 2]`` (s, l) points of the road's edges beside the lanes
    driven before the route lane (``approach_edges``; None when the route starts on it).
    """

    sequence: list[int]
    path: ReferencePath
    width: float
    left_sequence: list[int]
    left: ReferencePath | None
    right_sequence: list[int]
    right: ReferencePath | None
    left_edge: np.ndarray | None = None
    right_edge: np.ndarray | None = None
    approach_left: np.ndarray | None = None
    approach_right: np.ndarray | None = None

    def _stretch(self, s_from: float, s_to: float) -> np.ndarray:
        ahead = (self.path.s >= s_from) & (self.path.s <= s_to)
        return ahead if ahead.any() else np.abs(self.path.s - s_from) == np.abs(self.path.s - s_from).min()

    def room(self, s_from: float, s_to: float, half_width: float) -> float:
        """How far (m) the centre of an ego ``half_width`` m wide may stray from the path to either side on
        [s_from, s_to] and keep its footprint inside the lane (the narrowest point counts); inf without edges."""
        if self.left_edge is None or self.right_edge is None:
            return float("inf")
        ahead = self._stretch(s_from, s_to)
        return float(max(min(self.left_edge[ahead].min(), -self.right_edge[ahead].max()) - half_width, 0.0))

    def corridor(self, s_from: float, s_to: float, half_width: float) -> tuple[float, float]:
        """``(l_min, l_max)``, m: where the centre of an ego ``half_width`` m wide stays on [s_from, s_to] with its
        footprint inside the lane on each side that has no same-direction neighbour to change into (the road's
        edge, or the oncoming lanes); unbounded (±inf) on a side with a neighbour or without edges. The approach
        edges on [s_from, s_to] bound it too (an ego that has not yet reached the route lane stays in its own)."""
        l_min, l_max = -float("inf"), float("inf")
        if self.left_edge is not None and self.right_edge is not None:
            ahead = self._stretch(s_from, s_to)
            if self.left is None:
                l_max = float(self.left_edge[ahead].min() - half_width)
            if self.right is None:
                l_min = float(self.right_edge[ahead].max() + half_width)
        left, right = _offsets_on(self.approach_left, s_from, s_to), _offsets_on(self.approach_right, s_from, s_to)
        if left.size:
            l_max = min(l_max, float(left.min()) - half_width)
        if right.size:
            l_min = max(l_min, float(right.max()) + half_width)
        return l_min, l_max


def _offsets_on(points: np.ndarray | None, s_from: float, s_to: float) -> np.ndarray:
    """The offsets l of the (s, l) rows of ``points`` (``[Q, 2]`` or None) with s in [s_from, s_to]."""
    if points is None:
        return np.zeros(0)
    return points[(points[:, 0] >= s_from) & (points[:, 0] <= s_to), 1]


def lane_geometry(network: LaneletNetwork, sequence: list[int], *, ds: float = 0.5,
                  path: ReferencePath | None = None) -> LaneGeometry:
    """Reference paths of a lane and of its same-direction neighbours, and the lane's edges along its path
    (``path``: the lane's own, along ``sequence``'s centre lines, unless given: a joined route's, whose edges then
    take each lanelet's boundary only where it owns the path, ``lane_edges(owned_only=True)``)."""
    left_seq = neighbour_sequence(network, sequence, "left")
    right_seq = neighbour_sequence(network, sequence, "right")
    joined = path is not None
    path = reference_path(network, sequence, ds=ds) if path is None else path
    left_edge, right_edge = lane_edges(network, sequence, path, owned_only=joined)
    return LaneGeometry(
        sequence=sequence, path=path, width=lane_width(network, sequence[0]),
        left_sequence=left_seq, left=reference_path(network, left_seq, ds=ds) if left_seq else None,
        right_sequence=right_seq, right=reference_path(network, right_seq, ds=ds) if right_seq else None,
        left_edge=left_edge, right_edge=right_edge)
