"""The fallback when no level finds a plan: jerk-limited braking to a standstill, steering back to a lane centre.

Longitudinally (``braking_segments``) the acceleration ramps from the start's ``dds`` to the braking cap
``-decel`` with jerk ``jerk``, holds it, and ramps back to 0 with the same jerk exactly when the speed reaches
0 (an "S-curve" stop: speed and acceleration continuous, no reversing, exact stop position); then it stays
at rest. Where the speed is too low to brake to the cap and release in time, the peak deceleration is lower
(a triangular profile). Only a start that already brakes harder than it can release within ``jerk`` before
stopping (``jerk·v0 < dds²/2``) releases faster, at jerk dds²/(2·v0): otherwise it would reverse.
From rest at a = 0 and 10 m/s the stop takes v0/decel + decel/jerk s over v0²/(2·decel) + v0·decel/(2·jerk) m
(jerk 6, decel 5: 2.83 s, 14.2 m; the old stepped fallback: 2.0 s, 10.0 m, but a jump of 5 m/s² in 0.2 s).

Laterally (``lane_return``) the offset follows a quintic in time from the start's (l, l̇, l̈) to the nearest
lane centre with l̇ = l̈ = 0, over ``steer_time`` s or, where the stop comes earlier, ``STEER_SHARE_OF_STOP``
of the time to the stop: the ego stops straight and never moves sideways at rest. Where that quintic would
exceed ``lat_acc`` (|l̈|) or ``kappa_max`` (path curvature |d²l/ds²|) — a short stop, a fast lateral start —
it corrects only the largest share (in tenths) of the way back that keeps both, and ends off the centre.

The planner (``fallback_candidates`` + ``first_collision``) keeps the candidate whose first predicted
collision is latest (oriented boxes against every mode of the prediction; ``choose_candidate``), preferring in
ties, in this order (but the hardest stop first where every candidate collides: it hits slower): "gentle", the
same stop at ``gentle_jerk`` (below the OPM's 2 m/s³; where no level planned, often only because the
prediction moved the conflict-zone reservation, a stop at walking pace needs no 6 m/s³); "brake"
above; "hard", the old stepped fallback (``-decel`` from t = 0 on, so 0.42·v0 m shorter than "brake";
released at the stop at the grid's step jerk), so that the ramp costs no distance where the prediction sees it
collide earlier ("braking only as hard as needed"); where "brake" would end at rest inside the conflict zone
(in the crossing traffic's way), "continue": the speed kept (acceleration ramped to 0) until the ego's rear is
past the zone, then "brake". A start between two lanes (mid lane change) also gets "brake_other", "hard_other"
and "keep_other" (the speed kept): the same motions ending at the centre of the other lane it straddles, so
that an aborted change need not brake into the car it was changing away from. Where no conflict zone lies
ahead, "keep": the speed kept in the nearest lane, for where every stop is predicted to be hit (a recorded,
non-reacting vehicle closing in from behind or the side: USA_US101-22_1, the ego crossing lanes in dense
traffic, stopped at 8 m/s² on the motorway and was rear-ended); ties go to the stops. Last, "full": the
stepped stop at ``full_decel`` (a full brake), driven only where every gentler candidate collides sooner.
A candidate that takes a bend of the route faster than the lateral bound allows (``first_overdriven``:
v²|κ| above ``bend_acc`` = max(``a_lat_max``, ``emergency_decel``)) counts as colliding from that step on
(``with_overdriven``), unless every candidate does: a plan the car cannot drive is no way out (DEU_Ffb-2_2).

All arrays are on the planner grid ``t [S]`` (s); s, l in m, speeds m/s, accelerations m/s², jerks m/s³.
Pure numpy: nothing here compiles.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ffjax.world import FrenetState

from ._streams import FIRM_JERK

__all__ = ["FallbackLimits", "braking_segments", "choose_candidate", "fallback_candidates", "first_collision",
           "first_overdriven", "integrate_jerk", "lane_return", "nearest_lane_centre", "with_overdriven"]

_V_EPS = 1e-6           # m/s: below this the ego is at rest
#: the lane return ends by this share of the time to the stop, so that the ego stops straight (l̇ = 0 while it
#: still rolls: no sideways motion at rest, and a bounded path curvature l̇/ṡ as ṡ -> 0)
STEER_SHARE_OF_STOP = 0.8
#: m off the nearest lane centre from which a start counts as mid lane change (the other lane's candidates)
MID_CHANGE = 0.5


@dataclass(frozen=True)
class FallbackLimits:
    """Bounds of the fallback (see the module docstring): ``jerk`` m/s³, braking cap ``decel`` m/s² (> 0),
    ``steer_time`` s to return to the lane centre, ``lat_acc`` m/s² bound on |l̈|, ``kappa_max`` 1/m bound on
    |d²l/ds²| of the return, ``escape_acc`` m/s² the acceleration that leaves a conflict zone ("escape"),
    ``full_decel`` m/s² (>= ``decel``) the last resort's braking ("full"), ``gentle_jerk`` m/s³ (<= ``jerk``) the
    jerk of the preferred stop ("gentle"), ``bend_acc`` m/s² the lateral acceleration v²|κ| beyond which a
    candidate takes a bend faster than the car can (``first_overdriven``; inf: no bound)."""

    jerk: float
    decel: float
    steer_time: float
    lat_acc: float
    kappa_max: float
    escape_acc: float
    full_decel: float
    gentle_jerk: float = FIRM_JERK
    bend_acc: float = np.inf

    def __post_init__(self):
        if not self.bend_acc > 0:
            raise ValueError(f"FallbackLimits.bend_acc must be positive, got {self.bend_acc!r}")
        if not self.full_decel >= self.decel:
            raise ValueError(f"FallbackLimits.full_decel must be >= decel ({self.decel}), got {self.full_decel!r}")
        if not self.gentle_jerk <= self.jerk:
            raise ValueError(f"FallbackLimits.gentle_jerk must be <= jerk ({self.jerk}), got {self.gentle_jerk!r}")
        for name in ("jerk", "decel", "steer_time", "lat_acc", "kappa_max", "escape_acc", "full_decel",
                     "gentle_jerk"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"FallbackLimits.{name} must be positive and finite, got {value!r}")

    @classmethod
    def of(cls, config) -> FallbackLimits:
        """The limits a ``PlannerConfig`` sets: ``fallback_jerk``, the cap max(``emergency_decel``,
        ``sampling.a_max``), ``fallback_steer_time``, ``fallback_lat_acc``, ``sampling.kappa_max``,
        ``fallback_escape_acc``, max(``fallback_full_decel``, the cap), min(``fallback_gentle_jerk``,
        ``fallback_jerk``) and max(``a_lat_max``, ``emergency_decel``): the emergency bound, laterally as along
        the path."""
        fields = {"fallback_jerk": config.fallback_jerk, "fallback_gentle_jerk": config.fallback_gentle_jerk,
                  "fallback_steer_time": config.fallback_steer_time,
                  "fallback_lat_acc": config.fallback_lat_acc, "emergency_decel": config.emergency_decel,
                  "fallback_escape_acc": config.fallback_escape_acc, "fallback_full_decel": config.fallback_full_decel}
        for name, value in fields.items():
            if not (np.isfinite(float(value)) and float(value) > 0):
                raise ValueError(f"PlannerConfig.{name} must be positive and finite, got {value!r}")
        decel = float(max(config.emergency_decel, config.sampling.a_max))
        return cls(float(config.fallback_jerk), decel, float(config.fallback_steer_time),
                   float(config.fallback_lat_acc), float(config.sampling.kappa_max),
                   float(config.fallback_escape_acc), max(float(config.fallback_full_decel), decel),
                   min(float(config.fallback_gentle_jerk), float(config.fallback_jerk)),
                   float(max(config.a_lat_max, config.emergency_decel)))


def braking_segments(v0: float, a0: float, jerk: float, decel: float) -> list[tuple[float, float]]:
    """Constant-jerk segments ``[(jerk m/s³, duration s)]`` that stop from speed ``v0`` and acceleration ``a0``
    with a(stop) = 0, |jerk| <= ``jerk`` (but for the fast release, see the module docstring) and a >= -decel
    (or >= a0 where a0 is below it). Empty at rest."""
    if v0 <= _V_EPS:
        return []
    release = [(jerk, decel / jerk)]
    if a0 < -decel:                                   # beyond the cap: ease to it, hold, release
        if jerk * v0 >= 0.5 * a0 * a0:
            return [(jerk, (-decel - a0) / jerk), (0.0, (v0 - a0 * a0 / (2.0 * jerk)) / decel)] + release
    else:
        peak = np.sqrt(jerk * v0 + 0.5 * a0 * a0)    # the peak deceleration of a stop with no hold phase
        if peak >= decel:                             # ramp to the cap, hold, release
            hold = (v0 + (a0 * a0 - 2.0 * decel * decel) / (2.0 * jerk)) / decel
            return [(-jerk, (a0 + decel) / jerk), (0.0, max(hold, 0.0))] + release
        if a0 >= -peak:                               # triangular: ramp to the peak, release at once
            return [(-jerk, (a0 + peak) / jerk), (jerk, peak / jerk)]
    return [(a0 * a0 / (2.0 * v0), 2.0 * v0 / -a0)]   # braking too hard already: release faster


def integrate_jerk(t: np.ndarray, s0: float, v0: float, a0: float,
                   segments: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, v, a) ``[S]`` at times ``t`` of the constant-jerk ``segments`` from (s0, v0, a0); after the last
    segment the motion goes on at its final speed and zero acceleration (at rest after a stop)."""
    t = np.asarray(t, np.float64)
    starts, states = [0.0], [(s0, v0, a0)]
    for j, dur in segments:
        s, v, a = states[-1]
        states.append((s + v * dur + a * dur ** 2 / 2 + j * dur ** 3 / 6, v + a * dur + j * dur ** 2 / 2, a + j * dur))
        starts.append(starts[-1] + dur)
    s_end, v_end, _ = states[-1]
    jerks = np.array([j for j, _ in segments] + [0.0])
    begin = np.array(starts)
    start_state = np.array(states[:-1] + [(s_end, v_end, 0.0)])
    k = np.clip(np.searchsorted(begin, t, side="right") - 1, 0, len(segments))
    tau = t - begin[k]
    s, v, a, j = start_state[k, 0], start_state[k, 1], start_state[k, 2], jerks[k]
    return (s + v * tau + a * tau ** 2 / 2 + j * tau ** 3 / 6, v + a * tau + j * tau ** 2 / 2, a + j * tau)


def nearest_lane_centre(l0: float, lanes: dict) -> float:
    """The lane centre offset (``Scene.lanes``: name -> l or None) nearest to ``l0``, m."""
    return min((v for v in lanes.values() if v is not None), key=lambda c: abs(c - l0))


def _other_lane_centre(l0: float, nearest: float, lanes: dict) -> float | None:
    """The lane centre on the other side of ``l0`` from ``nearest``, where ``l0`` is more than ``MID_CHANGE`` m
    off ``nearest`` (the ego straddles two lanes), else None."""
    if abs(l0 - nearest) <= MID_CHANGE:
        return None
    side = np.sign(l0 - nearest)
    beyond = [v for v in lanes.values() if v is not None and np.sign(v - nearest) == side]
    return min(beyond, key=lambda c: abs(c - l0)) if beyond else None


def _quintic(p0: float, p1: float, p2: float, target: np.ndarray, length: float) -> np.ndarray:
    """Coefficients ``[R,6]`` of quintics on [0, length] from (p0, p1, p2) to (target [R], 0, 0)."""
    L = length
    h = target - p0 - p1 * L - p2 * L * L / 2          # what the start's Taylor polynomial leaves to cover
    c3 = (10 * h + 4 * p1 * L + 3.5 * p2 * L * L) / L ** 3
    c4 = (-15 * h - 7 * p1 * L - 6 * p2 * L * L) / L ** 4
    c5 = (6 * h + 3 * p1 * L + 2.5 * p2 * L * L) / L ** 5
    one = np.ones_like(target)
    return np.stack([p0 * one, p1 * one, p2 / 2 * one, c3, c4, c5], -1)


def _poly(c: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, first and second derivative ``[R,N]`` of quintics ``c [R,6]`` at ``u [N]``."""
    pw = u[None, :] ** np.arange(6)[:, None]                                     # [6,N]
    d1 = np.arange(1, 6)[:, None] * u[None, :] ** np.arange(5)[:, None]
    d2 = (np.arange(2, 6) * np.arange(1, 5))[:, None] * u[None, :] ** np.arange(4)[:, None]
    return c @ pw, c[:, 1:] @ d1, c[:, 2:] @ d2


def lane_return(t: np.ndarray, start: FrenetState, target: float, duration: float, limits: FallbackLimits,
                check: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(l, l̇, l̈) ``[S]`` at times ``t`` of the steer-back to ``target``: a quintic in time over ``duration`` s
    from the start's (l, l̇, l̈) to (target, 0, 0), then constant.

    ``check`` = (t, v, a) ``[N]`` on a fine grid over the return (time, speed and acceleration along the
    route): where the bounds (``lat_acc`` on |l̈|, ``kappa_max`` on |d²l/ds²| = |l̈ − l'·s̈|/ṡ²) fail there,
    the return covers only the largest share (in tenths) of the way that keeps them (or, where none does,
    the share that exceeds them least)."""
    l0, dl0, ddl0 = float(start.l), float(start.dl), float(start.ddl)
    n = len(t)
    if duration <= 1e-3:                            # at rest (or no time to steer): the offset stays
        return np.full(n, l0), np.zeros(n), np.zeros(n)
    shares = np.linspace(1.0, 0.0, 11)
    coeffs = _quintic(l0, dl0, ddl0, l0 + shares * (target - l0), duration)      # [11,6]
    ct, cv, ca = check
    _, dl, ddl = _poly(coeffs, np.minimum(ct, duration))
    moving = cv > _V_EPS
    speed = np.where(moving, cv, 1.0)
    curv = np.where(moving, (ddl - dl / speed * ca) / speed ** 2, 0.0)
    excess = np.maximum(np.abs(ddl).max(1) / limits.lat_acc, np.abs(curv).max(1) / limits.kappa_max)
    ok = excess <= 1.0 + 1e-9
    best = coeffs[int(np.argmax(ok))] if ok.any() else coeffs[int(np.argmin(excess))]
    inside = t < duration
    val, dl, ddl = (x[0] for x in _poly(best[None], np.minimum(t, duration)))
    end = float(best @ (duration ** np.arange(6)))
    return np.where(inside, val, end), np.where(inside, dl, 0.0), np.where(inside, ddl, 0.0)


@dataclass(frozen=True)
class FallbackCandidate:
    """One fallback motion on the grid: ``name`` (see ``fallback_candidates``) and its Frenet states ``[S]``."""

    name: str
    frenet: FrenetState


def _candidate(name: str, t: np.ndarray, start: FrenetState, segments, target: float,
               limits: FallbackLimits, *, steer_time: float | None = None) -> FallbackCandidate:
    """``segments`` along the route, the lane return to ``target`` over ``steer_time`` (default: the steer time
    or, where the stop comes earlier, ``STEER_SHARE_OF_STOP`` of the time to it)."""
    s0, v0, a0 = float(start.s), max(float(start.ds), 0.0), float(start.dds)
    s, v, a = integrate_jerk(t, s0, v0, a0, segments)
    v = np.maximum(v, 0.0)                          # rounding at the stop
    t_end = sum(d for _, d in segments)
    if steer_time is not None:
        t_steer = steer_time if v0 > _V_EPS else 0.0
    else:
        t_steer = min(limits.steer_time, STEER_SHARE_OF_STOP * t_end) if v0 > _V_EPS else 0.0
    fine = np.linspace(0.0, t_steer, 151)
    _, f_v, f_a = integrate_jerk(fine, s0, v0, a0, segments)
    l, dl, ddl = lane_return(t, start, target, t_steer, limits, (fine, f_v, f_a))
    return FallbackCandidate(name, FrenetState(s=s, ds=v, dds=a, l=l, dl=dl, ddl=ddl))


def fallback_candidates(t: np.ndarray, start: FrenetState, lanes: dict, limits: FallbackLimits,
                        zone: tuple[float, float] | None, ego_half: float,
                        zone_speed: float = np.inf) -> list[FallbackCandidate]:
    """The candidates in order of preference: "gentle" and "brake" (jerk-limited), where the ego moves "hard" (the old
    stepped fallback: ``-decel`` from t = 0 on, released at the stop at the grid's step jerk ``decel / dt``)
    and, where "brake" would stop with the ego's footprint (``ego_half`` m either side of its centre) inside
    the conflict ``zone`` (s_start, s_end, m along the route), "continue" (through the zone at the speed it has)
    and "escape" (pulling away to ``zone_speed``, m/s, the curve speed of the zone). A start more
    than ``MID_CHANGE`` m off its nearest lane centre (mid lane change) adds "brake_other", "hard_other" and
    "keep_other": the same stops, and the speed kept, ending at the other lane centre it is between. Without a
    ``zone``, a moving start also gets "keep": the speed kept (acceleration ramped to 0), back to the nearest lane
    centre. Last, where the ego moves, "full": the stepped stop at ``full_decel``."""
    v0, a0 = max(float(start.ds), 0.0), float(start.dds)
    target = nearest_lane_centre(float(start.l), lanes)
    brake = braking_segments(v0, a0, limits.jerk, limits.decel)
    gentle = braking_segments(v0, a0, limits.gentle_jerk, limits.decel)
    out = [_candidate("gentle", t, start, gentle, target, limits)] if gentle and limits.gentle_jerk < limits.jerk \
        else []
    out.append(_candidate("brake", t, start, brake, target, limits))
    last_resort = []
    if brake:                                     # moving: harder stops, and the other lane mid change
        out += _moving_alternatives(t, start, brake, target, lanes, limits)
        if limits.full_decel > limits.decel:
            full, full_segments = _stepped_stop(t, start, limits.full_decel, limits)
            last_resort = [_candidate("full", t, full, full_segments, target, limits)]
    if zone is None:
        # No conflict zone ahead: keeping the speed in the lane is a motion too, for where every stop is hit from
        # behind or the side (a recorded, non-reacting vehicle closing in; ties keep the stops above).
        keep = [_candidate("keep", t, start, _speed_held(a0, limits.jerk), target, limits,
                           steer_time=limits.steer_time)] if brake else []
        return out + keep + last_resort
    z0, z1 = zone
    t_stop = sum(d for _, d in brake)           # the jerk-limited stop, also where it ends past the horizon
    s_stop = float(integrate_jerk(np.array([t_stop]), float(start.s), v0, a0, brake)[0][0])
    if not (s_stop + ego_half > z0 and s_stop - ego_half < z1):
        return out + last_resort
    ramp = _speed_held(a0, limits.jerk)
    t_ramp = sum(d for _, d in ramp)
    s_r, v_c, _ = (float(x[0]) for x in integrate_jerk(np.array([t_ramp]), float(start.s), v0, a0, ramp))
    if v_c > 0.5:                                     # fast enough to keep its speed out of the zone
        cruise = max(0.0, (z1 + ego_half - s_r) / v_c)
        segments = ramp + [(0.0, cruise)] + braking_segments(v_c, 0.0, limits.jerk, limits.decel)
        out.append(_candidate("continue", t, start, segments, target, limits))
    escape = _escape_segments(start, z1 + ego_half, limits, zone_speed)
    if escape is not None:
        out.append(_candidate("escape", t, start, escape, target, limits))
    # Ties go to the earlier candidate: a stop at rest inside the zone (in the crossing traffic's way, after the
    # horizon if not before) comes after every motion that leaves it or stops before it.
    return sorted(out + last_resort, key=lambda c: _rests_in_zone(c.frenet, zone, ego_half))


def _speed_held(a0: float, jerk: float) -> list[tuple[float, float]]:
    """The segment that ramps the start's acceleration ``a0`` (m/s²) to 0 at ``jerk`` (m/s³): the speed it then
    has is kept (empty where ``a0`` is 0)."""
    return [(-np.sign(a0) * jerk, abs(a0) / jerk)] if a0 else []


def _stepped_stop(t: np.ndarray, start: FrenetState, decel: float, limits: FallbackLimits):
    """The start stepped to ``-decel`` at t = 0 and its stop at that deceleration, released at the grid's step
    jerk (the old fallback's motion)."""
    v0 = max(float(start.ds), 0.0)
    step_jerk = max(limits.jerk, decel / float(t[1] - t[0]))
    return dataclasses.replace(start, dds=-decel), braking_segments(v0, -decel, step_jerk, decel)


def _moving_alternatives(t: np.ndarray, start: FrenetState, brake, target: float, lanes: dict,
                         limits: FallbackLimits) -> list[FallbackCandidate]:
    """"hard" and, mid lane change, "brake_other", "hard_other" and "keep_other" (see
    ``fallback_candidates``)."""
    a0 = float(start.dds)
    hard, hard_segments = _stepped_stop(t, start, limits.decel, limits)
    out = [_candidate("hard", t, hard, hard_segments, target, limits)]
    other = _other_lane_centre(float(start.l), target, lanes)
    if other is not None:
        # Mid lane change: braking back into the lane it leaves can run into the car it was changing away from;
        # the lane it enters may be clear (ties keep the candidates above: they are listed first).
        out += [_candidate("brake_other", t, start, brake, other, limits),
                _candidate("hard_other", t, hard, hard_segments, other, limits),
                _candidate("keep_other", t, start, _speed_held(a0, limits.jerk), other, limits,
                           steer_time=limits.steer_time)]
    return out


def _rests_in_zone(frenet: FrenetState, zone: tuple[float, float], ego_half: float) -> bool:
    """Whether the motion ends at rest with the ego's footprint (``ego_half`` m either side) inside ``zone``."""
    s_end, v_end = float(np.asarray(frenet.s)[-1]), float(np.asarray(frenet.ds)[-1])
    return v_end <= _V_EPS and s_end + ego_half > zone[0] and s_end - ego_half < zone[1]


def _escape_segments(start: FrenetState, s_clear: float, limits: FallbackLimits,
                     v_cap: float) -> list[tuple[float, float]] | None:
    """Constant-jerk segments that pull away at up to ``limits.escape_acc`` (jerk ``limits.jerk``) to the speed
    ``v_cap`` (m/s, the zone's curve speed; at most the speed that holding ``escape_acc`` reaches at
    ``s_clear``), keep it until the ego's centre passes ``s_clear`` (m, the zone's end
    plus half the ego length) and then stop (``braking_segments``): the quickest way out of the conflict zone
    within the fallback's limits. None where the start is already at ``v_cap`` or faster ("continue" does that)."""
    s0, v0, a0 = float(start.s), max(float(start.ds), 0.0), float(start.dds)
    jerk = limits.jerk
    # No faster than holding escape_acc all the way out would get it (then it has just left the zone).
    v_cap = min(v_cap, float(np.sqrt(v0 * v0 + 2.0 * limits.escape_acc * max(s_clear - s0, 0.0))))
    gain = v_cap - v0 - 0.5 * max(a0, 0.0) ** 2 / jerk     # what is left once a positive a0 is released
    if gain <= 1e-6:
        return None
    # Peak acceleration: the cap, or lower where the speed gain is too small to hold it (triangular profile).
    peak = min(limits.escape_acc, float(np.sqrt(jerk * (v_cap - v0) + 0.5 * a0 * a0)))
    peak = max(peak, a0)
    hold = max(0.0, (v_cap - v0 - (2 * peak * peak - a0 * a0) / (2 * jerk)) / peak)
    pull = [(jerk, (peak - a0) / jerk), (0.0, hold), (-jerk, peak / jerk)]
    t_pull = sum(d for _, d in pull)
    s_p, v_p, _ = (float(x[0]) for x in integrate_jerk(np.array([t_pull]), s0, v0, a0, pull))
    cruise = max(0.0, (s_clear - s_p) / max(v_p, 1e-3))
    return pull + [(0.0, cruise)] + braking_segments(v_p, 0.0, jerk, limits.decel)


def _box_axes(yaw):
    return np.stack([np.cos(yaw), np.sin(yaw)], -1), np.stack([-np.sin(yaw), np.cos(yaw)], -1)


def first_collision(xy: np.ndarray, yaw: np.ndarray, half: tuple[float, float], obs_xy: np.ndarray,
                    obs_yaw: np.ndarray, obs_length: np.ndarray, obs_width: np.ndarray) -> int:
    """The first grid step at which the ego's box (centre ``xy [S,2]``, ``yaw [S]``, half length and width
    ``half``, m) overlaps any mode of any obstacle (``obs_xy [M,K,S,2]``, ``obs_yaw [M,K,S]``, ``obs_length,
    obs_width [M]``); S if none (separating-axis test on the four box axes)."""
    steps = len(yaw)
    if obs_xy.shape[0] == 0:
        return steps
    e_axes = _box_axes(yaw)                                                  # 2 x [S,2]
    o_axes = _box_axes(obs_yaw)                                              # 2 x [M,K,S,2]
    o_half = (0.5 * obs_length[:, None, None], 0.5 * obs_width[:, None, None])
    delta = obs_xy - xy                                                      # [M,K,S,2]
    separated = np.zeros(delta.shape[:3], bool)
    for axis in (*e_axes, *o_axes):
        axis = np.broadcast_to(axis, delta.shape)
        reach = sum(h * np.abs((e * axis).sum(-1)) for h, e in zip(half, e_axes)) + \
            sum(h * np.abs((o * axis).sum(-1)) for h, o in zip(o_half, o_axes))
        separated |= np.abs((delta * axis).sum(-1)) > reach
    hit = ~separated
    steps_hit = np.where(hit.any(axis=(0, 1)))[0]
    return int(steps_hit[0]) if len(steps_hit) else steps


def first_overdriven(v: np.ndarray, kappa: np.ndarray, lat_acc: float) -> int:
    """The first grid step at which a motion (speed ``v [S]`` m/s along a path of curvature ``kappa [S]`` 1/m)
    asks more lateral acceleration v²|κ| than ``lat_acc`` (m/s²); S if it never does. A fallback through a
    bend at such a speed is a plan the car cannot drive: it leaves its path there (DEU_Ffb-2_2: the "gentle"
    stop entered a κ = 0.14 /m left turn at 8 m/s, 6.7 m/s², and the KS car drifted 2 m off it into a
    crossing car)."""
    over = np.abs(np.asarray(v) ** 2 * np.asarray(kappa)) > lat_acc
    return int(np.argmax(over)) if over.any() else len(over)


def with_overdriven(first: list[int], overdriven: list[int], steps: int) -> list[int]:
    """Each candidate's first collision step ``first``, brought forward to its ``first_overdriven`` step where
    some candidate (``overdriven`` = ``steps``) keeps within the bound: a motion the car can drive outranks one
    it cannot. Unchanged where every candidate overdrives (a start already beyond the bound in a bend)."""
    if steps not in overdriven:
        return list(first)
    return [min(f, o) for f, o in zip(first, overdriven)]


def choose_candidate(names: list[str], first: list[int], steps: int, first_bare: list[int] | None = None) -> int:
    """Index of the candidate (``names`` in ``fallback_candidates``' order, ``first`` collision steps, ``steps``
    = none) to drive: the latest first collision; where several tie, the latest first collision of the bare
    footprints (``first_bare``, without the safety margins: once the margins are spent, which motion really
    touches the obstacle first); remaining ties go to the earlier candidate, except that where every candidate
    collides, the hardest tied stop goes first, "full" then "hard" (it hits slower)."""
    bare = first_bare if first_bare is not None else first
    key = list(zip(first, bare))
    latest = max(key)
    tied = [i for i, k in enumerate(key) if k == latest]
    if latest[1] < steps:
        for hardest in ("full", "hard"):
            if hardest in names and names.index(hardest) in tied:
                return names.index(hardest)
    return tied[0]
