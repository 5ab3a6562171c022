"""What a CommonRoad scenario run needs besides the route: true obstacle tracks, the goal's time window
and the desired speed.

* Obstacles: every dynamic obstacle as its recorded ``ObstacleTrack`` (at the scenario's dt, absolute time
  ``time_step * dt``; present only within its recorded span), every static obstacle as a standing track over
  the whole run. An obstacle that coincides with the ego's initial state (the ego's own recorded vehicle
  kept in the file: centre within ``COINCIDENT_DISTANCE`` and heading within ``COINCIDENT_HEADING``) is
  dropped and reported. A file whose recorded speeds disagree with its positions (``speed_consistency`` off 1
  by more than ``SPEED_TOLERANCE``: the shipped highD windows state half, the SinD ones a fifth, of the speed
  their positions drive) gets speeds derived from positions, since positions are what the judge checks and
  what the predictors must extrapolate; the ratio is reported.
* Desired speed: the goal's velocity interval (its middle) where given; else the map's speed limit on the
  route; else the recorded traffic's median speed near the route; else ``URBAN_SPEED`` — never the initial
  speed (0-2 m/s in some urban files). Raised to what reaching the goal region before the goal's time
  window closes needs, up to the goal interval's upper end (or ``1.3`` times the value).
* Unavoidable at start: whether any collision-free trajectory existed from the initial state. A brute-force
  set of escapes — every constant longitudinal acceleration of ``ESCAPE_ACCELERATIONS`` (braking at the BMW
  320i's limit and softer, keeping the speed, accelerating at the KS model's speed-dependent limit), each
  kept at the ego's lateral offset from the route lane or moved over to the route lane's centre or a
  neighbour lane's — drives along the route lane for ``UNAVOIDABLE_HORIZON`` s against the true recorded
  obstacles; when all of them collide, no trajectory of the set survives and the collision is a property of
  the scenario (recorded traffic does not react), not a planner failure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ffjax.collision import boxes_collide_dc
from ffjax.vehicle import EGO_VEHICLE, bmw320i
from ffjax.world import (
    ObstacleTrack,
    ScenarioRoute,
    derived_speed,
    obstacle_tracks,
    project,
    route_speed_limit,
    speed_consistency,
    speeds_disagree,
)

from ._ks_follow import acceleration_bound

__all__ = ["COINCIDENT_DISTANCE", "UNAVOIDABLE_HORIZON", "ScenarioObstacles", "desired_speed", "goal_time_window",
           "most_obstacles_in_reach", "timed_speed", "true_poses", "scenario_obstacles", "unavoidable_at_start"]

COINCIDENT_DISTANCE = 1.0              # m
COINCIDENT_HEADING = math.radians(20.0)
URBAN_SPEED = 13.9                     # m/s (50 km/h) when neither the goal, the map nor the traffic says more
MIN_TRAFFIC_SPEED = 3.0                # m/s: recorded traffic slower than this (a queue) says nothing
TRAFFIC_RADIUS = 60.0                  # m around the route lane where the traffic's speed is read
UNAVOIDABLE_HORIZON = 4.0              # s an escape from the initial state must stay collision free
#: m/s² commands; ±inf = the KS model's own limits (braking at a_max, full throttle at its speed-dependent bound)
ESCAPE_ACCELERATIONS = (-math.inf, -8.0, -6.0, -4.0, -2.0, 0.0, math.inf)
ESCAPE_LATERAL_TIME = 3.0              # s over which an escape moves to another lateral offset (at v0, >= 10 m)


@dataclass(frozen=True, eq=False)
class ScenarioObstacles:
    """The obstacles of a run: tracks (absolute time), the ids dropped as the ego's own vehicle, and the file's
    recorded speed over its positions' speed (``speed_consistency``; the tracks' speeds are derived from positions
    where it is off 1 by more than ``SPEED_TOLERANCE``)."""

    tracks: list[ObstacleTrack]
    static: list[bool]
    dropped: list[int]
    speed_ratio: float = 1.0


def _static_track(obstacle, t_end: float) -> ObstacleTrack | None:
    shape, state = obstacle.obstacle_shape, obstacle.initial_state
    length = float(getattr(shape, "length", 0.0) or 0.0)
    width = float(getattr(shape, "width", 0.0) or 0.0)
    if length == 0.0 and hasattr(shape, "radius"):
        length = width = 2.0 * float(shape.radius)
    if length <= 0.0 or width <= 0.0 or getattr(state, "position", None) is None:
        return None     # polygons and shape groups: not a box the judge handles
    x, y = (float(v) for v in np.asarray(state.position, float)[:2])
    yaw = float(getattr(state, "orientation", 0.0) or 0.0)
    t = np.array([0.0, t_end])
    return ObstacleTrack(int(obstacle.obstacle_id), t, np.full(2, x), np.full(2, y), np.full(2, yaw), np.zeros(2),
                         np.zeros(2), length, width)


def _coincides(track: ObstacleTrack, t0: float, x: float, y: float, yaw: float) -> bool:
    state = track.state_at(t0)
    if not np.isfinite(state["x"]):
        return False
    heading = abs((state["yaw"] - yaw + math.pi) % (2 * math.pi) - math.pi)
    return math.hypot(state["x"] - x, state["y"] - y) < COINCIDENT_DISTANCE and heading < COINCIDENT_HEADING


def scenario_obstacles(scenario, problem, t_end: float) -> ScenarioObstacles:
    """Tracks of the scenario's dynamic and static obstacles (see the module docstring)."""
    init = problem.initial_state
    t0 = float(init.time_step) * float(scenario.dt)
    x0, y0 = (float(v) for v in init.position)
    yaw0 = float(getattr(init, "orientation", 0.0))
    tracks, static, dropped = [], [], []
    recorded = obstacle_tracks(scenario)
    speed_ratio = speed_consistency(recorded)
    if speeds_disagree(speed_ratio):
        recorded = [derived_speed(track) for track in recorded]
    for track in recorded:
        if _coincides(track, t0, x0, y0, yaw0):
            dropped.append(track.obstacle_id)
            continue
        tracks.append(track)
        static.append(False)
    for obstacle in scenario.static_obstacles:
        track = _static_track(obstacle, t_end)
        if track is not None:
            tracks.append(track)
            static.append(True)
    return ScenarioObstacles(tracks, static, dropped, speed_ratio)


def goal_time_window(goal, dt: float) -> tuple[float, float]:
    """(earliest, latest) time (s) of the goal region's time intervals (their union's hull)."""
    lows, highs = [], []
    for state in goal.state_list:
        step = getattr(state, "time_step", None)
        if step is None:
            continue
        lows.append(float(getattr(step, "start", step)))
        highs.append(float(getattr(step, "end", step)))
    if not highs:
        return 0.0, math.inf
    return min(lows) * dt, max(highs) * dt


def _goal_velocity(goal) -> tuple[float, float] | None:
    """The goal's velocity interval (low, high), m/s, or None."""
    for state in goal.state_list:
        velocity = getattr(state, "velocity", None)
        if velocity is not None:
            return float(getattr(velocity, "start", velocity)), float(getattr(velocity, "end", velocity))
    return None


def _traffic_speed(route: ScenarioRoute, tracks: list[ObstacleTrack], static: list[bool], t0: float) -> float | None:
    speeds = []
    for track, is_static in zip(tracks, static):
        state = track.state_at(t0) if track.t[0] <= t0 + 1e-9 <= track.t[-1] + 2e-9 else track.state_at(track.t[0])
        if is_static or not np.isfinite(state["x"]):
            continue
        s, l = project(route.lanes.path, state["x"], state["y"])
        if abs(float(l)) < 2.0 * route.lanes.width and -TRAFFIC_RADIUS < float(s) < route.lanes.path.length:
            speeds.append(float(np.median(track.v)))
    return float(np.median(speeds)) if speeds else None


def desired_speed(network, route: ScenarioRoute, problem, obstacles: ScenarioObstacles, dt: float
                  ) -> tuple[float, float, str]:
    """(desired cruise speed m/s, the most ``timed_speed`` may raise it to m/s, where it came from: goal |
    speed_limit | traffic | default)."""
    init = problem.initial_state
    t0 = float(init.time_step) * dt
    goal_v = _goal_velocity(problem.goal)
    if goal_v is not None:
        return max(0.5 * (goal_v[0] + goal_v[1]), 0.5), goal_v[1], "goal"
    limit = route_speed_limit(network, route.lanes.sequence)
    traffic = _traffic_speed(route, obstacles.tracks, obstacles.static, t0) if limit is None else None
    if limit is not None:
        v, source = limit, "speed_limit"
    elif traffic is not None and traffic >= MIN_TRAFFIC_SPEED:
        v, source = traffic, "traffic"
    else:
        v, source = URBAN_SPEED, "default"
    return float(v), 1.3 * float(v), source


#: m: the timed cruise speed aims this far inside the goal region along the route (at most half its length).
GOAL_AIM = 3.0
#: m/s²: how fast the FFStreams++ cruise streams change speed on average under the comfort limits, speeding up
#: (their jerk bound makes it a slow ramp: USA_US101-10_1, 9.3 -> 13.6 m/s in 7 s) and slowing down.
CRUISE_RAMP_UP, CRUISE_RAMP_DOWN = 0.6, 1.5


def _ramp_distance(v: float, v_end: float, duration: float) -> float:
    """m driven in ``duration`` s from ``v`` to the cruise target ``v_end`` (m/s), changing speed at
    ``CRUISE_RAMP_UP`` / ``CRUISE_RAMP_DOWN``; increasing in ``v_end``."""
    rate = CRUISE_RAMP_UP if v_end >= v else -CRUISE_RAMP_DOWN
    ramp = min(duration, (v_end - v) / rate)
    v_reached = v + rate * ramp
    return 0.5 * (v + v_reached) * ramp + v_reached * (duration - ramp)


def timed_speed(v_base: float, v_cap: float, s: float, v: float, now: float, window: tuple[float, float],
                span: tuple[float, float]) -> float:
    """This cycle's cruise speed, m/s: ``v_base``, unless the goal's time ``window`` (absolute, s) and its extent
    ``span`` along the route (arclength, m) need another.

    From arclength ``s`` at speed ``v`` at time ``now``, cruising at ``v_base`` (a ramp, ``_ramp_distance``) must
    bring the ego ``GOAL_AIM`` m into the region before the window closes, and not that far before the region's
    end before the window opens. Where it would arrive late, the target is the speed that just arrives in time;
    where early (and not late), the one that just waits for the window; both within [0, ``v_cap``]. A wait that
    not even a ramp to rest could make is no reason to stop: then ``v_base``, or ``v`` where slower. Beyond the
    region, past the window or without either: ``v_base``."""
    (t_first, t_last), (s_in, s_out) = window, span
    if not (math.isfinite(s_in) and math.isfinite(t_last)) or now >= t_last or s > s_out:
        return v_base
    aim = min(GOAL_AIM, 0.5 * max(s_out - s_in, 0.0))

    def target(gap: float, duration: float) -> float:     # the cruise target that drives `gap` m in `duration`
        lo, hi = 0.0, v_cap
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _ramp_distance(v, mid, duration) < gap else (lo, mid)
        return float(0.5 * (lo + hi))

    late = t_last - now
    if _ramp_distance(v, v_base, late) < s_in + aim - s:
        return target(s_in + aim - s, late)
    early = t_first - now
    if early > 0 and _ramp_distance(v, v_base, early) > s_out - aim - s:
        if _ramp_distance(v, 0.0, early) > s_out - aim - s:
            # Not even a stop at the ramp rate waits long enough: slowing on to the base speed comes closest
            # without a stop (USA_Peach-1_1 at 0.6 s, 12.96 m/s: the target collapsed to 0 and the ego braked
            # at 8 m/s²; at 9.34 m/s it is in the region as the window opens).
            return min(v_base, v)
        return target(s_out - aim - s, early)
    return v_base


def true_poses(tracks: list[ObstacleTrack], times: np.ndarray) -> np.ndarray:
    """True poses ``[M,len(times),3]`` (x, y, yaw) of ``tracks`` at absolute ``times``, NaN where an obstacle
    is not present."""
    out = np.full((len(tracks), len(times), 3), np.nan)
    for m, tr in enumerate(tracks):
        ok = (times >= tr.t[0] - 1e-9) & (times <= tr.t[-1] + 1e-9)
        if ok.any():
            out[m, ok] = np.stack([np.interp(times[ok], tr.t, f) for f in (tr.x, tr.y, tr.yaw)], -1)
    return out


def most_obstacles_in_reach(tracks: list[ObstacleTrack], path, s0: float, v0: float, times: np.ndarray,
                            radius: float) -> int:
    """The most ``tracks`` present at one of ``times`` (absolute, s; ``times[0]`` the start) within ``radius``
    (m) of the stretch of ``path`` the ego can have reached by then: from ``s0`` (m) at ``v0`` (m/s) under full
    throttle (``_escape_speeds``, the KS model's bounds). An upper bound of the obstacle count a prediction of
    the episode holds, for the planner's warm-up (its compile shapes), so that no cycle compiles."""
    if not tracks or len(times) == 0:
        return 0
    dt = float(times[1] - times[0]) if len(times) > 1 else 1.0
    steps = len(times) - 1
    reach = _escape_speeds(v0, math.inf, dt, steps)                              # [T] m beyond s0
    poses = true_poses(tracks, times)
    present = np.isfinite(poses[..., 0])
    x, y = np.where(present, poses[..., 0], path.x[0]), np.where(present, poses[..., 1], path.y[0])
    s, _ = project(path, x, y)
    nearest = np.clip(s, s0, s0 + reach[None, :])                                # on the reachable stretch
    rx, ry = path.interpolate(nearest)[:2]
    near = present & (np.hypot(x - rx, y - ry) <= radius)
    return int(near.sum(axis=0).max())


def _escape_speeds(v0: float, accel: float, dt: float, steps: int) -> np.ndarray:
    """Arclength advanced ``[steps+1]`` (m) from 0 s under a constant acceleration command, bounded as the KS
    model bounds it (``bmw320i()``: braking at a_max, throttle at its speed-dependent bound, top speed)."""
    p = bmw320i()
    s, v, out = 0.0, v0, [0.0]
    for _ in range(steps):
        a = min(max(accel, -p.a_max), acceleration_bound(v, p))
        v_next = min(max(v + a * dt, 0.0), p.v_max)
        s += 0.5 * (v + v_next) * dt
        v = v_next
        out.append(s)
    return np.array(out)


def unavoidable_at_start(route: ScenarioRoute, start: dict, tracks: list[ObstacleTrack], t0: float, dt: float,
                         horizon: float = UNAVOIDABLE_HORIZON) -> bool:
    """True when every escape of the module docstring's set, from ``start`` (dict x, y, v in m, m/s) at
    absolute time ``t0`` (s), collides with a true box of ``tracks`` within ``horizon`` s (``dt`` grid)."""
    if not tracks:
        return False
    path, lanes = route.lanes.path, route.lanes
    s0, l0 = (float(c) for c in project(path, start["x"], start["y"]))
    offsets = [l0, 0.0] + ([lanes.width] if lanes.left is not None else []) + \
        ([-lanes.width] if lanes.right is not None else [])
    targets = [l for k, l in enumerate(offsets) if all(abs(l - m) > 0.5 for m in offsets[:k])]
    steps = max(int(round(horizon / dt)), 1)
    times = t0 + dt * np.arange(steps + 1)
    true = true_poses(tracks, times)
    lengths = np.array([tr.length for tr in tracks])
    widths = np.array([tr.width for tr in tracks])
    v0 = max(float(start["v"]), 0.0)
    shift = max(v0 * ESCAPE_LATERAL_TIME, 10.0)       # m of progress over which the offset changes
    for accel in ESCAPE_ACCELERATIONS:
        ds = _escape_speeds(v0, accel, dt, steps)
        for target in targets:
            u = np.clip(ds / shift, 0.0, 1.0)
            lat = l0 + (target - l0) * u * u * (3.0 - 2.0 * u)                 # smoothstep in progress
            dlat = (target - l0) * 6.0 * u * (1.0 - u) / shift * (ds < shift)
            rx, ry, theta, _, _ = path.interpolate(s0 + ds)
            pose = np.stack([rx - lat * np.sin(theta), ry + lat * np.cos(theta), theta + np.arctan(dlat)], -1)
            if boxes_collide_dc(pose, true, lengths, widths, ego_length=EGO_VEHICLE.length,
                                ego_width=EGO_VEHICLE.width) is None:
                return False
    return True
