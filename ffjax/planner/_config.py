"""Planner configuration: every paper parameter, grid sizes per level, margins, search settings."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ffjax.collision import CollisionConfig
from ffjax.interface import PlannerTiming
from ffjax.sampling import SamplingConfig
from ffjax.search import Domain

from ._streams import DEFAULT_STREAMS, FIRM_JERK, STREAMS, Stream, check_streams

__all__ = ["ComfortLimits", "LevelGrid", "PlannerConfig", "DEFAULT_LEVELS", "STREAMS"]


#: m/s: the planner checks the curvature bound only above this speed (``SamplingConfig.kappa_min_speed``).
#: 0: everywhere. Near a standstill the κ of a Frenet trajectory with a lateral correction still settling
#: grows without bound; waiving the bound below 1 m/s let the stop streams plan stops that turn the ego on
#: the spot (κ = 26 1/m at 0.04 m/s, yaw 0.2 rad per step: off the road in a left turn, seed 1011).
KAPPA_MIN_SPEED = 0.0
#: s: a cycle that starts beyond a_max (after a fallback's or the emergency level's braking, or from a recorded
#: initial state) may release the excess linearly over this time (``SamplingConfig.a_release_time``; from the
#: fallback's 5 m/s² cap to 2 m/s² that is 3 m/s³). With 0 no nominal candidate was feasible from such a start:
#: the emergency level's stop streams, or the fallback again, braked on to a standstill.
A_RELEASE_TIME = 1.0
#: m/s: below this start speed a candidate's lateral motion follows the distance it drives, not time
#: (``SamplingConfig.lat_spatial_speed``). With the time quintic no candidate drove off from a standstill with a
#: lateral correction or a heading 0.24 rad off the lane: κ of 4-300 1/m in the first step (USA_Peach-3_3,
#: DEU_AAH-3_320011: FOLLOW from rest, then the fallback, for the whole time window).
LAT_SPATIAL_SPEED = 1.0


@dataclass(frozen=True)
class ComfortLimits:
    """What the planner treats as comfortable: the OPM "normal driver" bounds (``ffjax.sim.OPM_THRESHOLDS``:
    1.47, 2.0, 4.0 m/s² and 0.9, 0.9 m/s³) with a margin, since the judge compares strictly and on the
    driven 0.2 s states. Not in the paper, whose only limit is a_max.

    A certified candidate that exceeds a bound by the ratio r (``LevelResult.discomfort`` = r − 1 > 0)
    still certifies, at the extra cost ``penalty + penalty_per_excess·discomfort``: of two plans that make
    the same progress the comfortable one wins, and discomfort trades against progress (the cost's
    speed-error term; staying behind a slow car at 5 m/s under a 15 m/s target costs ~100). A level whose
    best plan is uncomfortable does not end the cycle while a denser level remains.

    Attributes:
        acc, dec, lat_acc: bounds on the tangential acceleration, the deceleration and |v²κ|, m/s².
        lon_jerk, lat_jerk: bounds on the step-to-step change of a and of v²κ over dt, m/s³.
        lane_change_jerk: the sampler's ``lat_jerk_target``: a lateral move of d m takes at least
            cbrt(60·d / lane_change_jerk) s (a 3.6 m lane change ≈ 6.5 s), m/s³.
        penalty, penalty_per_excess: cost of an uncomfortable candidate, and per unit of ``discomfort``.
        curve_lookahead: how far ahead (m, at least; 4 s at the start speed if more) the cruise target
            slows for curvature: v ≤ sqrt(lat_acc/κ) and v ≤ cbrt(lat_jerk/|dκ/ds|).
    """

    acc: float = 1.35
    dec: float = 1.9
    lat_acc: float = 3.6
    lon_jerk: float = 0.8
    lat_jerk: float = 0.8
    lane_change_jerk: float = 0.7
    penalty: float = 10.0
    penalty_per_excess: float = 30.0
    curve_lookahead: float = 30.0

    def bounds(self) -> tuple[float, float, float, float, float]:
        """(acc, dec, lat_acc, lon_jerk, lat_jerk), the order of ``LevelParams.comfort``."""
        return (self.acc, self.dec, self.lat_acc, self.lon_jerk, self.lat_jerk)


@dataclass(frozen=True)
class LevelGrid:
    """Grid sizes of one planning level; every stream samples ``size`` candidates.

    Attributes:
        n_speeds: end speeds (or stop offsets for the stopping streams) per stream.
        n_lateral: lateral targets per lane (spread symmetrically by ``lateral_spread``).
        horizons: horizons T, s; multiples of dt, the last one equal to the grid horizon.
        lateral_spread: half-width of the lateral targets around a lane centre, m.
        top_k: certified collision-free configurations per stream.
        chain_starts: end configurations of the previous level that the streams are applied
            from again (0 = none), so that two-maneuver plans become possible.
    """

    n_speeds: int = 8
    n_lateral: int = 3
    horizons: tuple[float, ...] = (3.0, 4.0, 5.0)
    lateral_spread: float = 0.3
    top_k: int = 3
    chain_starts: int = 0

    @property
    def size(self) -> int:
        return self.n_speeds * self.n_lateral * len(self.horizons)


DEFAULT_LEVELS = (
    LevelGrid(n_speeds=10, n_lateral=3, horizons=(3.0, 4.0, 5.0), top_k=3),
    LevelGrid(n_speeds=12, n_lateral=3, horizons=(2.0, 3.0, 4.0, 5.0), lateral_spread=0.6, top_k=3,
              chain_starts=3),
    LevelGrid(n_speeds=16, n_lateral=5, horizons=(2.0, 3.0, 4.0, 5.0), lateral_spread=0.9, top_k=3,
              chain_starts=4),
)


@dataclass(frozen=True)
class PlannerConfig:
    """Everything the FFStreams++ cycle needs (override with ``dataclasses.replace``).

    Attributes:
        sampling: the paper's weights and limits and the 0.2 s / 5 s grid; the levels sample with
            ``nominal_sampling``.
        collision: ego footprint, safety margins (per side) and prediction modes counted
            (default: the two most probable, as in the paper).
        levels: one ``LevelGrid`` per planning level.
        a_lat_max: bound on the lateral acceleration v²κ of a candidate, m/s² (not in the
            paper, which allowed turning at any speed its κ limit let through).
        brake_steps, brake_decel: the safe-end test: after the grid ends, the ego brakes at
            ``brake_decel`` m/s² for ``brake_steps`` steps; a configuration is a safe end when that
            continuation is collision-free too (no inevitable collision right after the horizon).
        roi: region of interest ahead for front obstacles, m.
        goal_lane_time: within ``roi`` m or this many seconds (at the ego's speed) of the goal region
            (``WorldView.goal_s``; the paper's set-ups have none) no slower car ahead counts as a front obstacle:
            the route lane is the goal's lane, so the ego stays in it or returns to it (behind that car).
        goal_lane_cost: there, a candidate from a start off the route lane that does not end in it (its
            grid's ``l_end`` more than ``HEADWAY_LANE_HALF`` m off the route lane's centre) costs this much more:
            the way back into the goal's lane is taken where it is free, not only where it is the cheapest
            trajectory (a lane change's J outweighed a follow's maneuver constant), and within ``roi`` of the
            region a candidate that enters it pays no comfort penalty (the goal's lane outranks comfort; farther
            back, DEU_AachenBrand-1_431579's uncomfortable early merges at 33 m/s ended rear-ended). 0 = neither.
        goal_hurry: where cruising within the ``comfort`` limits would reach the goal region only after its time
            window closes (``WorldView.goal_deadline``, with ``_scene.HURRY_SLACK`` to spare), the rest of the
            episode drives at the physical limits only (``Scene.hurry``): a goal's time window outranks comfort.
            False = the comfort limits hold whatever the window.
        passed_margin: the ego has passed an obstacle when its rear is this far ahead of it, m.
        headway_penalty: added to a candidate's cost per unit of headway shortfall (``LevelResult.headway``,
            the mean relative shortfall of the following distance ``MARGINS.yield_gap`` +
            ``MARGINS.follow_time_gap``·v behind the leader; 0 = the paper's, bounded only by the collision
            margin).
        followers_yield, follower_penalty: an obstacle behind the ego in its lane and moving along it
            (``Scene.followers``) must keep its own distance: where ``followers_yield``, its predicted
            collisions with the candidates that keep to that lane (``LevelResult.in_lane``) neither block them
            nor end them unsafely; such a candidate costs ``follower_penalty`` more instead (a driver does not
            brake in front of a tailgater without reason). The fallback counts it the same way. False = every
            obstacle blocks (a constant-velocity follower that the ego must slow in front of then blocks every
            plan, and the fallback's hard stop invites the rear-end: recorded traffic does not react).
        stop_margin: distance kept before a conflict zone / stop line when stopping, m.
        lane_margin: the lateral targets keep the ego's footprint this far inside the route lane's boundaries at
            its narrowest point ahead, m (``Scene.lateral_room``): a heading a few degrees off the lane swings
            the corners ~0.1 m further out. The lanes' widths vary along the route (tapers, merges).
        emergency_decel: when no level finds a plan, one more level lets the yield and stop streams brake up
            to this deceleration (m/s², above the comfort a_max; flagged ``emergency``); the fallback brakes at
            it too. Not in the paper, which brakes at a_max and collides where that is too weak.
        conflict_reservation, reservation_radius, reservation_margin: the conflict-zone reservation at
            intersections (see ``_reservation.py``): a mode within half the zone length + its half length +
            ``reservation_radius`` m of the zone centre reserves the zone, ``reservation_margin`` s earlier and
            later (not in the paper). While the zone is reserved, every candidate keeps the ego able to stop
            its front the collision margin ``margin_lon`` before the zone at ``reservation_stop_decel`` m/s² (a
            gentle stop stays possible when the reservation grows), the deceleration of that stop ramping up at
            ``reservation_stop_jerk`` m/s³ (below the OPM's 2 m/s³: the stop kept possible is never "abnormal"
            itself; inf = a step to the deceleration, the check before the jerk-limited slow-downs, which it
            refused from every start fast enough to need more than the gentle stop). The ego may go first instead
            only if its
            rear leaves the zone ``go_first_margin`` s before the reservation begins (a prediction that
            changes by less than that cannot strand it in the zone). The reservation itself begins
            ``reservation_margin`` s before the other vehicle comes within its radius, so the time between the
            ego's rear leaving and the other vehicle's front arriving is well over 1.5 s at 0.5 s; 1.5 s
            (stop 3) made fast straight starts brake hard for a vehicle they could pass first comfortably.
        search_algorithm, search_heuristic, search_weight, max_expansions: the FF search.
        write_problems: a folder to write each cycle's PDDL problem and plan into (None = off).
        streams: the names of the registry's streams whose candidates may be certified (the paper's six by
            default; the others still sample, so shapes and compiled kernels stay the same — for stream-set
            ablations).
        registry: every ``Stream`` that samples, in grid concatenation order (``DEFAULT_STREAMS``: the
            paper's six). A new maneuver is one more record here and one action in ``domain``.
        domain: the PDDL domain the search plans in (None = the packaged ``driving.pddl``); every
            registered stream's action must be one of its maneuvers, with the record's type fact and cost.
        comfort: the comfort bounds candidates are scored against (``ComfortLimits``); None = the paper's
            planner, which knows only a_max and the hard a_lat_max.
        fallback_jerk: the fallback's deceleration ramps in (from the ego's acceleration) and out (to 0 at the
            stop) at this jerk, m/s³, up to ``emergency_decel`` (see ``_fallback.py``). 6 m/s³ reaches the 5 m/s²
            cap in 0.83 s and lengthens a stop by v0·decel/(2·jerk) m, as 0.42 s more reaction time would
            (4.2 m from 10 m/s); lower values make the last-resort stop much longer (4: 6.3 m more), higher
            ones approach the step again. Any value >= 2 is beyond the OPM's jerk classes anyway.
        fallback_steer_time: the fallback steers back to the nearest lane centre over the distance driven in
            this time (s), or up to the stop where that comes earlier.
        fallback_lat_acc: bound on the fallback's lateral acceleration |l̈| while steering back, m/s² (where a
            short stop cannot keep it, the fallback steers back only part of the way).
        fallback_escape_acc: where braking would stop the ego inside the conflict zone, the fallback may also
            leave the zone accelerating at this rate (m/s², "escape"; a firm but ordinary pull-away).
        fallback_gentle_jerk: the fallback's preferred stop ramps at this jerk instead (m/s³, below the OPM's
            2 m/s³), driven wherever it is predicted to collide no sooner than the others (``_fallback.py``).
        fallback_full_decel: the last-resort fallback ("full", see ``_fallback.py``) brakes at this, m/s²,
            from t = 0: driven only where every stop at ``emergency_decel`` is predicted to collide sooner. 8 m/s²
            is a full brake on dry asphalt, within the KS model's bound (``bmw320i``, 11.5 m/s²); recorded
            leaders brake at up to 5.9 m/s² (CHN_Tianjin-12_28: from 32 m/s), which a 5 m/s² cap cannot follow.
        braking_leaders, braking_decel: where ``braking_leaders``, a vehicle ahead in one of the ego's lanes whose
            speed, tracked over the last cycles, falls faster than ``braking_decel`` (m/s²) is checked as braking
            on at that rate to a stop, its deceleration capped at ``fallback_full_decel`` (``_braking.py``); False
            = every obstacle as predicted (the paper's). 4 m/s² is hard braking: recorded stop-and-go traffic slows
            at 1.5-3.5 m/s² for a second and speeds up again (NGSIM US-101), which re-planning at the present speed
            follows well, while taking it as braking to a stop made the ego brake at 3-4 m/s² in front of recorded
            followers (USA_US101-10_1, 12_3 rear-ended at 1.5 m/s²).
        switch_cost: added to the cost of a first trajectory whose maneuver differs from the first maneuver of
            the previous cycle's plan (``FFStreamsPlanner`` remembers it until ``reset``): a maneuver is kept
            unless another is clearly better (0 = memoryless, the paper's).
    """

    sampling: SamplingConfig = field(default_factory=lambda: SamplingConfig(
        kappa_min_speed=KAPPA_MIN_SPEED, a_release_time=A_RELEASE_TIME, lat_spatial_speed=LAT_SPATIAL_SPEED))
    collision: CollisionConfig = field(default_factory=lambda: CollisionConfig(
        margin_lon=0.5, margin_lat=0.25, num_modes=2))
    levels: tuple[LevelGrid, ...] = DEFAULT_LEVELS
    a_lat_max: float = 3.0
    brake_steps: int = 10
    brake_decel: float = 4.0
    roi: float = 80.0
    goal_lane_time: float = 10.0
    goal_lane_cost: float = 10.0
    goal_hurry: bool = True
    passed_margin: float = 4.0
    headway_penalty: float = 20.0
    followers_yield: bool = True
    follower_penalty: float = 10.0
    stop_margin: float = 1.0
    lane_margin: float = 0.15
    emergency_decel: float = 5.0
    conflict_reservation: bool = True
    reservation_radius: float = 3.0
    reservation_margin: float = 1.0
    reservation_stop_decel: float = 1.5
    reservation_stop_jerk: float = FIRM_JERK
    go_first_margin: float = 0.5
    search_algorithm: str = "wastar"
    search_heuristic: str = "ff"
    search_weight: float = 1.0
    max_expansions: int = 20000
    write_problems: Path | None = None
    streams: tuple[str, ...] = STREAMS
    registry: tuple[Stream, ...] = DEFAULT_STREAMS
    domain: Domain | None = None
    comfort: ComfortLimits | None = field(default_factory=ComfortLimits)
    fallback_jerk: float = 6.0
    fallback_gentle_jerk: float = FIRM_JERK
    fallback_steer_time: float = 3.0
    fallback_lat_acc: float = 3.0
    fallback_escape_acc: float = 3.0
    fallback_full_decel: float = 8.0
    switch_cost: float = 2.0
    braking_leaders: bool = True
    braking_decel: float = 4.0

    def __post_init__(self):
        check_streams(self.registry, self.domain)
        # CollisionConfig's fields are traced (a sweep over them keeps the kernel), so it cannot check
        # itself on construction; the planner's config checks the values it will use, before any cycle.
        if not int(self.collision.num_modes) >= 1:
            raise ValueError(f"PlannerConfig.collision.num_modes must be >= 1, got {self.collision.num_modes!r}")
        names = tuple(s.name for s in self.registry)
        unknown = [s for s in self.streams if s not in names]
        if unknown or not self.streams:
            raise ValueError(f"PlannerConfig.streams: {self.streams!r} must be a non-empty subset of {names}")
        if not self.levels:
            raise ValueError("PlannerConfig.levels: at least one level is needed")
        if not self.braking_decel > 0.0:
            raise ValueError(f"PlannerConfig.braking_decel must be > 0 m/s², got {self.braking_decel!r}")
        if not (np.isfinite(self.goal_lane_cost) and self.goal_lane_cost >= 0):
            raise ValueError(f"PlannerConfig.goal_lane_cost must be finite and >= 0, got {self.goal_lane_cost!r}")
        if not (np.isfinite(self.lane_margin) and self.lane_margin >= 0):
            raise ValueError(f"PlannerConfig.lane_margin must be finite and >= 0, got {self.lane_margin!r}")
        horizon = self.sampling.grid_horizon
        for i, level in enumerate(self.levels):
            steps = [round(T / self.sampling.dt, 6) for T in level.horizons]
            if any(abs(s - round(s)) > 1e-6 or T <= 0 or T > horizon + 1e-9 for s, T in zip(steps, level.horizons)):
                raise ValueError(f"PlannerConfig.levels[{i}].horizons: each T must be a positive multiple of "
                                 f"dt={self.sampling.dt} and at most the grid horizon {horizon} s")
            if level.chain_starts and i > 0 and abs(max(self.levels[i - 1].horizons) - horizon) > 1e-9:
                raise ValueError(f"PlannerConfig.levels[{i}].chain_starts: chaining starts from level {i - 1} "
                                 f"configurations at the grid horizon {horizon} s, which that level must sample")
        if self.levels[0].chain_starts:
            raise ValueError("PlannerConfig.levels[0].chain_starts must be 0 (there is no previous level)")

    @property
    def nominal_sampling(self) -> SamplingConfig:
        """The sampling config the levels use: ``sampling`` with, under comfort limits, lane changes stretched
        to ``comfort.lane_change_jerk`` (``SamplingConfig.lat_jerk_target``)."""
        if self.comfort is None:
            return self.sampling
        return replace(self.sampling, lat_jerk_target=self.comfort.lane_change_jerk)

    @property
    def comfort_bounds(self) -> tuple[float, ...]:
        """``LevelParams.comfort``: ``comfort.bounds()``, or inf (all comfortable) without comfort limits."""
        return self.comfort.bounds() if self.comfort is not None else (float("inf"),) * 5

    @property
    def max_level(self) -> int:
        return len(self.levels)

    @property
    def prediction_steps(self) -> int:
        """Grid points of the prediction a cycle reads: a chained segment starts at the grid horizon and is
        checked, like the first, over ``num_steps`` points plus the ``brake_steps`` braking tail
        (25 + 26 + 10 = 61, i.e. 12 s at 0.2 s, by default). Planning windows past the end of a
        shorter prediction continue it at constant velocity (``prediction_window``)."""
        return round(self.sampling.grid_horizon / self.sampling.dt) + self.sampling.num_steps + self.brake_steps

    @property
    def timing(self) -> PlannerTiming:
        """Closed-loop timing: replan every grid step, on a prediction on the planner's grid."""
        dt = self.sampling.dt
        return PlannerTiming(cycle_dt=dt, prediction_dt=dt, prediction_steps=self.prediction_steps)

    # The horizon invariants live here, next to the validation they must satisfy: the grid length S and
    # every level's horizons change together (the last level horizon is the grid horizon).

    def with_horizon(self, horizon: float, *, dt: float | None = None) -> PlannerConfig:
        """This config planning ``horizon`` s ahead on a ``dt`` s grid (None: ``sampling.dt``):
        ``sampling.num_steps`` = horizon/dt + 1, and every level's horizons scaled by horizon / (longest level
        horizon), rounded to multiples of dt (at least dt), duplicates dropped (so the default (3, 4, 5) s at
        ``horizon=3`` become (1.8, 2.4, 3.0) s). The grid and the levels change together, so a new ``dt`` that
        the current levels do not fit is passed here, not set before."""
        grid_dt = self.sampling.dt if dt is None else dt
        dt = float(grid_dt)
        steps = round(float(horizon) / dt)
        if steps < 2 or abs(steps * dt - float(horizon)) > 1e-6:
            raise ValueError(f"horizon must be a multiple of dt={dt} s and at least {2 * dt} s, got {horizon!r}")
        factor = steps / max(max(g.horizons) for g in self.levels)

        def scaled(horizons):
            return tuple(round(k * dt, 6) for k in sorted({max(1, round(T * factor)) for T in horizons}))

        return replace(self, sampling=replace(self.sampling, num_steps=steps + 1, dt=grid_dt),
                       levels=tuple(replace(g, horizons=scaled(g.horizons)) for g in self.levels))

    def with_max_level(self, max_level: int) -> PlannerConfig:
        """This config with only its first ``max_level`` levels (1..len(levels))."""
        if not 1 <= int(max_level) <= len(self.levels):
            raise ValueError(f"max_level must be in 1..{len(self.levels)}, got {max_level!r}")
        return replace(self, levels=self.levels[: int(max_level)])

    def with_speed_scale(self, scale: float) -> PlannerConfig:
        """This config with every level's end-speed count (candidates per stream) times ``scale`` (> 0), at
        least 2."""
        if float(scale) <= 0:
            raise ValueError(f"n_speeds_scale must be > 0, got {scale!r}")
        return replace(self, levels=tuple(replace(g, n_speeds=max(2, round(g.n_speeds * float(scale))))
                                          for g in self.levels))
