"""Closed-loop episodes: plan every cycle, follow the plan, judge independently.

The planner sets the pace (``Planner.timing``: every 0.2 s, on a 61-step prediction at 0.2 s for
both planners by default).

Each cycle the planner gets the current world view and a prediction made from
the obstacles' *past* states only (``ffjax.world.histories``). The ego follows
the planned trajectory perfectly until the next cycle (its state is the plan
interpolated every 0.1 s up to the next cycle). Collisions are judged by the
drivability-checker adapter against the obstacles' true boxes at 0.1 s, and
off-road against the road boundary; the episode ends on success (goal region
reached; where the set-up names an obstacle to pass, ``PaperSetup.requires_passing``
— the highway's front obstacle —, also that one passed), collision,
off-road (the footprint touches the road boundary, or its centre is on no
lanelet, e.g. past an open end of the map) or time-out. Every cycle is logged.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ffjax.collision import RoadBoundaryChecker, boxes_collide_dc
from ffjax.interface import Planner, WorldView
from ffjax.vehicle import EGO_VEHICLE
from ffjax.world import (
    CartesianState,
    FrenetState,
    distance_to_intersection,
    histories,
    map_features,
    project,
    to_cartesian,
)

from ._opm import comfort_maxima, opm_class
from ._scenarios import HISTORY, HISTORY_DT, Episode

__all__ = ["EpisodeResult", "run_episode"]

JUDGE_DT = 0.1                    # s: collisions and road departures are judged on this grid within a cycle


@dataclass
class EpisodeResult:
    """Outcome, per-cycle log and summary metrics of one episode."""

    outcome: str                  # success | collision | offroad | timeout
    time: float
    log: list = field(default_factory=list)
    metrics: dict = field(default_factory=dict)
    snapshots: list = field(default_factory=list)   # (time, plan trajectory xy [S',2], prediction xy [M,K,S,2])

    @property
    def success(self) -> bool:
        return self.outcome == "success"


def _state_at(traj, t: float) -> dict:
    """Plan trajectory fields interpolated at time t (s from the cycle start)."""
    out = {k: float(np.interp(t, traj.t, getattr(traj, k))) for k in ("x", "y", "v", "a", "kappa")}
    out["yaw"] = float(np.interp(t, traj.t, np.unwrap(traj.yaw)))
    return out


def _obstacle_poses(episode: Episode, times) -> np.ndarray:
    """True obstacle poses ``[M,len(times),3]``."""
    return np.stack([np.stack([np.interp(times, tr.t, tr.x), np.interp(times, tr.t, tr.y),
                               np.interp(times, tr.t, tr.yaw)], -1) for tr in episode.tracks]) \
        if episode.tracks else np.zeros((0, len(times), 3))


def _view(episode: Episode, now: float, ego: dict, s: float) -> WorldView:
    """The planner's view with the ego at arclength ``s`` of its route."""
    net = episode.setup.loaded.scenario.lanelet_network
    state = CartesianState(ego["x"], ego["y"], ego["yaw"], ego["v"], ego["a"], ego["kappa"])
    return WorldView(time=now, ego=state, lanes=episode.lanes, ego_length=EGO_VEHICLE.length,
                     ego_width=EGO_VEHICLE.width,
                     distance_to_intersection=distance_to_intersection(net, episode.lanes.path, float(s)),
                     conflict_s=episode.conflict_s, goal=episode.setup.goal, v_desired=episode.v_desired,
                     scenario=episode.setup.loaded)


def _in_goal(episode: Episode, x: float, y: float) -> bool:
    """Whether (x, y) lies in a position of the goal's states (a goal state may carry no position)."""
    shapes = (getattr(st, "position", None) for st in episode.setup.goal.state_list)
    return any(shape.contains_point(np.array([x, y])) for shape in shapes if shape is not None)


def _start_heading(path, x: float, y: float) -> tuple[float, float]:
    """Heading (rad) and curvature (1/m) of the lane line through the ego's start point.

    The ego starts as a car that has been following its lane: along the route's reference path (the set-up's
    start yaw is the paper's rounded value, 1.1° off the real intersection lane and 0.6° off the real highway
    lane: a lateral speed of up to 0.2 m/s at t = 0 that every planner would have to correct) and steered as
    the lane bends (a straight start on a curved lane is a step of v²·κ in lateral acceleration at t = 0):
    the Cartesian state of a Frenet state at the start's offset with no lateral motion."""
    s, l = project(path, x, y)
    lane = to_cartesian(path, FrenetState(s=s, ds=1.0, dds=0.0, l=l, dl=0.0, ddl=0.0))
    return float(lane.yaw), float(lane.kappa)


def run_episode(episode: Episode, planner: Planner, predictor, *, warmup: bool = True,
                snapshot_every: float | None = None) -> EpisodeResult:
    """Run one closed-loop episode (see the module docstring).

    The planner is ``reset`` first, ``warmup`` once on the first cycle (unless ``warmup`` is False), and
    called every ``planner.timing.cycle_dt`` with a prediction of ``timing.prediction_steps`` steps.
    ``snapshot_every`` (s) keeps the plan and the prediction of every such cycle for figures.

    Raises:
        TypeError: ``planner`` does not implement ``ffjax.interface.Planner``.
    """
    if not isinstance(planner, Planner):
        raise TypeError(f"planner: {type(planner).__name__} does not implement ffjax.interface.Planner "
                        "(timing, plan, warmup, reset)")
    timing = planner.timing
    cycle_dt = timing.cycle_dt
    substeps = max(round(cycle_dt / JUDGE_DT), 1)
    planner.reset()
    x0, y0, _ = episode.setup.ego_start
    yaw0, kappa0 = _start_heading(episode.lanes.path, x0, y0)
    ego = dict(x=x0, y=y0, yaw=yaw0, v=episode.ego_speed, a=0.0, kappa=kappa0)
    net = episode.setup.loaded.scenario.lanelet_network
    features = map_features(net)
    boundary = RoadBoundaryChecker(net)
    lengths = np.array([tr.length for tr in episode.tracks])
    widths = np.array([tr.width for tr in episode.tracks])
    result = EpisodeResult("timeout", 0.0)
    n_cycles = int(round(episode.time_limit / cycle_dt))
    first_change_time, passed = None, False
    for k in range(n_cycles):
        now = round(k * cycle_dt, 6)
        s_ego, l_ego = project(episode.lanes.path, ego["x"], ego["y"])
        view = _view(episode, now, ego, float(s_ego))
        history = histories(episode.tracks, now, duration=HISTORY, dt=HISTORY_DT)
        t0 = time.perf_counter()
        prediction = predictor.predict(history, features, dt=timing.prediction_dt, num_steps=timing.prediction_steps)
        t_pred = time.perf_counter() - t0
        if warmup and k == 0:
            planner.warmup(view, prediction)
        t0 = time.perf_counter()
        plan = planner.plan(view, prediction)
        latency = time.perf_counter() - t0
        row = dict(time=now, **{f"ego_{k2}": v for k2, v in ego.items()}, ego_s=float(s_ego), ego_l=float(l_ego),
                   decision=plan.decision.value, level=plan.diagnostics.get("level", 0),
                   fallback=bool(plan.diagnostics.get("fallback", plan.is_fallback)),
                   emergency=bool(plan.diagnostics.get("emergency", False)),
                   latency_ms=1e3 * latency, prediction_ms=1e3 * t_pred)
        obs_now = _obstacle_poses(episode, [now])[:, 0]
        for name, pose in zip(episode.names, obs_now):
            row.update({f"{name}_x": float(pose[0]), f"{name}_y": float(pose[1])})
        result.log.append(row)
        if snapshot_every and k % max(int(round(snapshot_every / cycle_dt)), 1) == 0:
            result.snapshots.append((now, np.stack([plan.trajectory.x, plan.trajectory.y], 1), prediction.xy.copy(),
                                     plan.decision.value))
        if first_change_time is None and abs(l_ego) > 0.5 * episode.lanes.width:
            first_change_time = now
        # advance: perfect tracking of the plan
        sub = [cycle_dt * (j + 1) / substeps for j in range(substeps)]
        states = [_state_at(plan.trajectory, dt) for dt in sub]
        ego_pose = np.array([[st["x"], st["y"], st["yaw"]] for st in states])
        hit = boxes_collide_dc(ego_pose, _obstacle_poses(episode, [now + dt for dt in sub]), lengths, widths,
                               ego_length=EGO_VEHICLE.length, ego_width=EGO_VEHICLE.width) if len(lengths) else None
        ego = states[-1]
        result.time = now + cycle_dt
        if hit is not None:
            result.outcome = "collision"
            result.metrics["collided_with"] = episode.names[hit.obstacle]
            break
        if any(bool(boundary.collides(p[0], p[1], p[2], EGO_VEHICLE.length, EGO_VEHICLE.width)) for p in ego_pose) or \
                not net.find_lanelet_by_position([ego_pose[-1, :2]])[0]:      # beyond the map's open ends
            result.outcome = "offroad"
            break
        passed = passed or _passed(episode, result.time, ego)
        if _in_goal(episode, ego["x"], ego["y"]) and (episode.setup.requires_passing is None or passed):
            result.outcome = "success"
            break
    result.metrics.update(_metrics(episode, result, first_change_time, passed))
    return result


def _passed(episode: Episode, now: float, ego: dict) -> bool:
    """Whether the ego's rear is ahead of the set-up's ``requires_passing`` obstacle's front (True when the
    set-up names none, or the episode does not hold it)."""
    name = episode.setup.requires_passing
    if name is None or name not in episode.names:
        return True
    tr = episode.tracks[episode.names.index(name)]
    s_o, _ = project(episode.lanes.path, np.interp(now, tr.t, tr.x), np.interp(now, tr.t, tr.y))
    s_e, _ = project(episode.lanes.path, ego["x"], ego["y"])
    return bool(s_e - EGO_VEHICLE.length / 2 > s_o + tr.length / 2)


def _metrics(episode: Episode, result: EpisodeResult, first_change_time, passed) -> dict:
    log = result.log
    t = np.array([r["time"] for r in log])
    maxima = comfort_maxima(t, [r["ego_v"] for r in log], [r["ego_a"] for r in log], [r["ego_kappa"] for r in log])
    latency = np.array([r["latency_ms"] for r in log])
    a = np.array([r["ego_a"] for r in log])
    lat = np.array([r["ego_v"] ** 2 * r["ego_kappa"] for r in log])
    jerk_sq = (np.gradient(a, t) ** 2 + np.gradient(lat, t) ** 2) if len(t) > 1 else np.zeros(1)
    jerk_integral = float(np.sum(0.5 * (jerk_sq[1:] + jerk_sq[:-1]) * np.diff(t))) if len(t) > 1 else 0.0
    metrics = dict(opm_class=opm_class(maxima), **{f"max_{k}": v for k, v in zip(
        ("acc", "dec", "lat_acc", "lon_jerk", "lat_jerk"), maxima.as_tuple())},
        jerk_integral=jerk_integral, cycles=len(log), latency_mean_ms=float(latency.mean()),
        latency_p95_ms=float(np.percentile(latency, 95)),
        latency_max_ms=float(latency.max()),
        fallback_cycles=int(sum(r["fallback"] for r in log)), max_level=int(max(r["level"] for r in log)),
        emergency_cycles=int(sum(r["emergency"] for r in log)),
        hard_braking=bool(any(r["fallback"] or r["emergency"] for r in log)),
        decision_switches=int(sum(a["decision"] != b["decision"] for a, b in zip(log, log[1:]))),
        overtook=bool(passed) if episode.setup.requires_passing is not None else None)
    # Did the ego let the set-up's waiting reference (the highway's left_behind car) go by before its first
    # lane change?
    metrics["waited_for_obstacle2"] = None
    waiting = episode.setup.waiting_reference
    if waiting is not None and waiting in episode.names and first_change_time is not None:
        tr = episode.tracks[episode.names.index(waiting)]
        row = next(r for r in log if r["time"] == first_change_time)
        s_o, _ = project(episode.lanes.path, np.interp(first_change_time, tr.t, tr.x),
                         np.interp(first_change_time, tr.t, tr.y))
        metrics["waited_for_obstacle2"] = bool(s_o > row["ego_s"])
    metrics["lane_change_time"] = first_change_time if first_change_time is not None else math.nan
    return metrics
