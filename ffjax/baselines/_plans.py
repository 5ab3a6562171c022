"""Plan pieces the planners of this package share: Frenet fields of a Cartesian trajectory, the decision
label of a trajectory, and the braking fallback trajectory."""
from __future__ import annotations

import numpy as np

from ffjax.interface import Decision, PlannedTrajectory, WorldView
from ffjax.world import project

__all__ = ["braking_trajectory", "frenet_fields", "label_decision"]


def frenet_fields(view: WorldView, x, y, dt: float) -> dict:
    """The Frenet fields (s, ds, dds, l, dl, ddl ``[S']``) of the points x, y on a ``dt`` grid relative to
    ``view.lanes.path`` (NaN without a path)."""
    nan = np.full(len(x), np.nan)
    path = getattr(view.lanes, "path", None)
    if path is None:
        return dict(s=nan, ds=nan, dds=nan, l=nan, dl=nan, ddl=nan)
    s, l = (np.asarray(a, dtype=np.float64) for a in project(path, x, y))
    grad = (lambda a: np.gradient(a, dt)) if len(x) > 1 else (lambda a: np.zeros_like(a))
    ds, dl = grad(s), grad(l)
    return dict(s=s, ds=ds, dds=grad(ds), l=l, dl=dl, ddl=grad(dl))


def label_decision(view: WorldView, traj: PlannedTrajectory, *, horizon: float, lane_change_offset: float | None,
                   stop_speed: float, speed_drop: float) -> Decision:
    """The decision of ``traj`` over its first ``horizon`` s: a lateral offset change (m, relative to
    ``view.lanes.path``) above ``lane_change_offset`` (None: half the lane width) -> LEFT/RIGHT_CHANGE; a
    speed below ``stop_speed`` (m/s) from a start above it -> STOP; a speed loss above ``speed_drop`` (m/s)
    -> YIELD; else FOLLOW."""
    n = max(int(np.searchsorted(traj.t, horizon, side="right")), 1)
    width = getattr(view.lanes, "width", None)
    threshold = lane_change_offset if lane_change_offset is not None else 0.5 * (width if width else 3.5)
    dl = traj.l[n - 1] - traj.l[0]
    if np.isfinite(dl) and abs(dl) > threshold:
        return Decision.LEFT_CHANGE if dl > 0 else Decision.RIGHT_CHANGE
    if traj.v[:n].min() < stop_speed and traj.v[0] >= stop_speed:
        return Decision.STOP
    if traj.v[n - 1] < traj.v[0] - speed_drop:
        return Decision.YIELD
    return Decision.FOLLOW


def braking_trajectory(view: WorldView, decel: float, horizon: float, dt: float) -> PlannedTrajectory:
    """Braking at ``decel`` (m/s²) from ``view.ego`` along its current curvature until standstill, ``horizon``
    s on a ``dt`` grid (the fallback of the planners of this package)."""
    ego = view.ego
    t = np.arange(int(round(horizon / dt)) + 1) * dt
    v0 = max(float(ego.v), 0.0)
    v = np.maximum(v0 - decel * t, 0.0)
    dist = np.where(t < v0 / decel, v0 * t - 0.5 * decel * t ** 2, 0.5 * v0 ** 2 / decel)
    kappa = float(getattr(ego, "kappa", 0.0))
    yaw = ego.yaw + kappa * dist
    if abs(kappa) > 1e-9:
        x = ego.x + (np.sin(yaw) - np.sin(ego.yaw)) / kappa
        y = ego.y - (np.cos(yaw) - np.cos(ego.yaw)) / kappa
    else:
        x, y = ego.x + dist * np.cos(ego.yaw), ego.y + dist * np.sin(ego.yaw)
    a = np.where(v > 0, -decel, 0.0)
    return PlannedTrajectory(t=t, x=x, y=y, yaw=yaw, v=v, a=a, kappa=np.full(len(t), kappa),
                             **frenet_fields(view, x, y, dt))
