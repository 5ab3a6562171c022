"""Boundary validation of the planner's ``WorldView`` (called once per cycle from ``WorldView.__post_init__``).

Cheap scalar checks; every refusal is a ``ffjax.world.WorldViewError`` (a ``ValueError``) naming the
field, e.g. ``WorldView.ego.v = nan: must be finite``. Valid views pass unchanged.

Decisions: a reversing ego (v below ``-EGO_REVERSE_TOL``) is refused (no planner here reverses). An ego
heading more than 90° away from its route is a valid view (the motion-primitive baseline can end up so),
but the FFStreams++ planner refuses it (``check_heading_along_route``, one projection onto the route):
its streams only sample forward motion along the route, and planning from such a state used to give a
fallback that silently started at v = 0.
"""
from __future__ import annotations

import math

import numpy as np

from ffjax.world import WorldViewError, project

__all__ = ["EGO_REVERSE_TOL", "MAX_HEADING_ERROR", "check_heading_along_route", "check_world_view"]

#: Accepted ego speed below zero, m/s: planned trajectories may dip to -reverse_tol (1e-3 m/s) and the
#: simulator starts the next cycle there; within this tolerance the ego counts as standing still.
EGO_REVERSE_TOL = 0.01
#: Largest accepted angle between the ego's heading and its route's direction, rad.
MAX_HEADING_ERROR = 0.5 * math.pi

_EGO_FIELDS = ("x", "y", "yaw", "v", "a", "kappa")


def _finite(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise WorldViewError("WorldView", name, f"must be a number, got {type(value).__name__}") from None
    if not math.isfinite(number):
        raise WorldViewError("WorldView", name, "must be finite", number)
    return number


def _not_nan(name: str, value) -> float:
    number = float(value)
    if math.isnan(number):
        raise WorldViewError("WorldView", name, "must not be NaN (inf means 'none')", number)
    return number


def _positive(name: str, value) -> float:
    number = _finite(name, value)
    if not number > 0:
        raise WorldViewError("WorldView", name, "must be > 0", number)
    return number


def check_heading_along_route(view) -> None:
    """Raise ``WorldViewError`` when the ego's heading is more than ``MAX_HEADING_ERROR`` off its route's
    direction. Not part of ``check_world_view``: such a view is a valid state of the world (the
    motion-primitive baseline may end up there); it is the FFStreams++ planner, which samples forward
    motion along the route only, that refuses it."""
    path = getattr(view.lanes, "path", None)
    if path is None or not hasattr(path, "interpolate"):
        return
    x, y, yaw = float(view.ego.x), float(view.ego.y), float(view.ego.yaw)
    s, _ = project(path, x, y)
    theta = float(path.interpolate(float(s))[2])
    error = abs((yaw - theta + math.pi) % (2 * math.pi) - math.pi)
    if error > MAX_HEADING_ERROR:
        raise WorldViewError("WorldView", "ego.yaw", f"heading is {math.degrees(error):.0f}° off the route's "
                             f"direction ({theta:.3f} rad at s = {float(s):.1f} m); the planner plans forward "
                             f"along the route only (at most {math.degrees(MAX_HEADING_ERROR):.0f}°)", yaw)


def check_world_view(view) -> None:
    """Raise ``WorldViewError`` for a view no planner can use (see the module docstring)."""
    _finite("time", view.time)
    ego = {k: _finite(f"ego.{k}", getattr(view.ego, k)) for k in _EGO_FIELDS}
    if ego["v"] < -EGO_REVERSE_TOL:
        raise WorldViewError("WorldView", "ego.v", f"must be >= -{EGO_REVERSE_TOL} m/s (the planner plans "
                             "forward motion only; a reversing ego is refused)", ego["v"])
    _positive("ego_length", view.ego_length)
    _positive("ego_width", view.ego_width)
    if _finite("v_desired", view.v_desired) < 0:
        raise WorldViewError("WorldView", "v_desired", "must be >= 0 m/s", float(view.v_desired))
    if view.v_limit is not None and _not_nan("v_limit", view.v_limit) < 0:
        raise WorldViewError("WorldView", "v_limit", "must be >= 0 m/s or None", float(view.v_limit))
    _not_nan("distance_to_intersection", view.distance_to_intersection)
    _not_nan("goal_s", view.goal_s)
    _not_nan("goal_deadline", view.goal_deadline)
    if view.goal_l is not None:
        _finite("goal_l", view.goal_l)
    if view.conflict_s is not None:
        if np.shape(view.conflict_s) != (2,):
            raise WorldViewError("WorldView", "conflict_s", f"must be (start, end) or None, got {view.conflict_s!r}")
        start, end = (_finite(f"conflict_s[{i}]", c) for i, c in enumerate(view.conflict_s))
        if start > end:
            raise WorldViewError("WorldView", "conflict_s", f"start {start:.6g} m is after end {end:.6g} m")
    if view.front is not None:
        _finite("front.gap", view.front.gap)
        _finite("front.speed", view.front.speed)
