"""What the search tests per new segment: obstacles (time-variant), road boundary, goal region.

All functions here take footprint-**centre** poses (CommonRoad's KS convention:
centre = rear axle + b along the heading, b = 1.4227 m for the BMW 320i) as
``[N,S]`` arrays, N successor segments of S = 5 new states at 0.1 s.

Obstacles come from a ``Prediction`` resampled to the primitives' 0.1 s grid
(linear in position, shortest-arc in yaw). Steps beyond the prediction
horizon are not checked against obstacles (their future is unknown; in
closed loop only the first 0.2 s of a plan is executed before replanning).
"""
from __future__ import annotations

import copy
import functools
from typing import Literal

import commonroad_dc.pycrcc as pycrcc
import numpy as np
from commonroad.scenario.state import KSState

__all__ = ["resample_prediction", "ObstacleChecker", "road_boundary", "boundary_free", "GoalTest"]

_FAR = 1.0e6   # m, where padded (absent) obstacle poses are parked
_SEGMENT = 5   # steps per primitive segment (the batched checker's S)


def resample_prediction(prediction, dt: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The prediction on a ``dt`` grid from t = 0 to its horizon.

    Returns:
        ``xy [M,K,T,2]`` m, ``yaw [M,K,T]`` rad, ``t [T]`` s.
    """
    t_src = np.asarray(prediction.t, dtype=np.float64)
    t = np.arange(0.0, t_src[-1] + 1e-9, dt)
    if len(t_src) == 1:
        return (np.repeat(prediction.xy, len(t), axis=2), np.repeat(prediction.yaw, len(t), axis=2), t)
    idx = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 2)
    w = ((t - t_src[idx]) / (t_src[idx + 1] - t_src[idx]))[None, None, :]
    xy = prediction.xy.astype(np.float64)
    xy_f = xy[:, :, idx] * (1 - w[..., None]) + xy[:, :, idx + 1] * w[..., None]
    yaw = prediction.yaw.astype(np.float64)
    dyaw = (yaw[:, :, idx + 1] - yaw[:, :, idx] + np.pi) % (2 * np.pi) - np.pi
    return xy_f, yaw[:, :, idx] + w * dyaw, t


class ObstacleChecker:
    """Time-variant collision test of ego segments against a prediction's selected modes.

    ``backend="numpy"`` (the default) tests all N segments of a node against
    every selected mode in one vectorised separating-axis test (exact for
    oriented boxes, float64, with a bounding-circle pre-filter);
    ``backend="batched"`` does the same in one call of the jitted
    ``ffjax.collision.check_collisions`` (N padded to a fixed size, M to a
    power of two, so it compiles once per size class); ``backend="dc"`` uses the
    drivability checker (one ``pycrcc`` time-variant object per obstacle mode).

    Why numpy is the default: a search expansion checks at most ~30 segments of
    5 steps against a handful of obstacles. Measured on the real left turn
    (one-shot search, 6630 expansions): the jitted call cost 2.3 ms per
    expansion (dispatch and transfers, 15.2 s of 19.6 s), the numpy test
    ~0.1 ms; the three backends agree (tests/baselines/test_baseline_checks.py).
    """

    def __init__(self, prediction, *, ego_length: float, ego_width: float, num_modes: int = 1,
                 backend: Literal["numpy", "batched", "dc"] = "numpy", pad_to: int = 32, dt: float = 0.1):
        pred = prediction.top_modes(num_modes) if prediction.num_obstacles else prediction
        self.xy, self.yaw, self.t = resample_prediction(pred, dt)
        self.length, self.width = pred.length.astype(np.float64), pred.width.astype(np.float64)
        self.ego_length, self.ego_width = float(ego_length), float(ego_width)
        self.backend, self.pad_to = backend, int(pad_to)
        self.num_obstacles = pred.num_obstacles
        self._prob = pred.prob
        self._cc = self._dc_checker() if backend == "dc" and self.num_obstacles else None
        if backend == "batched" and self.num_obstacles:
            from ffjax.collision import CollisionConfig  # noqa: PLC0415 (jax only where used)
            self._config = CollisionConfig(ego_length=self.ego_length, ego_width=self.ego_width)
            self._padded = self._pad_obstacles()

    @property
    def horizon_steps(self) -> int:
        """Steps of the (resampled) prediction after t = 0."""
        return len(self.t) - 1

    def _dc_checker(self) -> pycrcc.CollisionChecker:
        cc = pycrcc.CollisionChecker()
        m_count, k_count, t_count, _ = self.xy.shape
        for m in range(m_count):
            for k in range(k_count):
                tvo = pycrcc.TimeVariantCollisionObject(0)
                for s in range(t_count):
                    # pycrcc.pyi declares RectOBB.__init__ with invalid parameter names ("width/2"), so
                    # pyright sees one positional parameter; the binding takes five floats.
                    tvo.append_obstacle(pycrcc.RectOBB(
                        0.5 * self.length[m], 0.5 * self.width[m], self.yaw[m, k, s],  # pyright: ignore[reportCallIssue]
                        self.xy[m, k, s, 0], self.xy[m, k, s, 1]))
                cc.add_collision_object(tvo)
        return cc

    def free(self, x, y, yaw, first_step: int) -> np.ndarray:
        """``[N]`` bool: segments ``[N,S]`` (centre poses at steps first_step .. first_step+S-1,
        relative to the prediction's t = 0) that touch no selected obstacle mode."""
        x, y, yaw = (np.asarray(a, dtype=np.float64) for a in (x, y, yaw))
        if self.num_obstacles == 0 or first_step > self.horizon_steps or len(x) == 0:
            return np.ones(len(x), dtype=bool)
        if self.backend == "dc":
            return self._free_dc(x, y, yaw, first_step)
        if self.backend == "numpy":
            return self._free_numpy(x, y, yaw, first_step)
        if x.shape[1] < _SEGMENT:           # one compiled shape: park the missing steps far away
            extra = _SEGMENT - x.shape[1]
            x, y, yaw = (np.pad(a, ((0, 0), (0, extra)), constant_values=c)
                         for a, c in ((x, _FAR), (y, _FAR), (yaw, 0.0)))
        return self._free_batched(x, y, yaw, first_step)

    def _free_numpy(self, x, y, yaw, first_step: int) -> np.ndarray:
        """Separating-axis test of ego boxes ``[N,S]`` against every selected mode's box (touching collides)."""
        steps = first_step + np.arange(x.shape[1])
        valid = steps <= self.horizon_steps            # later steps are not checked (see module doc)
        x, y, yaw, idx = x[:, valid], y[:, valid], yaw[:, valid], steps[valid]
        m, k = self.xy.shape[:2]
        ox = self.xy[:, :, idx, 0].reshape(m * k, -1)[None]                       # [1,MK,S]
        oy = self.xy[:, :, idx, 1].reshape(m * k, -1)[None]
        oyaw = self.yaw[:, :, idx].reshape(m * k, -1)[None]
        ol = np.repeat(0.5 * self.length, k)[None, :, None]                        # half sizes [1,MK,1]
        ow = np.repeat(0.5 * self.width, k)[None, :, None]
        el, ew = 0.5 * self.ego_length, 0.5 * self.ego_width
        dx, dy = ox - x[:, None], oy - y[:, None]                                  # [N,MK,S]
        reach = np.hypot(el, ew) + np.hypot(ol, ow)
        near = dx * dx + dy * dy <= reach * reach
        if not near.any():
            return np.ones(len(x), dtype=bool)
        ea = yaw[:, None]
        ca, sa = np.cos(ea), np.sin(ea)
        cb, sb = np.cos(oyaw), np.sin(oyaw)
        c, s = np.abs(np.cos(oyaw - ea)), np.abs(np.sin(oyaw - ea))
        separated = ((np.abs(dx * ca + dy * sa) > el + ol * c + ow * s)
                     | (np.abs(-dx * sa + dy * ca) > ew + ol * s + ow * c)
                     | (np.abs(dx * cb + dy * sb) > ol + el * c + ew * s)
                     | (np.abs(-dx * sb + dy * cb) > ow + el * s + ew * c))
        return ~(near & ~separated).any(axis=(1, 2))

    def _free_dc(self, x, y, yaw, first_step: int) -> np.ndarray:
        cc = self._cc
        if cc is None:
            raise ValueError(f"ObstacleChecker: no dc collision checker (backend={self.backend!r}, "
                             f"{self.num_obstacles} obstacles)")
        half_l, half_w = 0.5 * self.ego_length, 0.5 * self.ego_width
        out = np.ones(len(x), dtype=bool)
        for n in range(len(x)):
            tvo = pycrcc.TimeVariantCollisionObject(first_step)
            for s in range(x.shape[1]):
                # pycrcc.pyi: see _dc_checker
                obb = pycrcc.RectOBB(half_l, half_w, yaw[n, s], x[n, s], y[n, s])  # pyright: ignore[reportCallIssue]
                tvo.append_obstacle(obb)
            out[n] = not cc.collide(tvo)
        return out

    def _pad_obstacles(self) -> tuple:
        """Obstacles padded to a power-of-two count (at least 4) with parked dummies and put on the
        device once per prediction, so the jitted checker compiles once per size class and an
        expansion only transfers its own segments."""
        import jax.numpy as jnp  # noqa: PLC0415
        m, k, t, _ = self.xy.shape
        cap = max(4, 1 << (m - 1).bit_length())
        xy = np.full((cap, k, t, 2), _FAR)
        xy[:m] = self.xy
        yaw = np.zeros((cap, k, t))
        yaw[:m] = self.yaw
        prob = np.zeros((cap, k), dtype=np.float32)
        prob[:, 0] = 1.0
        prob[:m] = self._prob
        size = np.zeros(cap, dtype=np.float32)
        return tuple(jnp.asarray(a, jnp.float32) for a in
                     (xy, yaw, prob, np.concatenate([self.length, size[m:]]),
                      np.concatenate([self.width, size[m:]])))

    def _free_batched(self, x, y, yaw, first_step: int) -> np.ndarray:
        n = len(x)
        size = max(self.pad_to, n)
        ego = np.empty((3, size, x.shape[1]), dtype=np.float32)
        for row, a in zip(ego, (x, y, yaw)):
            row[:n], row[n:] = a, a[:1]
        free = _segments_free()(self._config, ego, np.int32(first_step), *self._padded)
        return np.asarray(np.asarray(free)[:n, :self.num_obstacles].all(axis=1))


@functools.cache
def _segments_free():
    """The jitted segment test ``(config, ego [3,N,S], first_step, xy_all [M,K,T,2], yaw_all [M,K,T], prob,
    length, width) -> [N,M]`` bool: ego centre poses (x, y, yaw) at prediction steps ``first_step ..``
    against the padded obstacles; steps past T - 1 are unchecked (the obstacles are parked far away there).
    Built on first use: jax is imported only where it is used."""
    import jax  # noqa: PLC0415
    import jax.numpy as jnp  # noqa: PLC0415

    from ffjax.collision import ObstacleWindow, check_collisions  # noqa: PLC0415

    @jax.jit
    def kernel(config, ego, first_step, xy_all, yaw_all, prob, length, width):
        steps = first_step + jnp.arange(ego.shape[2])
        last = xy_all.shape[2] - 1
        idx = jnp.minimum(steps, last)
        pred_xy = jnp.where((steps <= last)[None, None, :, None], xy_all[:, :, idx], _FAR)
        window = ObstacleWindow(pred_xy, yaw_all[:, :, idx], prob, length, width)
        res = check_collisions(config, ego[0], ego[1], ego[2], window)
        return res.collision_free

    return kernel


def road_boundary(scenario, *, method: Literal["aligned_triangulation", "obb_rectangles"] = "aligned_triangulation"
                  ) -> pycrcc.ShapeGroup:
    """The drivability checker's road boundary of a commonroad-io ``Scenario`` (``aligned_triangulation``
    as commonroad-search uses it), memoised per lanelet network (building it takes ~0.1 s).

    Lanelet junctions whose shared vertices differ by less than ``_JUNCTION_SNAP`` are closed first
    (on a copy): the DC boundary otherwise puts a wall across the road at such a junction.
    """
    network = getattr(scenario, "lanelet_network", None)
    if network is None:
        raise ValueError(f"scenario: expected a commonroad-io Scenario, got {type(scenario).__name__}")
    key = (id(network), method)        # by identity: hashing a LaneletNetwork costs ~0.1 s
    if key not in _BOUNDARIES:
        if len(_BOUNDARIES) >= _BOUNDARY_CACHE_SIZE:
            _BOUNDARIES.pop(next(iter(_BOUNDARIES)))
        _BOUNDARIES[key] = (network, _network_boundary(network, method))   # the held network keeps its id unique
    return _BOUNDARIES[key][1]


_JUNCTION_SNAP = 0.05   # m


def _close_junctions(network):
    network = copy.deepcopy(network)
    for lanelet in network.lanelets:
        for succ_id in lanelet.successor:
            succ = network.find_lanelet_by_id(succ_id)
            if succ is None:
                continue
            for side in ("left_vertices", "center_vertices", "right_vertices"):
                end, start = getattr(lanelet, side), getattr(succ, side)
                if np.linalg.norm(end[-1] - start[0]) < _JUNCTION_SNAP:
                    start[0] = end[-1]
    return network


_BOUNDARY_CACHE_SIZE = 8
_BOUNDARIES: dict = {}    # (id(network), method) -> (network, ShapeGroup), oldest first


def _network_boundary(network, method: str) -> pycrcc.ShapeGroup:
    from commonroad.scenario.scenario import Scenario  # noqa: PLC0415
    from commonroad_dc.boundary.boundary import create_road_boundary_obstacle  # noqa: PLC0415
    scenario = Scenario(0.1)
    scenario.add_objects(_close_junctions(network))
    if method == "aligned_triangulation":
        _, shape_group = create_road_boundary_obstacle(scenario, method=method, axis=2)
    else:
        _, shape_group = create_road_boundary_obstacle(scenario, method=method)
    return shape_group


def boundary_free(boundary: pycrcc.ShapeGroup | None, x, y, yaw, *, ego_length: float,
                  ego_width: float) -> np.ndarray:
    """``[N]`` bool: segments ``[N,S]`` whose footprints stay off the road boundary at every step."""
    x = np.asarray(x, dtype=np.float64)
    if boundary is None:
        return np.ones(len(x), dtype=bool)
    out = np.ones(len(x), dtype=bool)
    for n in range(len(x)):
        for s in range(x.shape[1]):
            # pycrcc.pyi's RectOBB.__init__ has invalid parameter names; the binding takes five floats
            obb = pycrcc.RectOBB(0.5 * ego_length, 0.5 * ego_width,  # pyright: ignore[reportCallIssue]
                                 float(yaw[n, s]), float(x[n, s]), float(y[n, s]))
            if boundary.collide(obb):
                out[n] = False
                break
    return out


def _bounds(shape) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) of a CommonRoad shape; a ``ShapeGroup`` (a goal given as lanelets is read as
    the group of their polygons) has no shapely object of its own: the union of its shapes' bounds."""
    parts = getattr(shape, "shapes", None)
    if parts is None:
        return tuple(float(b) for b in shape.shapely_object.bounds)  # type: ignore[return-value]
    if not parts:
        raise ValueError("goal: a position ShapeGroup without shapes")
    bounds = np.array([_bounds(part) for part in parts])
    return (float(bounds[:, 0].min()), float(bounds[:, 1].min()), float(bounds[:, 2].max()), float(bounds[:, 3].max()))


class GoalTest:
    """CommonRoad's ``GoalRegion.is_reached`` on centre-referenced states, with a vectorised pre-filter.

    The pre-filter keeps only states inside some goal state's time interval and
    position bounding box; ``is_reached`` (position ``contains_point``,
    velocity / orientation intervals) decides for those.
    """

    def __init__(self, goal):
        if goal is None or not getattr(goal, "state_list", None):
            raise ValueError("goal: a CommonRoad GoalRegion with at least one state is required")
        self.goal = goal
        boxes, times = [], []
        for state in goal.state_list:
            pos = getattr(state, "position", None)
            boxes.append(_bounds(pos) if pos is not None else (-np.inf, -np.inf, np.inf, np.inf))
            ts = getattr(state, "time_step", None)
            times.append((ts.start, ts.end) if ts is not None else (-np.inf, np.inf))
        self.boxes = np.asarray(boxes, dtype=np.float64)      # [G,4] xmin, ymin, xmax, ymax
        self.times = np.asarray(times, dtype=np.float64)      # [G,2] time-step interval
        self.has_position = bool(np.isfinite(self.boxes).all())

    @property
    def last_step(self) -> float:
        """The latest time step at which the goal can still be reached."""
        return float(self.times[:, 1].max())

    def entry_arclength(self, path) -> float | None:
        """Arclength (m) where ``path`` (a ``ReferencePath``) first enters a goal position box;
        without one on the path, the foot point of the nearest box centre; None without goal positions."""
        if not self.has_position:
            return None
        px, py = np.asarray(path.x), np.asarray(path.y)
        inside = np.zeros(len(px), dtype=bool)
        for x0, y0, x1, y1 in self.boxes:
            inside |= (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
        if inside.any():
            return float(np.asarray(path.s)[np.argmax(inside)])
        from ffjax.world import project  # noqa: PLC0415
        centres = 0.5 * (self.boxes[:, :2] + self.boxes[:, 2:])
        s, _ = project(path, centres[:, 0], centres[:, 1])
        return float(np.min(s))

    def distance(self, x, y) -> np.ndarray:
        """Distance from centre positions to the nearest goal bounding box (0 inside), m."""
        x, y = np.asarray(x, dtype=np.float64)[..., None], np.asarray(y, dtype=np.float64)[..., None]
        b = np.where(np.isfinite(self.boxes), self.boxes, 0.0)
        dx = np.maximum(np.maximum(b[:, 0] - x, x - b[:, 2]), 0.0)
        dy = np.maximum(np.maximum(b[:, 1] - y, y - b[:, 3]), 0.0)
        return np.hypot(dx, dy).min(axis=-1)

    def first_reached(self, x, y, yaw, v, steer, *, steps) -> np.ndarray:
        """``[N]`` int: index of the first of S states (``[N,S]`` arrays, absolute integer ``steps [S]``)
        that reaches the goal, -1 where none does."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        steps = np.asarray(steps)
        near = np.zeros(x.shape, dtype=bool)
        for (x0, y0, x1, y1), (t0, t1) in zip(self.boxes, self.times):
            near |= (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1) & (steps >= t0) & (steps <= t1)
        out = np.full(len(x), -1, dtype=np.int64)
        for n, s in zip(*np.nonzero(near)):
            if out[n] >= 0:
                continue
            state = KSState(position=np.array([x[n, s], y[n, s]]), orientation=float(yaw[n, s]),
                            velocity=float(v[n, s]), steering_angle=float(steer[n, s]), time_step=int(steps[s]))
            if self.goal.is_reached(state):
                out[n] = s
        return out
