"""A CommonRoad lanelet network as plain map arrays for learned predictors.

Every lanelet is split into pieces of at most ``max_length`` metres along its
centre line (a piece is a *polygon* in QCNet's terms: its position is its first
centre vertex, so a long lanelet would otherwise be missed by radius queries).
Each piece keeps its centre line and both boundaries resampled to ``segments``
equal-arclength segments. The lane graph links pieces by predecessor,
successor and same-direction left/right adjacency.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LineMarking

from ._lanes import intersection_lanelets

__all__ = ["MapFeatures", "map_features", "EDGE_TYPES", "LINE_MARKINGS"]

# Lane-graph edge types: src is the <type> of dst ("pred": src precedes dst).
EDGE_TYPES = ("none", "pred", "succ", "left", "right")
# Boundary marking codes: index 0 = not given, then commonroad's LineMarking order.
LINE_MARKINGS = ("none",) + tuple(m.value for m in LineMarking)


@dataclass(frozen=True, eq=False)
class MapFeatures:
    """Lanelet pieces of a map as arrays (L pieces, Q = segments per line).

    Attributes:
        lanelet_id: ``[L]`` int64, the CommonRoad lanelet each piece comes from.
        centre, left, right: ``[L,Q+1,2]`` float64, m, resampled polylines (scenario frame).
        left_marking, right_marking: ``[L]`` int64 codes into ``LINE_MARKINGS``.
        is_intersection: ``[L]`` bool, the lanelet lies inside an intersection.
        edges: ``[E,2]`` int64 (src, dst) piece indices; edge_type: ``[E]`` int64 codes into ``EDGE_TYPES``.
    """

    lanelet_id: np.ndarray
    centre: np.ndarray
    left: np.ndarray
    right: np.ndarray
    left_marking: np.ndarray
    right_marking: np.ndarray
    is_intersection: np.ndarray
    edges: np.ndarray
    edge_type: np.ndarray

    @property
    def num_pieces(self) -> int:
        return len(self.lanelet_id)

    @property
    def position(self) -> np.ndarray:
        """``[L,2]`` first centre vertex of every piece, m."""
        return self.centre[:, 0]

    @property
    def orientation(self) -> np.ndarray:
        """``[L]`` direction of every piece's first centre segment, rad."""
        d = self.centre[:, 1] - self.centre[:, 0]
        return np.arctan2(d[:, 1], d[:, 0])

    def subset(self, keep: np.ndarray) -> "MapFeatures":
        """The pieces where ``keep`` ``[L]`` (bool) is True, with the lane graph re-indexed."""
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != (self.num_pieces,):
            raise ValueError(f"keep: expected shape ({self.num_pieces},), got {keep.shape}")
        new_index = np.cumsum(keep) - 1
        ok = keep[self.edges[:, 0]] & keep[self.edges[:, 1]] if len(self.edges) else np.zeros(0, bool)
        return MapFeatures(self.lanelet_id[keep], self.centre[keep], self.left[keep], self.right[keep],
                           self.left_marking[keep], self.right_marking[keep], self.is_intersection[keep],
                           new_index[self.edges[ok]].reshape(-1, 2), self.edge_type[ok])


def _resample(polyline: np.ndarray, lo: float, hi: float, num: int) -> np.ndarray:
    """``num`` points at equal arclength fractions in [lo, hi] of ``polyline`` [V,2]."""
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    target = np.linspace(lo, hi, num) * s[-1]
    return np.stack([np.interp(target, s, polyline[:, 0]), np.interp(target, s, polyline[:, 1])], axis=1)


def _marking(value) -> int:
    return LINE_MARKINGS.index(value.value) if isinstance(value, LineMarking) else 0


def _pieces(lanelet: Lanelet, max_length: float, segments: int) -> list[tuple[np.ndarray, ...]]:
    centre = np.asarray(lanelet.center_vertices, dtype=np.float64)
    length = float(np.linalg.norm(np.diff(centre, axis=0), axis=1).sum())
    n = max(1, int(np.ceil(length / max_length - 1e-9)))
    out = []
    for i in range(n):
        lo, hi = i / n, (i + 1) / n
        out.append(tuple(_resample(np.asarray(v, dtype=np.float64), lo, hi, segments + 1)
                         for v in (centre, lanelet.left_vertices, lanelet.right_vertices)))
    return out


def _lane_graph(network: LaneletNetwork, first: dict[int, int], count: dict[int, int]) -> np.ndarray:
    """``[E,3]`` (src, dst, type) over pieces."""
    pred, succ, left, right = (EDGE_TYPES.index(n) for n in ("pred", "succ", "left", "right"))
    rows: list[tuple[int, int, int]] = []
    for lid, start in first.items():
        n = count[lid]
        for i in range(n - 1):
            rows += [(start + i, start + i + 1, pred), (start + i + 1, start + i, succ)]
        lanelet = network.find_lanelet_by_id(lid)
        for nxt in lanelet.successor or ():
            if nxt in first:
                rows += [(start + n - 1, first[nxt], pred), (first[nxt], start + n - 1, succ)]
        for side, kind in (("left", left), ("right", right)):
            other = getattr(lanelet, f"adj_{side}")
            if other is None or other not in first or not getattr(lanelet, f"adj_{side}_same_direction"):
                continue
            for i in range(n):
                j = min(int((i + 0.5) / n * count[other]), count[other] - 1)
                rows.append((first[other] + j, start + i, kind))
    return np.array(sorted(set(rows)), dtype=np.int64).reshape(-1, 3)


def map_features(network: LaneletNetwork, *, max_length: float = 25.0, segments: int = 5) -> MapFeatures:
    """Split, resample and link every lanelet of ``network`` (see module doc).

    ``max_length`` (m) bounds a piece's centre-line length, ``segments`` is the
    number of equal segments each of its three lines is resampled to. Cache the
    result per network in the caller; this does not cache.
    """
    if max_length <= 0:
        raise ValueError(f"max_length must be positive, got {max_length}")
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    inside = intersection_lanelets(network)
    ids, lines, marks, inter = [], [], [], []
    first: dict[int, int] = {}
    count: dict[int, int] = {}
    for lanelet in sorted(network.lanelets, key=lambda ll: ll.lanelet_id):
        pieces = _pieces(lanelet, max_length, segments)
        first[lanelet.lanelet_id], count[lanelet.lanelet_id] = len(ids), len(pieces)
        for piece in pieces:
            ids.append(lanelet.lanelet_id)
            lines.append(piece)
            marks.append((_marking(lanelet.line_marking_left_vertices), _marking(lanelet.line_marking_right_vertices)))
            inter.append(lanelet.lanelet_id in inside)
    graph = _lane_graph(network, first, count)
    shape = (0, segments + 1, 2)
    stack = [np.array([p[k] for p in lines]).reshape(-1, segments + 1, 2) if lines else np.zeros(shape)
             for k in range(3)]
    marks_arr = np.array(marks, dtype=np.int64).reshape(-1, 2)
    return MapFeatures(np.array(ids, dtype=np.int64), stack[0], stack[1], stack[2], marks_arr[:, 0],
                       marks_arr[:, 1], np.array(inter, dtype=bool), graph[:, :2].copy(), graph[:, 2].copy())
