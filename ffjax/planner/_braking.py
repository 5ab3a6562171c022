"""Braking that is only as hard as needed: jerk-bounded stopping profiles and the previous plan's
continuation, the planner's last resorts before (and instead of) a step to full braking.

``braking_profile`` is a stop along the route whose deceleration ramps up from the start acceleration
with a bounded jerk to a cap, and ramps back to zero as the speed runs out (no step at the start, none
at standstill). Laterally it steers back toward a lane centre, with the offset written as a function of
the distance travelled (so it never moves sideways at standstill) and a heading change bounded by
``MAX_SLOPE``. ``continuation`` is the previous cycle's plan, shifted to the current time and continued
at its end speed. Both are plain numpy: a handful of candidates per cycle.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffjax.interface import PlannedTrajectory
from ffjax.world import FrenetState, to_cartesian

__all__ = ["BRAKING_LEVELS", "BrakingLevel", "Resorts", "as_trajectory", "braking_levels", "braking_profile",
           "choose_resort", "continuation", "frenet_tail", "require_finite", "with_tail"]

MAX_SLOPE = 0.15               # bound on |dl/ds| of the steer-back (≈ 8.5°), below the kernels' tan 15°
TRAJECTORY_KEYS = ("x", "y", "yaw", "v", "a", "kappa", "s", "ds", "dds", "l", "dl", "ddl")
IN_LANE = 0.5                  # m: the steer-back ends this close to the lane centre (the car well inside its lane)
MAX_STEER_CURVATURE = 0.02     # 1/m: bound on the steer-back's peak |d²l/ds²| ≈ 5.77·Δl/D² (gentle at any speed)
_FINE = 0.01                   # s, integration step of the jerk-limited profile


@dataclass(frozen=True)
class BrakingLevel:
    """One stopping profile: deceleration cap ``decel`` (m/s²) reached with jerk ``jerk`` (m/s³)."""

    decel: float
    jerk: float


#: From gentle (normal-driver bounds) to the vehicle's limit with a near step; the planner takes the
#: gentlest one that is collision-free.
BRAKING_LEVELS = (BrakingLevel(2.0, 0.8), BrakingLevel(3.0, 1.5), BrakingLevel(4.0, 1.8),
                  BrakingLevel(5.0, 1.8), BrakingLevel(5.0, 4.0), BrakingLevel(5.0, 25.0))


def braking_levels(decel_max: float) -> tuple[BrakingLevel, ...]:
    """``BRAKING_LEVELS`` with every cap limited to ``decel_max`` (the vehicle's, ``emergency_decel``), m/s²."""
    return tuple(BrakingLevel(min(b.decel, decel_max), b.jerk) for b in BRAKING_LEVELS)


def _longitudinal(v0: float, a0: float, decel: float, jerk: float, t: np.ndarray):
    """s − s0, ṡ, s̈ at times ``t`` of a jerk-limited stop: s̈ moves from ``a0`` toward −``decel`` at rate
    ``jerk`` and back to 0 at rate ``jerk`` once the speed left equals what that ramp-out consumes (from a
    start already braking too hard for that, at the rate a²/(2v) that stops exactly)."""
    n = int(np.ceil(t[-1] / _FINE)) + 2
    s = np.zeros(n)
    v = np.zeros(n)
    a = np.zeros(n)
    v[0], a[0] = max(v0, 0.0), min(a0, 0.0) if v0 > 0 else 0.0
    step = jerk * _FINE
    for i in range(n - 1):
        vi, ai = v[i], a[i]
        if vi <= 0.0:
            a_next = 0.0
        elif vi <= 0.5 * ai * ai / jerk - 2.0 * ai * _FINE:     # ramp out: reach v = 0 with a = 0
            a_next = min(ai + max(jerk, 0.5 * ai * ai / vi) * _FINE, 0.0)    # started too late: just enough jerk
        else:
            a_next = max(ai - step, -decel) if ai > -decel else min(ai + step, -decel)
        v_next = vi + 0.5 * (ai + a_next) * _FINE
        if v_next <= 0.0:                               # at rest (a residual below one jerk step)
            v_next, a_next = 0.0, 0.0
        s[i + 1] = s[i] + 0.5 * (vi + v_next) * _FINE
        v[i + 1], a[i + 1] = v_next, a_next
    grid = _FINE * np.arange(n)
    return np.interp(t, grid, s), np.interp(t, grid, v), np.interp(t, grid, a)


def _steer_back(l0: float, slope0: float, target: float, travel: np.ndarray, total: float):
    """l, dl/dσ, d²l/dσ² over the travelled distance σ: a quintic in σ from (l0, slope0, 0) to
    (end, 0, 0) over the whole stopping distance D, where end is within ``IN_LANE`` of ``target`` or as
    close to that as ``MAX_SLOPE`` (peak slope ≈ 1.875·Δl/D) and ``MAX_STEER_CURVATURE`` allow."""
    if total < 1e-3:
        z = np.zeros_like(travel)
        return l0 + z, z, z
    goal = float(np.clip(l0, target - IN_LANE, target + IN_LANE))     # inside the lane is enough
    reach = min(MAX_SLOPE * total / 1.875, MAX_STEER_CURVATURE * total ** 2 / 5.77)
    end = l0 + np.clip(goal - l0, -reach, reach)
    u = np.clip(travel / total, 0.0, 1.0)
    # quintic with l(0) = l0, l'(0) = slope0, l''(0) = 0, l(D) = end, l'(D) = l''(D) = 0 (in u = σ/D)
    m = slope0 * total
    c3 = 10 * (end - l0) - 6 * m
    c4 = -15 * (end - l0) + 8 * m
    c5 = 6 * (end - l0) - 3 * m
    lu = l0 + m * u + c3 * u ** 3 + c4 * u ** 4 + c5 * u ** 5
    dlu = m + 3 * c3 * u ** 2 + 4 * c4 * u ** 3 + 5 * c5 * u ** 4
    ddlu = 6 * c3 * u + 12 * c4 * u ** 2 + 20 * c5 * u ** 3
    return lu, dlu / total, ddlu / total ** 2


def braking_profile(start: FrenetState, level: BrakingLevel, lane_l: float, t: np.ndarray) -> FrenetState:
    """The jerk-limited stop of ``level`` from the Frenet ``start`` (scalars) at times ``t`` [S], steering
    back toward the lane centre offset ``lane_l``; arrays [S]."""
    v0, a0 = max(float(start.ds), 0.0), float(start.dds)
    travel, ds, dds = _longitudinal(v0, a0, level.decel, level.jerk, t)
    total = float(travel[-1])
    slope0 = float(start.dl) / v0 if v0 > 0.5 else 0.0
    l, dl_ds, ddl_ds = _steer_back(float(start.l), float(np.clip(slope0, -MAX_SLOPE, MAX_SLOPE)), lane_l, travel,
                                   total)
    dl = dl_ds * ds
    ddl = ddl_ds * ds ** 2 + dl_ds * dds
    return FrenetState(s=float(start.s) + travel, ds=ds, dds=dds, l=l, dl=dl, ddl=ddl)


def frenet_tail(state: FrenetState, steps: int, dt: float, decel: float) -> FrenetState:
    """``steps`` more points after the last of ``state``: braking at ``decel`` holding l (the safe-end
    test's tail)."""
    s1, v1, l1 = float(state.s[-1]), max(float(state.ds[-1]), 0.0), float(state.l[-1])
    tau = dt * np.arange(1, steps + 1)
    t_stop = v1 / decel
    moving = tau < t_stop
    s = s1 + np.where(moving, v1 * tau - 0.5 * decel * tau ** 2, 0.5 * v1 * t_stop)
    zero = np.zeros(steps)
    return FrenetState(s=s, ds=np.where(moving, v1 - decel * tau, 0.0), dds=np.where(moving, -decel, 0.0),
                       l=np.full(steps, l1), dl=zero, ddl=zero)


def continuation(traj: PlannedTrajectory, shift: int, steps: int, dt: float, path) -> PlannedTrajectory | None:
    """A previous plan's trajectory from index ``shift`` on (times re-based to 0), ``steps`` points: past its
    end it goes on at its end speed holding l (the sampler's semantics past T). None if ``shift`` is past it."""
    n = len(traj.t)
    if not 0 < shift < n:
        return None
    keep = {k: np.asarray(getattr(traj, k), np.float64)[shift: shift + steps] for k in TRAJECTORY_KEYS}
    more = steps - len(keep["s"])
    if more > 0:
        v1 = max(float(keep["ds"][-1]), 0.0)
        tau = dt * np.arange(1, more + 1)
        zero = np.zeros(more)
        fr = FrenetState(s=keep["s"][-1] + v1 * tau, ds=np.full(more, v1), dds=zero, l=np.full(more, keep["l"][-1]),
                         dl=zero, ddl=zero)
        ext = {**_cartesian(path, fr), "s": fr.s, "ds": fr.ds, "dds": fr.dds, "l": fr.l, "dl": fr.dl, "ddl": fr.ddl}
        keep = {k: np.concatenate([keep[k], ext[k]]) for k in TRAJECTORY_KEYS}
    return PlannedTrajectory(t=dt * np.arange(steps), **keep)


def as_trajectory(path, state: FrenetState, dt: float) -> PlannedTrajectory:
    """A Frenet profile (arrays) as a ``PlannedTrajectory`` on the grid k·dt."""
    return PlannedTrajectory(t=dt * np.arange(len(state.s)), **_cartesian(path, state), s=state.s, ds=state.ds,
                             dds=state.dds, l=state.l, dl=state.dl, ddl=state.ddl)


def _cartesian(path, state: FrenetState) -> dict:
    c = to_cartesian(path, state)
    return dict(x=c.x, y=c.y, yaw=c.yaw, v=c.v, a=c.a, kappa=c.kappa)


def with_tail(traj: PlannedTrajectory, steps: int, dt: float, decel: float, path) -> tuple[np.ndarray, ...]:
    """Footprint centres ``x, y, yaw`` of ``traj`` followed by ``steps`` braking points (``frenet_tail``), and
    the arclength where that tail comes to rest."""
    fr = FrenetState(s=np.asarray(traj.s), ds=np.asarray(traj.ds), dds=np.asarray(traj.dds), l=np.asarray(traj.l),
                     dl=np.asarray(traj.dl), ddl=np.asarray(traj.ddl))
    tail = frenet_tail(fr, steps, dt, decel)
    c = _cartesian(path, tail)
    return (np.concatenate([traj.x, c["x"]]), np.concatenate([traj.y, c["y"]]),
            np.concatenate([np.unwrap(traj.yaw), c["yaw"]]), float(tail.s[-1]))


@dataclass(frozen=True)
class Resorts:
    """The last resorts of one cycle (see ``choose_resort``): per candidate its label
    ("continue" or a ``BrakingLevel``) and trajectory, first collision step and safety; the indices of the
    comfortable choice (None) and of the fallback."""

    labels: list
    first: np.ndarray
    safe: np.ndarray
    comfortable: int | None
    fallback: int


def require_finite(traj: PlannedTrajectory) -> None:
    """A planner never returns a non-finite trajectory: refuse (naming its start) instead."""
    fields = ("x", "y", "yaw", "v", "a", "kappa", "s", "ds")
    bad = [k for k in fields if not np.isfinite(getattr(traj, k)).all()]
    if bad:
        raise ValueError(f"fallback trajectory is not finite in {bad} (Frenet start s={float(traj.s[0])}, "
                         f"ds={float(traj.ds[0])}, l={float(traj.l[0])}): the WorldView bypassed validation")


def choose_resort(labels: list, first: np.ndarray, rest_s: np.ndarray, zone, ego_half: float, clear_steps: int,
                  a_max: float, feasible: np.ndarray | None = None) -> Resorts:
    """Pick among the last resorts (``labels[k]`` = ("continue", trajectory) first if there is one, then one
    (``BrakingLevel``, trajectory) per stop, gentlest first): a candidate is safe when it is ``feasible[k]``
    (within the bounds a certified candidate keeps, e.g. lateral acceleration; None: all are), its first
    collision step ``first[k]`` is ``clear_steps`` (none) and it rests (``rest_s[k]``, m) outside ``zone``
    (s range or None) — the certification of a normal plan; ``comfortable`` is the first safe continuation
    or stop within a_max and a jerk below 0.9 m/s³, the fallback the first safe stop, else the first
    feasible collision-free one, else the first collision-free one, else the one colliding latest (ties:
    the strongest). A stop that is collision-free only because it drives a curve faster than the bounds
    allow (it outruns a crossing car) is no safe stop: the ego cannot drive it."""
    zone = zone or (np.inf, np.inf)
    feasible = np.ones(len(labels), bool) if feasible is None else np.asarray(feasible, bool)
    zone_ok = (rest_s + ego_half <= zone[0]) | (rest_s - ego_half >= zone[1])
    clear = first >= clear_steps
    safe = feasible & clear & zone_ok
    comfortable = next((k for k, (label, _) in enumerate(labels) if safe[k] and (
        label == "continue" or (label.decel <= a_max and label.jerk < 0.9))), None)
    brakes = [k for k, (label, _) in enumerate(labels) if label != "continue"]
    order = [k for k in brakes if safe[k]] or [k for k in brakes if feasible[k] and clear[k]] or \
        [k for k in brakes if clear[k]] or sorted(brakes, key=lambda k: (-first[k], -k))
    return Resorts(labels, first, safe, comfortable, order[0])
