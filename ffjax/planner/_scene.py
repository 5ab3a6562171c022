"""What one cycle knows about the road and the obstacles, in the route path's Frenet frame."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ffjax.interface import WorldView
from ffjax.world import FrenetState, ReferencePath, project, to_frenet

from ._config import PlannerConfig
from ._streams import StreamContext

__all__ = ["Scene", "analyse_scene", "lane_of", "stream_context"]


@dataclass(frozen=True)
class Scene:
    """The cycle's start state, lanes, leader/overtaking situation and intersection targets.

    Lane centres are offsets l on the route path: ``init`` (the route lane, 0), ``left``, ``right``.
    Obstacle arrays are ``[M]``: arclength and offset of the centre at t = 0 and speed along the path.
    ``lateral_room`` (m): how far off a lane centre the ego's centre may go and keep its footprint
    ``PlannerConfig.lane_margin`` inside the route lane's narrowest point over the stretch its plans can reach;
    ``corridor`` (m): the offsets l the ego's centre keeps within on that stretch (the lane's edge less the same
    margin, on each side without a lane to change into; widened to include the start and its drift).
    ``followers`` ``[M]``: the obstacles wholly behind the ego in its lane (centre within ``FOLLOWER_LANE_HALF``
    of the lane centre) moving along it (``PlannerConfig.followers_yield``). ``route_lane_l`` (m): the offset the
    streams aim for in the route lane (its centre, 0, except near a goal region that lies off it:
    ``WorldView.goal_l`` within ``lateral_room``). ``obstacle_decel`` ``[M]`` (m/s², >= 0): the braking leaders'
    deceleration (``_braking.py``), 0 for every other obstacle; empty = none. ``near_goal``: the goal region
    is within ``PlannerConfig.roi`` or ``goal_lane_time`` ahead (the route lane is the lane to be in);
    ``goal_close``: within ``roi`` (or behind: the ego is beside it), where getting into it outranks comfort.
    ``hurry``: cruising within the comfort limits would reach the goal region only after its time window
    closes (``WorldView.goal_deadline``), in this cycle or (the planner latches it) an earlier one of the episode:
    the cruise target keeps only the physical curve limit and no candidate pays the comfort penalty.
    """

    start: FrenetState
    lanes: dict
    current: str
    v_desired: float
    obstacle_s: np.ndarray
    obstacle_l: np.ndarray
    obstacle_v: np.ndarray
    obstacle_lane: list
    obstacle_half_length: np.ndarray
    ego_half_length: float
    there_is_front_obs: bool
    stop_s: float | None
    entry_s: float | None
    conflict: tuple[float, float] | None
    before_intersection: bool
    lateral_room: float = float("inf")
    corridor: tuple[float, float] = (-float("inf"), float("inf"))
    followers: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    route_lane_l: float = 0.0
    obstacle_decel: np.ndarray = field(default_factory=lambda: np.zeros(0))
    near_goal: bool = False
    goal_close: bool = False
    hurry: bool = False

    @property
    def on_init_lane(self) -> bool:
        return self.current == "init"

    def follower_rows(self, rows: int) -> np.ndarray:
        """``[rows]`` ``followers`` padded with False to a prediction's rows (its reservation or padding rows
        after the M obstacles)."""
        padded = np.zeros(rows, bool)
        padded[: len(self.followers)] = self.followers
        return padded


def _lane_offset(route: ReferencePath, neighbour: ReferencePath | None, s0: float) -> float | None:
    if neighbour is None:
        return None
    x, y, _, _, _ = route.interpolate(s0 + 15.0)
    s_n, _ = project(neighbour, x, y)
    nx, ny, _, _, _ = neighbour.interpolate(s_n)
    _, l = project(route, nx, ny)
    return float(l)


def lane_of(l_value: float, lanes: dict) -> str:
    """The lane ("init", "left", "right") whose centre offset in ``lanes`` (m; None where it has none) is nearest
    to the offset ``l_value`` (m)."""
    options = {k: v for k, v in lanes.items() if v is not None}
    return min(options, key=lambda k: abs(options[k] - l_value))


#: m: how far into the goal region the ego must get before its window closes (``_late``)
GOAL_REACH = 1.0
#: s: the comfortable estimate (``_late``) must arrive this long before the goal's window closes: the comfort
#: scoring slows for more than the cruise target does (a curve's jerk over the whole grid). DEU_Ffb-1_1 (57 m in
#: 5 s from 14 m/s, curves in the goal region) arrives 0.9 s late within the comfort limits, in time without.
HURRY_SLACK = 2.0


def _late(view: WorldView, s0: float, v0: float, v_cruise: float, comfort) -> bool:
    """Whether from arclength s0 (m) at v0 (m/s) a speed change to ``v_cruise`` (m/s) at the ``comfort``
    acceleration or deceleration, then cruising, gets ``GOAL_REACH`` m past ``view.goal_s`` only later than
    ``HURRY_SLACK`` before ``view.goal_deadline``."""
    left = view.goal_deadline - view.time - HURRY_SLACK
    need = view.goal_s + GOAL_REACH - s0
    if not (np.isfinite(left) and np.isfinite(need)) or left <= 0.0 or need <= 0.0:
        return False
    rate = comfort.acc if v_cruise > v0 else comfort.dec
    t_ramp = min(left, abs(v_cruise - v0) / rate)
    v_ramp_end = v0 + np.sign(v_cruise - v0) * rate * t_ramp
    return 0.5 * (v0 + v_ramp_end) * t_ramp + v_cruise * (left - t_ramp) < need


#: m/s²: the comfort curve speed's jerk term (v³·|dκ/ds|) holds only up to the speed at which the curvature
#: there swings the lateral acceleration v²·|κ| to this: a centre line's wobble (large |dκ/ds| at small |κ|)
#: swings less than a curve. USA_US101-6_1, straight within |κ| ≤ 0.0017, wobbles at |dκ/ds| ≈ 1.3e-4 /m²,
#: which capped the target at 18.4 m/s under a goal asking ≥ 18.2 m/s and a 24 m/s traffic; inD's
#: DEU_AAH-1_10001, within |κ| ≤ 0.006 for 60 m, wobbles at 0.005 /m² (a 5 m/s cap, its goal window missed).
WOBBLE_LAT_ACC = 1.0


def _curve_speed(route: ReferencePath, s0: float, v0: float, config: PlannerConfig, comfort) -> float:
    """The cruise target's curvature limit over the route ahead of s0 (m; v0: the start speed, m/s): v ≤
    sqrt(a_lat/κ), and with comfort limits v ≤ sqrt(lat_acc/κ) and v ≤ cbrt(lat_jerk/|dκ/ds|) (the lateral
    jerk of a curve entered at constant speed is v³·dκ/ds), at each point raised to sqrt(``WOBBLE_LAT_ACC``/|κ|)
    where that is more. ``comfort``: the ``ComfortLimits`` (``config.comfort``, or None: only a_lat_max)."""
    lookahead = max(30.0 if comfort is None else comfort.curve_lookahead, 4.0 * v0)
    ahead = (route.s >= s0) & (route.s <= s0 + lookahead)
    if not ahead.any():
        return np.inf
    kappa = np.maximum(np.abs(route.kappa[ahead]), 1e-6)
    if comfort is None:
        return float(np.sqrt(config.a_lat_max / kappa.max()))
    v_acc = float(np.sqrt(min(config.a_lat_max, comfort.lat_acc) / kappa.max()))
    dkappa = np.maximum(np.abs(np.gradient(route.kappa, route.s)[ahead]), 1e-9)
    v_jerk = np.maximum(np.cbrt(comfort.lat_jerk / dkappa), np.sqrt(WOBBLE_LAT_ACC / kappa))
    return float(min(v_acc, v_jerk.min()))


#: m: an obstacle behind the ego whose centre is within this of the ego's lane centre follows it in that lane
FOLLOWER_LANE_HALF = 1.0
#: an obstacle follows along the lane only while its lateral speed is below this share of its speed along it
FOLLOWER_MAX_SLIP = 0.3


def _followers(s_o, l_o, speed, lateral, half, s0: float, ego_half: float, lane_l: float) -> np.ndarray:
    """``[M]`` bool: wholly behind the ego (front behind its rear), within ``FOLLOWER_LANE_HALF`` of its lane
    centre ``lane_l`` and moving along the lane (forward, slip below ``FOLLOWER_MAX_SLIP``)."""
    return ((s_o + half < s0 - ego_half) & (np.abs(l_o - lane_l) < FOLLOWER_LANE_HALF) & (speed > 0.0)
            & (np.abs(lateral) < FOLLOWER_MAX_SLIP * speed))


#: s: a follower in the ego's lane that, faster than the cruise target, would close up to the ego's bumper within
#: this time were the ego to cruise at that target (both at their speeds) sets the pace: the target rises to its
#: speed, up to ``WorldView.v_limit``. A driver keeps up with the traffic behind rather than be run into, and a
#: recorded follower does not react (USA_US101-27_3: a 13.7 m/s target under a follower at 18-21 m/s,
#: rear-ended at 7.1 s; DEU_LocationALower36-1_36376: 26.5 m/s under 32 m/s, at 2.0 s).
PACE_TIME = 8.0


def _paced_speed(v_des: float, v_limit: float | None, followers: np.ndarray, s_o, speed, half, s0: float,
                 ego_half: float) -> float:
    """The cruise target ``v_des`` (m/s) raised to the speed of the fastest follower (``followers`` ``[M]``,
    arclength ``s_o``, speed ``speed``, half length ``half``) that would catch the ego within ``PACE_TIME``,
    at most to ``v_limit`` (m/s; None: no raise)."""
    if v_limit is None or v_limit <= v_des or not followers.any():
        return v_des
    gap = (s0 - ego_half) - (s_o + half)                                    # [M] bumper gap behind, m
    closing = followers & (speed > v_des) & (gap < PACE_TIME * (speed - v_des))
    return float(min(max(v_des, float(speed[closing].max())), v_limit)) if closing.any() else v_des


#: The corridor of a start at or beyond its edge is widened by START_SLACK m plus the drift of its lateral speed
#: l̇ under a START_RETURN_ACC m/s² pull-back (l̇²/2A): widened to l0 only, every candidate of a start drifting
#: outward left it within a step (DEU_AAH1-2_76900: l0 on the edge, l̇ = 0.28 m/s, all 540 level-1 candidates
#: failed ok_corridor, the fallback braked to a stop and a recorded follower ran into the ego).
START_SLACK, START_RETURN_ACC = 0.01, 1.0


#: m/s: a car ahead in the route lane slower than this blocks it: passing it stays a reason to change lanes even
#: close to the goal (``PlannerConfig.goal_lane_time``).
BLOCKING_SPEED = 1.0


def analyse_scene(view: WorldView, prediction, config: PlannerConfig, hurry: bool = False) -> Scene:
    """Start state, lane centres, obstacles in the route frame, leader and intersection targets; ``hurry``:
    an earlier cycle of the episode was in a hurry (``Scene.hurry`` stays on)."""
    route = view.lanes.path
    start = to_frenet(route, view.ego)
    s0 = float(start.s)
    lanes = {"init": 0.0, "left": _lane_offset(route, view.lanes.left, s0),
             "right": _lane_offset(route, view.lanes.right, s0)}
    current = lane_of(float(start.l), lanes)
    m = prediction.num_obstacles
    if m:
        xy0 = prediction.xy[:, 0, :2, :].astype(np.float64)          # [M,2 steps,2], most probable mode
        s_o, l_o = project(route, xy0[..., 0], xy0[..., 1])
        speed = (s_o[:, 1] - s_o[:, 0]) / prediction.dt
        lateral = (l_o[:, 1] - l_o[:, 0]) / prediction.dt
        s_o, l_o = s_o[:, 0], l_o[:, 0]
    else:
        s_o = l_o = speed = lateral = np.zeros(0)
    nearest = [lane_of(l, lanes) for l in l_o]
    obstacle_lane = [lane if abs(l - lanes[lane]) < 2.5 else "off" for l, lane in zip(l_o, nearest)]
    half = 0.5 * np.asarray(prediction.length, float)
    ego_half = 0.5 * view.ego_length
    hurry = config.comfort is not None and config.goal_hurry and (hurry or _late(
        view, s0, float(start.ds), min(view.v_desired, _curve_speed(route, s0, float(start.ds), config,
                                                                    config.comfort)), config.comfort))
    # In a hurry the curves are taken at a_lat_max, not at the comfort bound.
    curve_speed = _curve_speed(route, s0, float(start.ds), config, comfort=None if hurry else config.comfort)
    v_des = min(view.v_desired, curve_speed)
    # A slower obstacle in the route lane that the ego has not yet passed (any lane), within the ROI.
    ahead = [(s_o[i] + half[i] > s0 - ego_half - config.passed_margin) and (s_o[i] - s0 < config.roi)
             and obstacle_lane[i] == "init" and speed[i] < v_des - 1.0 for i in range(m)]
    # The route lane is the goal's lane: close to the goal region a slower car ahead in it no longer counts, so
    # the ego neither leaves the lane to pass it nor stays out of it (it slots in behind instead); one that
    # (nearly) stands blocks the way to the goal and still does.
    near_goal = view.goal_s - s0 < max(config.roi, config.goal_lane_time * float(start.ds))
    if near_goal:
        ahead = [a and speed[i] < BLOCKING_SPEED for i, a in enumerate(ahead)]
    stop_s = entry_s = None
    if view.conflict_s is not None:
        stop_s = view.conflict_s[0] - ego_half - config.stop_margin
    if np.isfinite(view.distance_to_intersection):
        entry_s = s0 + view.distance_to_intersection - ego_half - config.stop_margin
    # The stretch a plan (a first segment and a chained one, at up to the faster of v0 and the target) covers.
    reach = 2.0 * config.sampling.grid_horizon * max(float(start.ds), v_des, 1.0)
    keep = 0.5 * view.ego_width + config.lane_margin
    room = view.lanes.room(s0 - ego_half, s0 + reach, keep)
    l_min, l_max = view.lanes.corridor(s0 - ego_half, s0 + reach, keep)
    l0, dl0 = float(start.l), float(start.dl)
    # Near a goal region off the lane's centre line the route lane's target moves into it, as far as the lane allows.
    route_lane_l = float(np.clip(view.goal_l, -room, room)) if near_goal and view.goal_l is not None else 0.0
    # Widened to hold the start (and the drift of its lateral motion before a pull-back can stop it)
    drift_left = START_SLACK + (dl0 ** 2 / (2.0 * START_RETURN_ACC) if dl0 > 0 else 0.0)
    drift_right = START_SLACK + (dl0 ** 2 / (2.0 * START_RETURN_ACC) if dl0 < 0 else 0.0)
    followers = _followers(s_o, l_o, speed, lateral, half, s0, ego_half, lanes[current])
    v_limit = None if view.v_limit is None else min(view.v_limit, curve_speed)
    v_des = _paced_speed(v_des, v_limit, followers, s_o, speed, half, s0, ego_half)
    return Scene(start=start, lanes=lanes, current=current, v_desired=v_des, obstacle_s=s_o, obstacle_l=l_o,
                 obstacle_v=speed, obstacle_lane=obstacle_lane, obstacle_half_length=half,
                 ego_half_length=ego_half, there_is_front_obs=bool(any(ahead)), stop_s=stop_s, entry_s=entry_s,
                 conflict=view.conflict_s,
                 before_intersection=entry_s is not None and -1.0 < view.distance_to_intersection < 40.0,
                 lateral_room=room, corridor=(min(l_min, l0 - drift_right), max(l_max, l0 + drift_left)),
                 followers=followers, route_lane_l=route_lane_l, near_goal=bool(near_goal),
                 goal_close=bool(view.goal_s - s0 < config.roi),
                 hurry=bool(hurry))


#: A neighbour lane is closed to lane changes while a vehicle in it is, or within this many seconds will be
#: (both at their speeds), alongside the ego (bumpers closer than ``ALONGSIDE_GAP`` m): a careful driver lets
#: it pass, or overtakes it, before moving over, even where a slow lateral drift would clear it.
ALONGSIDE_TIME = 3.0
ALONGSIDE_GAP = 2.0
#: m/s²: the slow-down behind a slower car ahead in a neighbour lane that still lets the ego change in behind it.
DROP_IN_DECEL = 1.5


def _alongside(scene: Scene, lane: str, s0: float, v0: float, t0: float) -> bool:
    """Whether an obstacle in ``lane`` is alongside the ego (at s0, v0 from time t0) within ``ALONGSIDE_TIME``."""
    tau = np.linspace(0.0, ALONGSIDE_TIME, 7)
    for i, lane_i in enumerate(scene.obstacle_lane):
        if lane_i != lane:
            continue
        s_i, v_i = scene.obstacle_s[i] + scene.obstacle_v[i] * t0, scene.obstacle_v[i]
        reach = scene.obstacle_half_length[i] + scene.ego_half_length + ALONGSIDE_GAP
        # A slower car ahead that a gentle slow-down drops in behind is a leader to be, not a car alongside.
        if s_i - s0 > reach and 0.0 <= v_i < v0 and s_i - s0 - (v0 - v_i) ** 2 / (2.0 * DROP_IN_DECEL) > reach:
            continue
        if np.any(np.abs(s_i + v_i * tau - (s0 + v0 * tau)) < reach):
            return True
    return False


#: m/s: below this start speed the streams keep the lateral offset the start has (``stream_context``)
CREEP_SPEED = 1.0


def _leader_state(scene: Scene, i: int, t0: float) -> tuple[float, float, float]:
    """Obstacle ``i``'s arclength at time t0 (m), and the arclength and speed (m, m/s) the streams follow it at:
    at its speed, or, for a braking leader, where it will stand (braking on at ``obstacle_decel`` to a stop)."""
    s_i, v_i = scene.obstacle_s[i], scene.obstacle_v[i]
    decel = float(scene.obstacle_decel[i]) if len(scene.obstacle_decel) else 0.0
    if decel <= 0.0 or v_i <= 0.0:        # (an oncoming car, v < 0, is advanced backwards, followed at 0 m/s)
        return s_i + v_i * t0, s_i + v_i * t0, max(v_i, 0.0)
    tau = min(t0, v_i / decel)
    stand = s_i + v_i ** 2 / (2.0 * decel)
    return s_i + v_i * tau - 0.5 * decel * tau ** 2, stand, 0.0


def _lane_leaders(scene: Scene, s0: float, t0: float) -> dict[str, tuple[float, float]]:
    """The nearest obstacle ahead of s0 in each lane at time t0, in one pass over the obstacles: where the ego
    centre would be at zero gap behind it and the speed to follow it at (``_leader_state``), m and m/s, keyed by
    ``Scene.obstacle_lane``; a lane without one is absent."""
    leaders: dict[str, tuple[float, float]] = {}
    nearest: dict[str, float] = {}
    for i, lane_i in enumerate(scene.obstacle_lane):
        s_i, s_follow, v_follow = _leader_state(scene, i, t0)
        if s0 < s_i < nearest.get(lane_i, np.inf):
            nearest[lane_i] = s_i
            leaders[lane_i] = (s_follow - scene.obstacle_half_length[i] - scene.ego_half_length, v_follow)
    return leaders


def stream_context(scene: Scene, s0: float, v0: float, l0: float, t0: float, a0: float = 0.0) -> StreamContext:
    """The streams' context at a configuration (s0, v0, l0, acceleration a0) reached at time t0 (obstacles
    advanced at their speed; a braking leader's targets are behind where it will stand)."""
    lane = lane_of(l0, scene.lanes)
    leaders = _lane_leaders(scene, s0, t0)
    leader = leaders.get(lane)
    left, right = {"init": ("left", "right"), "left": (None, "init"), "right": ("init", None)}[lane]
    left_l = scene.lanes[left] if left and not _alongside(scene, left, s0, v0, t0) else None
    right_l = scene.lanes[right] if right and not _alongside(scene, right, s0, v0, t0) else None
    # A change may slow to the speed of the car it will follow in the new lane.
    left_v, right_v = (leaders.get(side, (0.0, np.inf))[1] if side else np.inf for side in (left, right))
    # Creeping, the streams hold the start's lateral offset: a lateral move in time at a walking pace turns the
    # ego on the spot (the path curvature l̈/ṡ² grows without bound as ṡ -> 0, and the move is rejected or,
    # where it passes, swings the ego's corners off the road).
    lane_l = (scene.route_lane_l if lane == "init" else scene.lanes[lane]) if v0 >= CREEP_SPEED else l0
    return StreamContext.create(
        s0=s0, v0=v0, a0=a0, lane_l=lane_l, v_desired=scene.v_desired,
        left_l=left_l or 0.0, has_left=left_l is not None, right_l=right_l or 0.0, has_right=right_l is not None,
        left_leader_v=left_v, right_leader_v=right_v,
        leader_s=leader[0] if leader else 0.0, leader_v=leader[1] if leader else 0.0, has_leader=leader is not None,
        overtaking=scene.there_is_front_obs and lane != "init",
        stop_s=scene.stop_s or 0.0, has_stop=scene.stop_s is not None,
        entry_s=scene.entry_s or 0.0, has_entry=scene.entry_s is not None, lateral_room=scene.lateral_room)
