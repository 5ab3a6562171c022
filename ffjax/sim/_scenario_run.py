"""Closed-loop runs of any CommonRoad scenario's planning problem: ``run_scenario`` -> ``ScenarioEpisode``.

The ego starts at the planning problem's initial state and follows the route lane of
``ffjax.world.scenario_route``; the scenario's own obstacles move as recorded (non-reactive), present only
within their recorded time spans (``_scenario_world``). The loop runs at the scenario's time step and
re-plans every ``round(planner.timing.cycle_dt / dt)`` steps (0.2 s on 0.1, 0.2, 0.04 and 1/30 s files);
between re-plans the ego drives the plan with the BMW 320i's KS model (``_ks_follow``; ``tracking="perfect"``
copies the plan's states) and re-plans from the state it reached, with the plan's acceleration while it is on
its plan (``_replan_acceleration``). Each cycle the
predictor sees the past ``HISTORY`` s of the obstacles within ``sensor_range`` of the ego (past states
only). Judged on every scenario step, with the same drivability-checker adapter as ``run_episode``:
collisions against the true boxes (a hit from behind by a faster recorded obstacle is ``rear_ended``,
anything else the ego's ``collision``), off-road against the road boundary (or the centre on no lanelet),
and success as CommonRoad's ``GoalRegion.is_reached`` (position, time, velocity, orientation where given);
the run times out when the goal's time window closes. Every run ends in a ``ScenarioEpisode`` — an
unreadable file, a problem without a route or a planner exception is an ``error`` with its reason, a file
without a planning problem ``skipped`` — and, when the ego drove at all, a CommonRoad solution checked
with the solution checker (``_solution``). A trajectory the checker rejects is not a success.
"""
from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from ffjax.collision import RoadBoundaryChecker, boxes_collide_dc
from ffjax.interface import Planner, WorldView
from ffjax.vehicle import EGO_VEHICLE, bmw320i
from ffjax.world import (
    CartesianState,
    LoadedScenario,
    ScenarioError,
    distance_to_intersection,
    histories,
    load_scenario,
    map_features,
    project,
    scenario_route,
)

from ._ks_follow import centre_motion, follow_plan
from ._scenario_world import (
    UNAVOIDABLE_HORIZON,
    desired_speed,
    goal_time_window,
    most_obstacles_in_reach,
    scenario_obstacles,
    timed_speed,
    true_poses,
    unavoidable_at_start,
)
from ._scenarios import HISTORY, HISTORY_DT
from ._solution import check_solution, make_solution, write_solution

__all__ = ["SCENARIO_OUTCOMES", "ScenarioEpisode", "run_scenario"]

SCENARIO_OUTCOMES = ("goal", "collision", "rear_ended", "offroad", "timeout", "skipped", "error")
NO_WINDOW_LIMIT = 30.0       # s driven when the goal has no time window
SENSOR_RANGE = 150.0         # m: obstacles farther from the ego are not handed to the predictor


@dataclass
class ScenarioEpisode:
    """The result of one planning problem's closed-loop run.

    ``outcome`` is one of ``SCENARIO_OUTCOMES``; ``reason`` says why (for every outcome but goal);
    ``goal_time`` s after the start when the goal was reached (None otherwise); ``min_distance`` m,
    the smallest footprint-to-footprint distance to any present obstacle over the run; latencies are
    per planning cycle (ms); ``states`` the driven states, one dict (t, x, y, yaw, v, a, kappa) per
    scenario step from the initial state; ``solution_valid`` the solution checker's verdict (None when
    not checked) and ``solution_check`` the failing check. ``unavoidable_at_start`` (collision and
    rear_ended only, None otherwise): no escape from the initial state stays collision free for
    ``UNAVOIDABLE_HORIZON`` s (``_scenario_world.unavoidable_at_start``) — a property of the recorded
    scenario, not a planner failure. ``v_desired`` is the cruise speed the goal or the map gives (m/s,
    ``v_source`` says which); each cycle hands the planner ``timed_speed`` of it (the goal's time window).
    ``speed_ratio``: the file's recorded speeds over its positions' speed (``ScenarioObstacles``; off 1, the
    obstacles' speeds were derived from positions).
    """

    scenario: str
    problem_id: int | None
    outcome: str
    reason: str = ""
    goal_time: float | None = None
    time: float = 0.0
    dt: float = math.nan
    replan_steps: int = 0
    min_distance: float = math.inf
    collided_with: int | None = None
    cycles: int = 0
    latency_median_ms: float = math.nan
    latency_max_ms: float = math.nan
    prediction_ms: float = math.nan
    v_desired: float = math.nan
    v_source: str = ""
    lane_changes: int = 0
    dropped_obstacles: list = field(default_factory=list)
    speed_ratio: float = 1.0
    unavoidable_at_start: bool | None = None
    solution_valid: bool | None = None
    solution_check: str = ""
    solution_path: str | None = None
    states: list = field(default_factory=list)
    latencies_ms: list = field(default_factory=list)
    warmup_s: float = 0.0
    check_s: float = 0.0

    @property
    def success(self) -> bool:
        """Goal reached and the solution checker accepted the driven trajectory."""
        return self.outcome == "goal" and self.solution_valid is True


def _state_at(traj, t: float) -> dict:
    out = {k: float(np.interp(t, traj.t, getattr(traj, k))) for k in ("x", "y", "v", "a", "kappa")}
    out["yaw"] = float(np.interp(t, traj.t, np.unwrap(traj.yaw)))
    out["v"] = max(out["v"], 0.0)
    return out


def _box_distance(ego: dict, pose: np.ndarray, length: float, width: float) -> float:
    """Footprint-to-footprint distance, m (exact with shapely when close, centre distance minus the
    half diagonals otherwise)."""
    centre = math.hypot(pose[0] - ego["x"], pose[1] - ego["y"])
    bound = centre - 0.5 * math.hypot(EGO_VEHICLE.length, EGO_VEHICLE.width) - 0.5 * math.hypot(length, width)
    if bound > 5.0:
        return bound
    from shapely.geometry import Polygon  # noqa: PLC0415

    def box(x, y, yaw, l, w):
        c, s = math.cos(yaw), math.sin(yaw)
        return Polygon([(x + c * dx - s * dy, y + s * dx + c * dy)
                        for dx, dy in ((l / 2, w / 2), (-l / 2, w / 2), (-l / 2, -w / 2), (l / 2, -w / 2))])
    return float(box(ego["x"], ego["y"], ego["yaw"], EGO_VEHICLE.length, EGO_VEHICLE.width).distance(
        box(pose[0], pose[1], pose[2], length, width)))


def _rear_ended(ego: dict, track, now: float) -> bool:
    """A recorded obstacle behind the ego's centre, faster than the ego, drove into it."""
    st = track.state_at(now)
    ahead = math.cos(ego["yaw"]) * (st["x"] - ego["x"]) + math.sin(ego["yaw"]) * (st["y"] - ego["y"])
    return bool(ahead < 0.0 and st["v"] > ego["v"] + 0.5)


#: m/s: the KS follower is on its plan when its speed is within this of the plan's (``_replan_acceleration``).
ON_PLAN_SPEED = 0.3


def _replan_acceleration(ego: dict, trajectory, t: float, tracking: str) -> float:
    """The acceleration the next cycle starts from (m/s²): the plan's at ``t`` where the KS follower is on its
    plan, else the follower's own. The follower holds each scenario step's acceleration constant (the KS input,
    as the solution checker reconstructs it), the mean of the plan's over the step: restarting from it, every
    cycle fell a step's worth of jerk behind the plan's ramp (ZAM-Ramp-1_1 ramped from rest at half the plan's
    jerk and missed its goal by 0.1 m)."""
    if tracking != "ks":
        return ego["a"]
    v_plan = float(np.interp(t, trajectory.t, trajectory.v))              # the centre's, as the plan's
    if abs(v_plan - _planner_state(ego, ego["a"], tracking).v) > ON_PLAN_SPEED:
        return ego["a"]
    return float(np.interp(t, trajectory.t, trajectory.a))


def _planner_state(ego: dict, a: float, tracking: str) -> CartesianState:
    """The ego as the planner sees it, at ``a`` m/s²: its footprint centre's position, direction of motion, speed
    and path curvature. A KS state holds the body's heading and the rear axle's speed and curvature, from which
    the centre's motion differs in curves (``_ks_follow.centre_motion``); perfect tracking holds the plan's."""
    if tracking != "ks":
        return CartesianState(ego["x"], ego["y"], ego["yaw"], ego["v"], a, ego["kappa"])
    heading, speed, kappa = centre_motion(ego["yaw"], ego["v"], ego["kappa"], bmw320i().rear_to_center)
    return CartesianState(ego["x"], ego["y"], heading, speed, a, kappa)


def _ks_state(st: dict, step: int):
    from commonroad.scenario.state import KSState  # noqa: PLC0415

    return KSState(time_step=step, position=np.array([st["x"], st["y"]]), velocity=st["v"], orientation=st["yaw"],
                   steering_angle=0.0)


def run_scenario(scenario: str | Path | LoadedScenario, planner: Planner, predictor, *, problem_id: int | None = None,
                 warmup: bool = True, solution_dir: str | Path | None = None, check: bool = True,
                 sensor_range: float = SENSOR_RANGE, tracking: str = "ks") -> ScenarioEpisode:
    """Run one planning problem of ``scenario`` (a file or a loaded scenario) closed loop; never raises for
    the scenario's or the planner's faults (they become ``error`` episodes, see the module docstring).

    ``predictor``: a predictor, or a predictor class that takes the scenario's obstacle tracks
    (``ffjax.predict.GroundTruthPredictor``: the recorded future, an oracle that tells which failures a perfect
    prediction would remove; every other predictor sees only the past).
    ``problem_id``: the planning problem to plan (default: the lowest id). ``solution_dir``: where the
    CommonRoad solution XML goes (not written when None); ``check``: run the solution checker.
    ``tracking``: ``"ks"`` drives each plan with the BMW 320i's KS model (``_ks_follow``: states the solution
    checker can reproduce), ``"perfect"`` copies the plan's states (as ``run_episode`` does).

    Raises:
        TypeError: ``planner`` does not implement ``ffjax.interface.Planner``.
    """
    if not isinstance(planner, Planner):
        raise TypeError(f"planner: {type(planner).__name__} does not implement ffjax.interface.Planner")
    if tracking not in ("ks", "perfect"):
        raise ValueError(f"tracking must be 'ks' or 'perfect', got {tracking!r}")
    name = str(scenario.source if isinstance(scenario, LoadedScenario) else scenario)
    try:
        loaded = scenario if isinstance(scenario, LoadedScenario) else load_scenario(scenario)
    except ScenarioError as err:
        return ScenarioEpisode(name, problem_id, "error", reason=f"unreadable: {err}")
    if not loaded.planning_problems.planning_problem_dict:
        return ScenarioEpisode(name, problem_id, "skipped", reason="no planning problem", dt=loaded.dt)
    try:
        problem = loaded.planning_problem(problem_id)
    except ScenarioError as err:
        return ScenarioEpisode(name, problem_id, "error", reason=str(err), dt=loaded.dt)
    episode = ScenarioEpisode(name, int(problem.planning_problem_id), "timeout", dt=loaded.dt)
    try:
        _drive(loaded, problem, planner, predictor, episode, warmup=warmup, sensor_range=sensor_range,
               tracking=tracking)
    except Exception as err:  # noqa: BLE001 - one scenario's fault must not end a benchmark
        frame = traceback.extract_tb(err.__traceback__)[-1]
        episode.outcome = "error"
        episode.reason = f"{type(err).__name__}: {err} ({Path(frame.filename).name}:{frame.lineno})"[:400]
    if len(episode.states) > 1 and (check or solution_dir is not None):
        t0 = time.perf_counter()
        try:
            solution = make_solution(loaded.scenario, int(problem.planning_problem_id), episode.states,
                                     int(cast(int, problem.initial_state.time_step)), inputs=tracking == "ks")
            if solution_dir is not None:
                episode.solution_path = str(write_solution(solution, solution_dir))
            if check:
                verdict = check_solution(loaded.scenario, problem, solution, dropped=episode.dropped_obstacles)
                episode.solution_valid = verdict.valid
                episode.solution_check = verdict.failed_check + (f": {verdict.message}" if verdict.message else "")
        except Exception as err:  # noqa: BLE001
            episode.solution_valid = False
            episode.solution_check = f"solution not built: {type(err).__name__}: {err}"[:300]
        episode.check_s = time.perf_counter() - t0
    return episode


def _drive(loaded: LoadedScenario, problem, planner: Planner, predictor, episode: ScenarioEpisode, *,
           warmup: bool, sensor_range: float, tracking: str) -> None:
    """The loop of ``run_scenario``; fills ``episode`` in place (outcome, states, metrics)."""
    net, dt = loaded.scenario.lanelet_network, loaded.dt
    init = problem.initial_state
    step0 = int(init.time_step)
    t_start = step0 * dt
    window = goal_time_window(problem.goal, dt)
    t_last = window[1]
    end_step = int(math.floor(t_last / dt + 1e-9)) if math.isfinite(t_last) else step0 + round(NO_WINDOW_LIMIT / dt)
    obstacles = scenario_obstacles(loaded.scenario, problem, (end_step + 1) * dt)
    episode.dropped_obstacles = list(obstacles.dropped)
    episode.speed_ratio = obstacles.speed_ratio
    route = scenario_route(net, problem)
    episode.lane_changes = route.lane_changes
    episode.v_desired, v_cap, episode.v_source = desired_speed(net, route, problem, obstacles, dt)
    timing = planner.timing
    replan = max(int(round(timing.cycle_dt / dt)), 1)
    episode.replan_steps = replan
    tracks = obstacles.tracks
    if isinstance(predictor, type):
        predictor = predictor(tracks)
    lengths = np.array([tr.length for tr in tracks])
    widths = np.array([tr.width for tr in tracks])
    features = map_features(net)
    boundary = RoadBoundaryChecker(net)
    v0 = float(getattr(init, "velocity", 0.0) or 0.0)
    yaw_rate = float(getattr(init, "yaw_rate", 0.0) or 0.0)
    ego = dict(x=float(init.position[0]), y=float(init.position[1]), yaw=float(getattr(init, "orientation", 0.0)),
               v=max(v0, 0.0), a=float(getattr(init, "acceleration", 0.0) or 0.0),
               kappa=yaw_rate / v0 if v0 > 1.0 and tracking == "perfect" else 0.0)   # KS starts unsteered
    episode.states = [dict(t=t_start, **ego)]
    # A start that already touches the road boundary (some recorded files) counts as off-road only once
    # the ego has been clear of it.
    armed = not boundary.collides(ego["x"], ego["y"], ego["yaw"], EGO_VEHICLE.length, EGO_VEHICLE.width)
    a_start = ego["a"]
    predict_ms = []
    planner.reset()
    step = step0
    while step < end_step:
        now = round(step * dt, 9)
        alive = [tr for tr in tracks if tr.t[0] <= now + 1e-9 <= tr.t[-1] + 2e-9
                 and math.hypot(tr.state_at(now)["x"] - ego["x"], tr.state_at(now)["y"] - ego["y"]) < sensor_range]
        history = histories(alive, now, duration=HISTORY, dt=HISTORY_DT)
        t0 = time.perf_counter()
        prediction = predictor.predict(history, features, dt=timing.prediction_dt, num_steps=timing.prediction_steps)
        predict_ms.append(1e3 * (time.perf_counter() - t0))
        s_ego, _ = project(route.lanes.path, ego["x"], ego["y"])
        v_now = timed_speed(episode.v_desired, v_cap, float(s_ego), ego["v"], now, window,
                            (route.goal_s, route.goal_s_end))
        view = WorldView(time=now, ego=_planner_state(ego, a_start, tracking),
                         lanes=route.lanes, distance_to_intersection=distance_to_intersection(
                             net, route.lanes.path, float(s_ego)),
                         conflict_s=route.conflict_s, goal=problem.goal, goal_s=route.goal_s, goal_l=route.goal_l,
                         goal_deadline=window[1], v_desired=v_now, v_limit=max(v_cap, v_now),
                         scenario=loaded)
        if warmup and episode.cycles == 0:
            t0 = time.perf_counter()
            # Compile for the most obstacles the sensor can see in this episode, not just the first cycle's.
            in_reach = most_obstacles_in_reach(tracks, route.lanes.path, float(s_ego), ego["v"],
                                               dt * np.arange(step, end_step, replan),
                                               sensor_range + route.lanes.width)
            planner.warmup(view, prediction, max_obstacles=max(in_reach, prediction.num_obstacles))
            episode.warmup_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        plan = planner.plan(view, prediction)
        episode.latencies_ms.append(1e3 * (time.perf_counter() - t0))
        episode.cycles += 1
        n = min(replan, end_step - step)
        offsets = dt * np.arange(1, n + 1)
        states = follow_plan(ego, plan.trajectory, dt, n) if tracking == "ks" else \
            [_state_at(plan.trajectory, float(o)) for o in offsets]
        ego_pose = np.array([[st["x"], st["y"], st["yaw"]] for st in states])
        true = true_poses(tracks, now + offsets)
        hit = boxes_collide_dc(ego_pose, true, lengths, widths, ego_length=EGO_VEHICLE.length,
                               ego_width=EGO_VEHICLE.width) if len(tracks) else None
        last = n if hit is None else hit.step + 1
        for j in range(last):
            episode.states.append(dict(t=now + float(offsets[j]), **states[j]))
            present = np.flatnonzero(np.isfinite(true[:, j, 0]))
            for m in present:
                episode.min_distance = min(episode.min_distance,
                                           _box_distance(states[j], true[m, j], lengths[m], widths[m]))
        episode.time = episode.states[-1]["t"] - t_start
        if hit is not None:
            tr = tracks[hit.obstacle]
            episode.min_distance, episode.collided_with = 0.0, tr.obstacle_id
            rear = _rear_ended(states[hit.step], tr, now + float(offsets[hit.step]))
            episode.outcome = "rear_ended" if rear else "collision"
            episode.reason = (f"{'rear-ended by' if rear else 'hit'} obstacle {tr.obstacle_id} at "
                              f"t = {episode.time:.2f} s" + (" (at start)" if step == step0 else ""))
            # The driven trajectory itself is an escape when it outlived the horizon.
            episode.unavoidable_at_start = bool(episode.time <= UNAVOIDABLE_HORIZON + 1e-9 and unavoidable_at_start(
                route, episode.states[0], tracks, t_start, dt, min(UNAVOIDABLE_HORIZON, (end_step - step0) * dt)))
            if episode.unavoidable_at_start:
                episode.reason += f"; unavoidable at start (every escape collides within {UNAVOIDABLE_HORIZON:g} s)"
            break
        off = np.asarray(boundary.collides(ego_pose[:, 0], ego_pose[:, 1], ego_pose[:, 2], EGO_VEHICLE.length,
                                           EGO_VEHICLE.width), bool)
        if not armed:
            clear = np.flatnonzero(~off)
            off = off & (np.arange(n) > clear[0]) if len(clear) else np.zeros(n, bool)
            armed = len(clear) > 0
        if off.any() or not net.find_lanelet_by_position([ego_pose[-1, :2]])[0]:
            j = int(np.argmax(off)) if off.any() else n - 1
            del episode.states[len(episode.states) - n + j + 1:]
            episode.time = episode.states[-1]["t"] - t_start
            episode.outcome = "offroad"
            episode.reason = ("touched the road boundary" if off.any() else "left the mapped lanelets") + \
                f" at t = {episode.time:.2f} s"
            break
        reached = next((j for j, st in enumerate(states) if problem.goal.is_reached(_ks_state(st, step + j + 1))),
                       None)
        if reached is not None:
            del episode.states[len(episode.states) - n + reached + 1:]
            episode.time = episode.goal_time = episode.states[-1]["t"] - t_start
            episode.outcome = "goal"
            break
        ego = states[-1]
        a_start = _replan_acceleration(ego, plan.trajectory, float(offsets[-1]), tracking)
        step += n
    if episode.outcome == "timeout":
        episode.reason = f"goal not reached when its time window closed (t = {episode.time:.1f} s)"
    lat = np.array(episode.latencies_ms)
    if len(lat):
        episode.latency_median_ms, episode.latency_max_ms = float(np.median(lat)), float(lat.max())
    if predict_ms:
        episode.prediction_ms = float(np.median(predict_ms))
