"""Ground-truth adapter over commonroad-drivability-checker (``pycrcc``).

Independent of the JAX kernel: rectangles go to ``pycrcc.RectOBB`` (float64),
trajectories to ``TimeVariantCollisionObject`` and obstacle sets to one
``CollisionChecker``. The simulator uses it to judge collisions and road
departures; the tests use it to cross-check :func:`check_collisions`.
This is the only ffjax module that imports ``commonroad_dc`` / commonroad-io
(lazily, on first use).

Exit noise: nanobind (pycrcc's binding library) prints "nanobind: leaked ...
instances" at interpreter exit for every pycrcc object still alive then. The
functions here drop their pycrcc objects before returning, and a
:class:`RoadBoundaryChecker` (which must keep its boundary) releases it in an
``atexit`` hook, which runs before nanobind's check.
"""
from __future__ import annotations

import atexit
import functools
import gc
import weakref
from typing import TYPE_CHECKING, NamedTuple, cast

import numpy as np

from ffjax.collision._types import CollisionConfig, ObstacleWindow
from ffjax.collision._validate import validate_inputs
from ffjax.vehicle import EGO_VEHICLE

if TYPE_CHECKING:
    from commonroad_dc.pycrcc import ShapeGroup

# pycrcc.pyi (the binding's stub) declares RectOBB.__init__ with invalid parameter names ("width/2: float"),
# which pyright reads as one positional parameter; the binding takes five floats (half length, half width,
# orientation, centre x, centre y). The RectOBB calls below carry a pyright ignore for that stub bug.

def _pycrcc():
    from commonroad_dc import pycrcc  # noqa: PLC0415  (lazy: keeps the JAX core light)

    return pycrcc


class DCHit(NamedTuple):
    """First collision found by :func:`boxes_collide_dc`."""

    step: int
    obstacle: int


def _trajectory_object(x, y, yaw, half_length: float, half_width: float, start: int = 0):
    """A ``TimeVariantCollisionObject`` of rectangles from step ``start`` on."""
    pycrcc = _pycrcc()
    tv = pycrcc.TimeVariantCollisionObject(int(start))
    for xi, yi, ti in zip(x, y, yaw):
        box = pycrcc.RectOBB(half_length, half_width, float(ti), float(xi), float(yi))  # pyright: ignore[reportCallIssue]
        tv.append_obstacle(box)
    return tv


def _top_modes(prob: np.ndarray, num_modes: int) -> list[np.ndarray]:
    """Per obstacle, the indices of its ``num_modes`` most probable modes (ties: lower index)."""
    order = np.argsort(-prob, axis=1, kind="stable")
    return [row[:max(1, min(int(num_modes), prob.shape[1]))] for row in order]


def dc_collision_free(config: CollisionConfig, ego_x, ego_y, ego_yaw, pred_xy, pred_yaw,
                      pred_prob, pred_length, pred_width) -> np.ndarray:
    """:func:`check_collisions`' ``collision_free`` computed by the drivability checker.

    Same arguments, units, margins (per side) and mode selection; the ego
    pose is the footprint centre. A Python loop over candidates builds one
    ``TimeVariantCollisionObject`` each and queries one ``CollisionChecker``
    holding every selected obstacle mode.

    Returns:
      ``[N,M]`` bool numpy array. Candidates with NaN/inf poses are colliding.
    """
    ex, ey, eyaw, obs = validate_inputs(config, ego_x, ego_y, ego_yaw,
                                        ObstacleWindow(pred_xy, pred_yaw, pred_prob, pred_length, pred_width))
    ex, ey, eyaw, pxy, pyaw, prob, plen, pwid = (np.asarray(a, np.float64) for a in
                                                 (ex, ey, eyaw, obs.xy, obs.yaw, obs.prob, obs.length, obs.width))
    half_l = float(config.ego_length) / 2 + float(config.margin_lon)
    half_w = float(config.ego_width) / 2 + float(config.margin_lat)
    num_cand, num_obs = ex.shape[0], pxy.shape[0]
    free = np.ones((num_cand, num_obs), bool)
    if num_obs == 0:
        return free
    checker = _pycrcc().CollisionChecker()
    owner = {}  # id(TimeVariantCollisionObject) -> obstacle index
    for m, modes in enumerate(_top_modes(prob, int(np.asarray(config.num_modes)))):
        for k in modes:
            tv = _trajectory_object(pxy[m, k, :, 0], pxy[m, k, :, 1], pyaw[m, k],
                                    plen[m] / 2, pwid[m] / 2)
            checker.add_collision_object(tv)
            owner[id(tv)] = (m, tv)  # keep tv alive so its id stays unique
    finite = np.asarray(np.isfinite(ex).all(1) & np.isfinite(ey).all(1) & np.isfinite(eyaw).all(1))
    for n in range(num_cand):
        if not finite[n]:
            free[n] = False
            continue
        ego = _trajectory_object(ex[n], ey[n], eyaw[n], half_l, half_w)
        for hit in checker.find_all_colliding_objects(ego):
            free[n, owner[id(hit)][0]] = False
    return free


def _valid_runs(valid: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of each run of consecutive True entries."""
    edges = np.diff(np.concatenate([[0], valid.astype(np.int8), [0]]))
    return [(int(start), int(stop)) for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))]


def boxes_collide_dc(ego_pose, obstacle_pose, obstacle_length, obstacle_width, *,
                     ego_length: float = EGO_VEHICLE.length, ego_width: float = EGO_VEHICLE.width) -> DCHit | None:
    """First collision of one ego trajectory with obstacles' true boxes over time.

    Args:
      ego_pose: ``[S,3]`` ego footprint centre x, y (m) and yaw (rad).
      obstacle_pose: ``[M,S,3]`` obstacle centre x, y (m) and yaw (rad) on the
        same time grid; a row with NaN means the obstacle is absent then.
      obstacle_length, obstacle_width: ``[M]`` obstacle footprints, m.
      ego_length, ego_width: ego footprint, m.

    Returns:
      ``DCHit(step, obstacle)`` of the earliest overlap (lowest obstacle index
      on ties), or None when the trajectory is collision free.
    """
    ego = np.asarray(ego_pose, np.float64)
    obs = np.asarray(obstacle_pose, np.float64)
    length = np.asarray(obstacle_length, np.float64)
    width = np.asarray(obstacle_width, np.float64)
    if ego.ndim != 2 or ego.shape[1] != 3 or not np.isfinite(ego).all():
        raise ValueError(f"ego_pose must be a finite [S,3] array, got shape {ego.shape}")
    if obs.ndim != 3 or obs.shape[1:] != ego.shape:
        raise ValueError(f"obstacle_pose must have shape [M,S,3] = [?, {ego.shape[0]}, 3], got {obs.shape}")
    if length.shape != (obs.shape[0],) or width.shape != (obs.shape[0],):
        raise ValueError(f"obstacle_length/width must have shape [M] = [{obs.shape[0]}]")
    pycrcc = _pycrcc()
    ego_boxes = [pycrcc.RectOBB(ego_length / 2, ego_width / 2, t, x, y)  # pyright: ignore[reportCallIssue]
                 for x, y, t in ego]
    ego_tv = _trajectory_object(ego[:, 0], ego[:, 1], ego[:, 2], ego_length / 2, ego_width / 2)
    checker, runs = pycrcc.CollisionChecker(), {}
    for m in range(obs.shape[0]):
        for start, stop in _valid_runs(np.isfinite(obs[m]).all(axis=1)):
            part = obs[m, start:stop]
            tv = _trajectory_object(part[:, 0], part[:, 1], part[:, 2], length[m] / 2, width[m] / 2, start)
            checker.add_collision_object(tv)
            runs[id(tv)] = (m, start, tv)
    best = None
    for hit in checker.find_all_colliding_objects(ego_tv):
        m, start, tv = runs[id(hit)]
        for s in range(start, tv.time_end_idx() + 1):
            if ego_boxes[s].collide(tv.obstacle_at_time(s)):
                best = DCHit(s, m) if best is None else min(best, DCHit(s, m))
                break
    return best


_live_boundaries: weakref.WeakSet = weakref.WeakSet()


def _release_boundaries() -> None:
    """atexit: drop the pycrcc objects still held, before nanobind checks for leaks."""
    for checker in list(_live_boundaries):
        checker.close()
    gc.collect()


@functools.cache
def _register_release() -> None:
    atexit.register(_release_boundaries)


class RoadBoundaryChecker:
    """Does a rectangle leave the road? (drivability-checker road boundary)

    Built once per lanelet network with
    ``commonroad_dc.boundary.boundary.create_road_boundary_obstacle``.

    Args:
      lanelet_network: a ``commonroad.scenario.lanelet.LaneletNetwork``.
      method: ``"obb_rectangles"`` (thin rectangles along the road border) or
        ``"aligned_triangulation"`` (triangles covering the off-road area).
      **kwargs: settings of the method (e.g. ``width``, ``axis``).
    """

    def __init__(self, lanelet_network, *, method: str = "obb_rectangles", **kwargs):
        if method not in ("obb_rectangles", "aligned_triangulation", "triangulation"):
            raise ValueError(f"method must be 'obb_rectangles' or 'aligned_triangulation', got {method!r}")
        from commonroad.scenario.scenario import Scenario  # noqa: PLC0415
        from commonroad_dc.boundary.boundary import create_road_boundary_obstacle  # noqa: PLC0415

        scenario = Scenario(dt=0.1)
        scenario.replace_lanelet_network(lanelet_network)
        # commonroad_dc is unannotated: pyright infers the (StaticObstacle, ShapeGroup) pair that
        # return_scenario_obstacle=True gives; with False it returns the ShapeGroup alone.
        self._boundary: ShapeGroup | None = cast("ShapeGroup", create_road_boundary_obstacle(
            scenario, method=method, return_scenario_obstacle=False, **kwargs))
        _register_release()
        _live_boundaries.add(self)

    def collides(self, x, y, yaw, length, width):
        """Whether the rectangle(s) touch the road boundary.

        Args:
          x, y: footprint centre, m; yaw: heading, rad; length, width: m.
            Scalars or broadcastable arrays (e.g. ``[S]`` for a trajectory).

        Returns:
          ``bool`` for scalar inputs, else a bool array of the broadcast shape.
        """
        if self._boundary is None:
            raise RuntimeError("RoadBoundaryChecker was closed")
        arrays = np.broadcast_arrays(*(np.asarray(a, np.float64) for a in (x, y, yaw, length, width)))
        if not all(np.isfinite(a).all() for a in arrays):
            raise ValueError("x, y, yaw, length, width must be finite")
        rect = _pycrcc().RectOBB
        out = np.array([self._boundary.collide(rect(l / 2, w / 2, t, xi, yi))  # pyright: ignore[reportCallIssue]
                        for xi, yi, t, l, w in zip(*(a.ravel() for a in arrays))], bool)
        return bool(out[0]) if arrays[0].ndim == 0 else out.reshape(arrays[0].shape)

    def close(self) -> None:
        """Release the pycrcc boundary (further ``collides`` calls raise)."""
        self._boundary = None
