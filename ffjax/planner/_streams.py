"""Maneuver streams: one ``Stream`` record per maneuver, and the registry the planner iterates over.

A ``Stream`` says everything the planner needs to know about a maneuver: its name (the config and
the reports use it), the PDDL action it certifies trajectories for and that action's type fact and
cost constant (checked against the domain by ``check_streams``), the ``Decision`` a plan starting
with it reports, its grid builder and where it applies. ``DEFAULT_STREAMS`` holds the paper's six;
adding a maneuver is one record here (or in the caller's registry, ``PlannerConfig.registry``) plus
one action in the PDDL domain — nothing else iterates over a maneuver list of its own.

Grid builders are pure ``jnp`` functions ``(StreamContext, LevelGrid) -> EndGrid`` of
``LevelGrid.size`` candidates, built from ``ffjax.sampling``'s traceable grid builders; the planner
vmaps them over start configurations and concatenates the registry's grids in registry order in
one jit call per level (``stream_grids``). A stream that does not apply where it starts (no lane to
change to, no leader, no intersection) still returns a grid of the same size; its host-side
``applies`` predicate says whether the planner may certify it.

Every stream scores its candidates against the same cruise speed (``v_desired`` in the cost J's
error term), so slowing down costs what it loses; with a stream-specific target (yield to 0 m/s)
yielding would look free and the ego would wait forever once it has stopped.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ffjax.interface import Decision
from ffjax.sampling import (
    EndGrid,
    concat_grids,
    position_grid,
    ramp_grid,
    ramp_profile,
    ramp_stop_acc,
    select_grid,
    velocity_keeping_grid,
)
from ffjax.search import Domain, driving_domain, maneuvers

if TYPE_CHECKING:
    from ._config import LevelGrid

__all__ = ["DEFAULT_STREAMS", "FIRM_JERK", "MARGINS", "STREAMS", "Stream", "StreamContext", "StreamMargins",
           "applicable", "check_streams", "per_horizon_slot", "stream_grids", "stream_of_action"]


@struct.dataclass
class StreamContext:
    """Where the streams start (float32 scalars, or ``[B]`` when stacked).

    Attributes:
        s0, v0, a0: start arclength (m), speed ṡ (m/s) and acceleration s̈ (m/s²).
        lane_l: centre offset l of the lane the start is in, m.
        left_l, right_l: centre offsets of the neighbour lanes, m (``has_left/has_right`` say if they exist).
        left_leader_v, right_leader_v: the speed of the car ahead in each neighbour lane (inf where none),
            m/s: a lane change may slow to it.
        v_desired: cruise speed target, m/s (limited by the curvature ahead).
        leader_s, leader_v: where the ego centre would be at zero gap behind the leader in its lane at the
            start (leader centre minus both half lengths), m, and the leader's speed, m/s (``has_leader``).
        overtaking: a slower obstacle in the route lane is not yet passed and the ego is on another lane.
        stop_s: where the ego centre must stop before a conflict zone, m (``has_stop``).
        entry_s: where it stops at an intersection entry for the stop stream, m (``has_entry``).
        lateral_room: how far off a lane centre the lateral targets may lie, m (the lane's narrowest point
            ahead minus the ego's half width and ``PlannerConfig.lane_margin``; inf by default): the targets
            spread ±min(``LevelGrid.lateral_spread``, lateral_room).
    """

    s0: jax.Array
    v0: jax.Array
    a0: jax.Array
    lane_l: jax.Array
    left_l: jax.Array
    right_l: jax.Array
    has_left: jax.Array
    has_right: jax.Array
    left_leader_v: jax.Array
    right_leader_v: jax.Array
    v_desired: jax.Array
    leader_s: jax.Array
    leader_v: jax.Array
    has_leader: jax.Array
    overtaking: jax.Array
    stop_s: jax.Array
    has_stop: jax.Array
    entry_s: jax.Array
    has_entry: jax.Array
    lateral_room: jax.Array

    @classmethod
    def create(cls, **values) -> "StreamContext":
        """From Python scalars (missing optional values default to 0 / False, ``lateral_room`` and the
        neighbour lanes' leader speeds to inf)."""
        fields: dict[str, Any] = {k: np.float32(values.get(k, 0.0)) for k in cls.__dataclass_fields__}
        for unbounded in ("lateral_room", "left_leader_v", "right_leader_v"):
            fields[unbounded] = np.float32(values.get(unbounded, np.inf))
        for flag in ("has_left", "has_right", "has_leader", "overtaking", "has_stop", "has_entry"):
            fields[flag] = np.bool_(values.get(flag, False))
        return cls(**fields)


@dataclass(frozen=True)
class Stream:
    """One maneuver stream.

    Attributes:
        name: what ``PlannerConfig.streams``, the certified edges and the diagnostics call it.
        action: the PDDL action that moves along its trajectories (another action of the domain that needs the
            same type fact may consume them too, see ``stream_of_action``).
        type_fact: the predicate certified for each of its trajectories (``(<type_fact> q1 q2)``), which
            ``action`` requires.
        decision: what a plan whose first action is ``action`` reports.
        cost: the maneuver constant ``action`` adds to the plan cost (besides the trajectory's J); the
            domain's action must add the same (``check_streams``).
        grid: ``(StreamContext, LevelGrid) -> EndGrid`` of ``LevelGrid.size`` candidates, pure ``jnp``.
        applies: host side, ``StreamContext`` with scalar fields -> whether it may be certified there.
    """

    name: str
    action: str
    type_fact: str
    decision: Decision
    cost: float
    grid: Callable[[StreamContext, "LevelGrid"], EndGrid]
    applies: Callable[[StreamContext], bool]


#: The jerk of the planner's firm speed changes, m/s³: the yield stream's hardest jerk-limited slow-downs and
#: stops, the stop the conflict-zone reservation keeps possible (``PlannerConfig.reservation_stop_jerk``) and the
#: fallback's gentle stop (``PlannerConfig.fallback_gentle_jerk``). Just below the OPM "aggressive" class's 2 m/s³
#: jerk bound (``ffjax.sim.OPM_THRESHOLDS``; a test checks it), so none of them makes a drive "abnormal".
FIRM_JERK = 1.9


@dataclass(frozen=True)
class StreamMargins:
    """The tuning margins of the paper's six grids (m/s unless noted; ``v0`` start speed, ``v_des``
    cruise target).

    Attributes:
        follow_below, follow_above: follow end speeds span [min(v0, v_des) − below, max(v0, v_des) + above].
        change_below, change_above: the same span of the lane changes (wider: a change may slow down
            to slot in behind, or speed up to pass).
        overtake_below, overtake_above: overtake end speeds span [v0 − below, v_des + above] (passing
            faster than the cruise speed for a while).
        yield_gap, follow_time_gap: the following distance behind a leader, yield_gap + follow_time_gap·v
            (m, s; a standstill gap and a time gap): the yield targets' nearest gap (at the leader's speed) and
            the headway the planner's cost keeps (``LevelParams.headway``).
        yield_gap_per_speed: the yield targets lie at that distance plus yield_gap_per_speed·v0·[0 .. 1] (s).
        yield_leader_speed_min: the yield speed grid behind a leader reaches at least this speed.
        yield_slow_fraction: before a conflict zone, yield also slows to at most this fraction of v0.
        yield_brake_fraction: with nothing to yield to ahead, yield brakes to at most this fraction of v0.
        stop_spread: stop targets lie up to this far before the stop point, m.
        stop_nearest: the nearest stop target lies at least this fraction of the way from the start to the stop
            point.
        min_speed_span: a speed grid spans at least this, so linspace never collapses.
        ramp_stop_jerks: the jerks of the yield stream's jerk-limited stops before a conflict zone, one per horizon
            slot (``per_horizon_slot``); each stop's deceleration cap is the least that ends it at its stop point
            (``ramp_stop_acc``, at most ``ramp_stop_acc_max``).
        ramp_profiles: (jerk m/s³, acceleration m/s²) limits of the yield stream's jerk-limited slow-downs
            (``ramp_grid``), one per horizon slot (``per_horizon_slot``; the acceleration is capped at the
            level's a_max, so the hard ones brake that hard only at the emergency level): a gentle, a firm
            and an "aggressive"-class one (jerk < 2).
        follow_ramp: the follow stream's jerk-limited speed changes, (jerk, acceleration): a comfortable
            release of the brake or start from rest, which the quartics can only do with a seam jerk of
            (6Δv − 4a0·T)/T².
    """

    follow_below: float = 1.0
    follow_above: float = 0.5
    change_below: float = 1.5
    change_above: float = 1.0
    overtake_below: float = 1.0
    overtake_above: float = 3.0
    yield_gap: float = 2.0
    follow_time_gap: float = 1.0
    yield_gap_per_speed: float = 0.5
    yield_leader_speed_min: float = 0.5
    yield_slow_fraction: float = 0.8
    yield_brake_fraction: float = 0.5
    stop_spread: float = 8.0
    stop_nearest: float = 0.3
    min_speed_span: float = 0.1
    ramp_stop_jerks: tuple[float, ...] = (0.5, 0.7, 1.2, FIRM_JERK)
    ramp_stop_acc_max: float = 6.0
    ramp_profiles: tuple[tuple[float, float], ...] = ((0.5, 1.2), (0.7, 1.8), (1.2, 3.0), (FIRM_JERK, 4.5))
    follow_ramp: tuple[float, float] = (0.7, 1.3)


MARGINS = StreamMargins()


# -- grid pieces --------------------------------------------------------------------------------
def lateral_targets(ctx: StreamContext, centre, level: "LevelGrid") -> jax.Array:
    """``[n_lateral]`` lateral targets spread ±min(``lateral_spread``, ``ctx.lateral_room``) around a lane
    centre, m."""
    return centre + jnp.linspace(-1.0, 1.0, level.n_lateral) * jnp.minimum(level.lateral_spread, ctx.lateral_room)


def cruise_grid(ctx: StreamContext, level: "LevelGrid", lane_l, v_lo, v_hi, n: int | None = None, *,
                lat_stretch: bool = False) -> EndGrid:
    """Velocity keeping in lane ``lane_l`` to ``n`` (default ``n_speeds``) end speeds in [v_lo, v_hi]
    (``lat_stretch``: the lateral move may take longer than T, see ``EndGrid.lat_stretch``)."""
    v_lo = jnp.maximum(v_lo, 0.0)
    v_hi = jnp.maximum(v_hi, v_lo + MARGINS.min_speed_span)
    return velocity_keeping_grid(jnp.linspace(v_lo, v_hi, n or level.n_speeds), lateral_targets(ctx, lane_l, level),
                                 level.horizons, v_desired=ctx.v_desired, l_desired=lane_l, lat_stretch=lat_stretch)


def per_horizon_slot(values: tuple, slots: int) -> np.ndarray:
    """``values`` (gentle to hard) spread over a level's ``slots`` horizon slots: the last ``slots`` of them where
    there are enough, else each value over a run of consecutive slots (a dense level with many horizons)."""
    if slots <= len(values):
        return np.asarray(values[len(values) - slots:], np.float32)
    return np.asarray([values[i * len(values) // slots] for i in range(slots)], np.float32)


def ramp_slowdown_grid(ctx: StreamContext, level: "LevelGrid", v_lo, v_hi, n: int) -> EndGrid:
    """Jerk-limited slow-downs in the current lane to ``n`` speeds in [v_lo, v_hi], one ``MARGINS.ramp_profiles``
    entry per horizon slot (``per_horizon_slot``), all ending their grid at the level's horizon."""
    profiles = per_horizon_slot(MARGINS.ramp_profiles, len(level.horizons))
    v_lo = jnp.maximum(v_lo, 0.0)
    v_hi = jnp.maximum(v_hi, v_lo + MARGINS.min_speed_span)
    return ramp_grid(jnp.linspace(v_lo, v_hi, n), lateral_targets(ctx, ctx.lane_l, level),
                     np.full(len(level.horizons), level.horizons[-1], np.float32), jerk=profiles[:, 0],
                     acc=profiles[:, 1], v_desired=ctx.v_desired, l_desired=ctx.lane_l)


def ramp_stop_grid(ctx: StreamContext, level: "LevelGrid", s_stop, n: int) -> EndGrid:
    """Jerk-limited stops (``EndGrid.ramp_lon`` to v = 0) in the current lane at the ``n`` stop points of
    ``stop_grid``, one ``MARGINS.ramp_stop_jerks`` entry per horizon slot (``per_horizon_slot``): each one's
    deceleration cap is the least that brings the ego's centre to rest at its point from the start's speed and
    acceleration."""
    m = MARGINS
    jerks = jnp.asarray(per_horizon_slot(m.ramp_stop_jerks, len(level.horizons)))
    points = _stop_points(ctx, s_stop, n)
    acc = ramp_stop_acc(ctx.v0, ctx.a0, jnp.maximum(points - ctx.s0, 0.0)[None, :], jerks[:, None], m.ramp_stop_acc_max)
    # The lateral move ends well before the stop (T = 3/4 of its duration, at least 1 s): near rest the path
    # curvature of a lateral motion still settling grows without bound. A stop is never chained from, so its
    # T need not be the horizon.
    profile = ramp_profile(ctx.v0, ctx.a0, 0.0, jerks[:, None], acc)
    stop_time = profile.t1 + profile.t2 + profile.t3
    T = jnp.clip(0.75 * stop_time, 1.0, level.horizons[-1])
    lateral = lateral_targets(ctx, ctx.lane_l, level)
    grids = [ramp_grid(jnp.zeros(1), lateral, T[:, k], jerk=jerks, acc=acc[:, k], v_desired=ctx.v_desired,
                       l_desired=ctx.lane_l) for k in range(n)]
    return concat_grids(*grids)


def _stop_points(ctx: StreamContext, s_stop, n: int) -> jax.Array:
    """``[n]`` stop points up to ``stop_spread`` m before ``s_stop``, never behind the start (see ``stop_grid``)."""
    room = jnp.maximum(s_stop - ctx.s0, 0.0)
    spread = jnp.minimum(MARGINS.stop_spread, (1.0 - MARGINS.stop_nearest) * room)
    return s_stop - jnp.linspace(0.0, 1.0, n) * spread


def stop_grid(ctx: StreamContext, level: "LevelGrid", s_stop, n: int) -> EndGrid:
    """Stopping (quintic, v = 0) at ``n`` points up to ``stop_spread`` m before ``s_stop``, in the current lane;
    never behind the start: close to ``s_stop`` the points shrink towards the start (down to
    ``stop_nearest`` of the remaining distance), so a slow ego still has stops to choose from."""
    return position_grid(_stop_points(ctx, s_stop, n), 0.0, lateral_targets(ctx, ctx.lane_l, level),
                         level.horizons, v_desired=ctx.v_desired, l_desired=ctx.lane_l)


# -- the paper's six streams ----------------------------------------------------------------------
def follow_grid(ctx: StreamContext, level: "LevelGrid") -> EndGrid:
    """Half the end speeds as quartics, half as jerk-limited speed changes (``MARGINS.follow_ramp``)."""
    m = MARGINS
    v_lo = jnp.maximum(jnp.minimum(ctx.v0, ctx.v_desired) - m.follow_below, 0.0)
    v_hi = jnp.maximum(jnp.maximum(ctx.v0, ctx.v_desired) + m.follow_above, v_lo + m.min_speed_span)
    n_ramp = level.n_speeds // 2
    ramp = ramp_grid(jnp.linspace(v_lo, v_hi, n_ramp), lateral_targets(ctx, ctx.lane_l, level), level.horizons,
                     jerk=m.follow_ramp[0], acc=m.follow_ramp[1], v_desired=ctx.v_desired, l_desired=ctx.lane_l)
    return concat_grids(cruise_grid(ctx, level, ctx.lane_l, v_lo, v_hi, level.n_speeds - n_ramp), ramp)


def yield_grid(ctx: StreamContext, level: "LevelGrid") -> EndGrid:
    """Behind a leader: gaps behind it and speeds up to its own; else before a conflict zone: stops
    before it (half of them jerk-limited, ``ramp_stop_grid``) and slowing (jerk-limited, ``ramp_slowdown_grid``);
    else braking. Half the grid each way."""
    m = MARGINS
    n_pos = level.n_speeds // 2
    n_vel = level.n_speeds - n_pos
    gaps = m.yield_gap + m.follow_time_gap * ctx.leader_v + m.yield_gap_per_speed * ctx.v0 * jnp.linspace(0.0, 1.0,
                                                                                                       n_pos)
    behind = concat_grids(
        position_grid(ctx.leader_s - gaps, ctx.leader_v, lateral_targets(ctx, ctx.lane_l, level), level.horizons,
                      v_desired=ctx.v_desired, l_desired=ctx.lane_l, s_rate=ctx.leader_v),
        cruise_grid(ctx, level, ctx.lane_l, 0.0, jnp.maximum(ctx.leader_v, m.yield_leader_speed_min), n_vel))
    slow = ramp_slowdown_grid(ctx, level, 0.0, m.yield_slow_fraction * ctx.v0, n_vel)
    n_ramp_stops = n_pos // 2
    before = concat_grids(stop_grid(ctx, level, ctx.stop_s, n_pos - n_ramp_stops),
                          ramp_stop_grid(ctx, level, ctx.stop_s, n_ramp_stops), slow)
    brake = concat_grids(cruise_grid(ctx, level, ctx.lane_l, 0.0, m.yield_brake_fraction * ctx.v0, n_pos), slow)
    return select_grid(ctx.has_leader, behind, select_grid(ctx.has_stop & (ctx.stop_s > ctx.s0), before, brake))


def _change_grid(ctx: StreamContext, level: "LevelGrid", target, target_leader_v) -> EndGrid:
    """Lane changes to ``target``: half the end speeds reach the lane at T (quick), half take the longer
    comfortable lateral duration (``SamplingConfig.lat_jerk_target``; the same as the quick ones without it).
    The slowest end speeds are below the start's, the target speed's and the new lane's leader's
    (``target_leader_v``)."""
    m = MARGINS
    v_lo = jnp.minimum(jnp.minimum(ctx.v0, ctx.v_desired), target_leader_v) - m.change_below
    v_hi = jnp.maximum(ctx.v0, ctx.v_desired) + m.change_above
    n_quick = level.n_speeds // 2
    return concat_grids(cruise_grid(ctx, level, target, v_lo, v_hi, n_quick),
                        cruise_grid(ctx, level, target, v_lo, v_hi, level.n_speeds - n_quick, lat_stretch=True))


def left_grid(ctx: StreamContext, level: "LevelGrid") -> EndGrid:
    return _change_grid(ctx, level, ctx.left_l, ctx.left_leader_v)


def right_grid(ctx: StreamContext, level: "LevelGrid") -> EndGrid:
    return _change_grid(ctx, level, ctx.right_l, ctx.right_leader_v)


def overtake_grid(ctx: StreamContext, level: "LevelGrid") -> EndGrid:
    return cruise_grid(ctx, level, ctx.lane_l, ctx.v0 - MARGINS.overtake_below, ctx.v_desired + MARGINS.overtake_above)


def stop_at_entry_grid(ctx: StreamContext, level: "LevelGrid") -> EndGrid:
    return stop_grid(ctx, level, ctx.entry_s, level.n_speeds)


def _always(ctx: StreamContext) -> bool:
    return True


DEFAULT_STREAMS: tuple[Stream, ...] = (
    Stream("follow", "keep_speed", "keep_speed_traj", Decision.FOLLOW, 5.0, follow_grid, _always),
    Stream("yield", "keep_lane_yield", "yield_traj", Decision.YIELD, 10.0, yield_grid, _always),
    Stream("left", "left_change", "left_traj", Decision.LEFT_CHANGE, 1.0, left_grid, lambda c: bool(c.has_left)),
    Stream("right", "right_change", "right_traj", Decision.RIGHT_CHANGE, 1.0, right_grid,
           lambda c: bool(c.has_right)),
    Stream("overtake", "overtake", "overtake_traj", Decision.OVERTAKE, 3.0, overtake_grid,
           lambda c: bool(c.overtaking)),
    Stream("stop", "stop", "stop_traj", Decision.STOP, 20.0, stop_at_entry_grid,
           lambda c: bool(c.has_entry) and float(c.entry_s) > float(c.s0)),
)
#: The default streams' names, in registry (= grid concatenation) order.
STREAMS = tuple(s.name for s in DEFAULT_STREAMS)


def check_streams(streams: tuple[Stream, ...], domain: Domain | None = None) -> None:
    """Raises ValueError naming the stream unless every stream is a ``Stream`` with a unique name whose
    action is a maneuver of ``domain`` (default: the packaged driving domain) with the same type fact
    and cost."""
    domain = domain if domain is not None else driving_domain()
    actions = maneuvers(domain)
    names = [getattr(s, "name", None) for s in streams]
    if not streams or len(set(names)) != len(names):
        raise ValueError(f"PlannerConfig.registry: needs streams with distinct names, got {names}")
    for s in streams:
        if not isinstance(s, Stream):
            raise ValueError(f"PlannerConfig.registry: {s!r} is not a Stream")
        found = actions.get(s.action)
        if found is None:
            raise ValueError(f"stream {s.name!r}: action {s.action!r} is not a maneuver action of domain "
                             f"{domain.name!r} ({domain.source}); it has {sorted(actions)}")
        if (found.type_fact, found.cost) != (s.type_fact, float(s.cost)):
            raise ValueError(f"stream {s.name!r}: the record says ({s.type_fact} ?q1 ?q2) and cost {s.cost}, "
                             f"the domain's {s.action!r} needs ({found.type_fact} ?q1 ?q2) and adds {found.cost}")


def stream_of_action(streams: tuple[Stream, ...], domain: Domain | None = None) -> dict[str, Stream]:
    """Every maneuver action of ``domain`` (default: the packaged driving domain) that consumes a stream's
    trajectories, mapped to that stream: its own ``action``, and any other action needing the same type fact
    (``left_return`` takes the left stream's trajectories back onto the route lane from its right)."""
    domain = domain if domain is not None else driving_domain()
    by_fact = {s.type_fact: s for s in streams}
    return {name: by_fact[m.type_fact] for name, m in maneuvers(domain).items() if m.type_fact in by_fact}


def applicable(ctx: StreamContext, streams: tuple[Stream, ...] = DEFAULT_STREAMS) -> np.ndarray:
    """``[len(streams)]`` bool (host side): which streams apply at ``ctx`` (scalar fields)."""
    return np.array([s.applies(ctx) for s in streams])


def stream_grids(ctx: StreamContext, level: "LevelGrid", streams: tuple[Stream, ...] = DEFAULT_STREAMS) -> EndGrid:
    """The streams' grids concatenated in registry order: ``len(streams)·level.size`` candidates."""
    return concat_grids(*(s.grid(ctx, level) for s in streams))
