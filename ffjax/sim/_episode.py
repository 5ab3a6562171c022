"""Closed-loop episodes: plan every 0.2 s, follow the plan, judge independently.

Each cycle the planner gets the current world view and a prediction made from
the obstacles' *past* states only (``ffjax.world.histories``). The ego follows
the planned trajectory perfectly until the next cycle (its state is the plan
interpolated at +0.1 s and +0.2 s). Collisions are judged by the
drivability-checker adapter against the obstacles' true boxes at 0.1 s, and
off-road against the road boundary; the episode ends on success (goal region
reached; on the highway also the front obstacle overtaken), collision,
off-road (the footprint touches the road boundary, or its centre is on no
lanelet, e.g. past an open end of the map) or time-out. Every cycle is logged.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ffjax.collision import RoadBoundaryChecker, boxes_collide_dc
from ffjax.planner import WorldView
from ffjax.world import CartesianState, distance_to_intersection, histories, map_features, project

from ._opm import comfort_maxima, opm_class
from ._scenarios import Episode

__all__ = ["EpisodeResult", "run_episode", "CYCLE_DT", "EGO_LENGTH", "EGO_WIDTH"]

CYCLE_DT = 0.2
SUBSTEPS = 2                      # collision judged every 0.1 s
EGO_LENGTH, EGO_WIDTH = 4.508, 1.610
PREDICTION_STEPS = 61             # 12 s at 0.2 s: two chained 5 s segments plus the braking tail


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
    return WorldView(time=now, ego=state, lanes=episode.lanes, ego_length=EGO_LENGTH, ego_width=EGO_WIDTH,
                     distance_to_intersection=distance_to_intersection(net, episode.lanes.path, float(s)),
                     conflict_s=episode.conflict_s, goal=episode.setup.goal, v_desired=episode.v_desired,
                     scenario=episode.setup.loaded)


def _in_goal(episode: Episode, x: float, y: float) -> bool:
    return any(st.position.contains_point(np.array([x, y])) for st in episode.setup.goal.state_list
               if getattr(st, "position", None) is not None)


def run_episode(episode: Episode, planner, predictor, *, warmup: bool = True,
                snapshot_every: float | None = None) -> EpisodeResult:
    """Run one closed-loop episode (see the module docstring).

    ``snapshot_every`` (s) keeps the plan and the prediction of every such cycle for figures.
    """
    x0, y0, yaw0 = episode.setup.ego_start
    ego = dict(x=x0, y=y0, yaw=yaw0, v=episode.ego_speed, a=0.0, kappa=0.0)
    net = episode.setup.loaded.scenario.lanelet_network
    features = map_features(net)
    boundary = RoadBoundaryChecker(net)
    lengths = np.array([tr.length for tr in episode.tracks])
    widths = np.array([tr.width for tr in episode.tracks])
    result = EpisodeResult("timeout", 0.0)
    n_cycles = int(round(episode.time_limit / CYCLE_DT))
    first_change_time, front_passed = None, False
    for k in range(n_cycles):
        now = round(k * CYCLE_DT, 6)
        s_ego, l_ego = project(episode.lanes.path, ego["x"], ego["y"])
        view = _view(episode, now, ego, float(s_ego))
        history = histories(episode.tracks, now, duration=2.0, dt=0.1)
        t0 = time.perf_counter()
        prediction = predictor.predict(history, features, dt=CYCLE_DT, num_steps=PREDICTION_STEPS)
        t_pred = time.perf_counter() - t0
        if warmup and k == 0 and hasattr(planner, "warmup"):
            planner.warmup(view, prediction)
        t0 = time.perf_counter()
        plan = planner.plan(view, prediction)
        latency = time.perf_counter() - t0
        row = dict(time=now, **{f"ego_{k2}": v for k2, v in ego.items()}, ego_s=float(s_ego), ego_l=float(l_ego),
                   decision=plan.decision.value, level=plan.diagnostics.get("level", 0),
                   fallback=bool(plan.diagnostics.get("fallback", plan.is_fallback)),
                   latency_ms=1e3 * latency, prediction_ms=1e3 * t_pred)
        obs_now = _obstacle_poses(episode, [now])[:, 0]
        for name, pose in zip(episode.names, obs_now):
            row.update({f"{name}_x": float(pose[0]), f"{name}_y": float(pose[1])})
        result.log.append(row)
        if snapshot_every and k % max(int(round(snapshot_every / CYCLE_DT)), 1) == 0:
            result.snapshots.append((now, np.stack([plan.trajectory.x, plan.trajectory.y], 1), prediction.xy.copy(),
                                     plan.decision.value))
        if first_change_time is None and abs(l_ego) > 0.5 * episode.lanes.width:
            first_change_time = now
        # advance: perfect tracking of the plan
        sub = [CYCLE_DT * (j + 1) / SUBSTEPS for j in range(SUBSTEPS)]
        states = [_state_at(plan.trajectory, dt) for dt in sub]
        ego_pose = np.array([[st["x"], st["y"], st["yaw"]] for st in states])
        hit = boxes_collide_dc(ego_pose, _obstacle_poses(episode, [now + dt for dt in sub]), lengths, widths,
                               ego_length=EGO_LENGTH, ego_width=EGO_WIDTH) if len(lengths) else None
        ego = states[-1]
        result.time = now + CYCLE_DT
        if hit is not None:
            result.outcome = "collision"
            result.metrics["collided_with"] = episode.names[hit.obstacle]
            break
        if any(bool(boundary.collides(p[0], p[1], p[2], EGO_LENGTH, EGO_WIDTH)) for p in ego_pose) or \
                not net.find_lanelet_by_position([ego_pose[-1, :2]])[0]:      # beyond the map's open ends
            result.outcome = "offroad"
            break
        front_passed = front_passed or _front_passed(episode, result.time, ego)
        if _in_goal(episode, ego["x"], ego["y"]) and (episode.setup.name != "overtake" or front_passed):
            result.outcome = "success"
            break
    result.metrics.update(_metrics(episode, result, first_change_time, front_passed))
    return result


def _front_passed(episode: Episode, now: float, ego: dict) -> bool:
    if "front" not in episode.names:
        return True
    tr = episode.tracks[episode.names.index("front")]
    s_o, _ = project(episode.lanes.path, np.interp(now, tr.t, tr.x), np.interp(now, tr.t, tr.y))
    s_e, _ = project(episode.lanes.path, ego["x"], ego["y"])
    return bool(s_e - EGO_LENGTH / 2 > s_o + tr.length / 2)


def _metrics(episode: Episode, result: EpisodeResult, first_change_time, front_passed) -> dict:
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
        jerk_integral=jerk_integral, cycles=len(log), latency_mean_ms=float(latency.mean()), latency_p95_ms=float(np.percentile(latency, 95)),
        fallback_cycles=int(sum(r["fallback"] for r in log)), max_level=int(max(r["level"] for r in log)),
        overtook=bool(front_passed) if episode.setup.name == "overtake" else None)
    metrics["waited_for_obstacle2"] = None
    if episode.setup.name == "overtake" and "left_behind" in episode.names and first_change_time is not None:
        tr = episode.tracks[episode.names.index("left_behind")]
        row = next(r for r in log if r["time"] == first_change_time)
        s_o, _ = project(episode.lanes.path, np.interp(first_change_time, tr.t, tr.x),
                         np.interp(first_change_time, tr.t, tr.y))
        metrics["waited_for_obstacle2"] = bool(s_o > row["ego_s"])
    metrics["lane_change_time"] = first_change_time if first_change_time is not None else math.nan
    return metrics
