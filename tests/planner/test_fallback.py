"""The fallback (comfort issue 16): jerk-limited braking to a held stop, steering back into one lane, and the
conflict-zone rule (continue through the zone instead of stopping in it, when that collides later)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scenes import lane_pose, straight_prediction, view_of

from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.planner._fallback import (
    FallbackLimits,
    braking_segments,
    choose_candidate,
    fallback_candidates,
    first_collision,
    first_overdriven,
    integrate_jerk,
    with_overdriven,
)
from ffjax.planner._scene import analyse_scene
from ffjax.planner._stats import CycleStats
from ffjax.world import FrenetState, project, to_cartesian

LIMITS = FallbackLimits.of(PlannerConfig())
J, D = LIMITS.jerk, LIMITS.decel
T = PlannerConfig().sampling.times().astype(np.float64)
DT = 0.2
GRID_TOL = 1e-4     # the planner grid is float32
LANES = {"init": 0.0, "left": 3.5, "right": None}
LANE_WIDTH = 3.5
EGO_HALF_WIDTH = 0.805


def _start(v0=10.0, a0=0.0, l0=0.0, dl0=0.0, ddl0=0.0, s0=0.0):
    return FrenetState(s=s0, ds=v0, dds=a0, l=l0, dl=dl0, ddl=ddl0)


def _brake(start, zone=None):
    return fallback_candidates(T, start, LANES, LIMITS, zone, 2.254)


def _named(candidates, name):
    return next(c for c in candidates if c.name == name)


def _first_collisions(candidates, obs_xy):
    """Each candidate's first collision step with one 4.5 x 1.8 m car heading along x at ``obs_xy [1,1,S,2]``, on a
    straight road (x = s, y = l; the ego's yaw from l̇ / ṡ)."""
    args = (np.zeros((1, 1, len(T))), np.array([4.5]), np.array([1.8]))
    first = []
    for c in candidates:
        fr = c.frenet
        yaw = np.arctan2(np.asarray(fr.dl), np.maximum(np.asarray(fr.ds), 1e-3))
        first.append(first_collision(np.stack([np.asarray(fr.s), np.asarray(fr.l)], -1), yaw, (2.254, 0.805),
                                     obs_xy, *args))
    return first


def test_defaults_are_the_documented_ones():
    assert (J, D) == (6.0, 5.0)            # cap = emergency_decel; ramp at fallback_jerk


# Starts that can release within the bound before stopping (jerk * v0 >= a0^2 / 2), from accelerating to
# braking beyond the cap.
STARTS = [(10.0, 0.0), (10.0, 1.5), (10.0, -2.0), (10.0, -5.0), (10.0, -6.0), (25.0, 0.0), (3.0, 0.0), (3.0, -2.0),
          (1.0, -3.0), (0.2, 0.0)]


@pytest.mark.parametrize("v0, a0", STARTS)
def test_braking_is_jerk_limited_and_ends_held_at_rest(v0, a0):
    fr = _named(_brake(_start(v0, a0)), "brake").frenet
    a, v, s = np.asarray(fr.dds), np.asarray(fr.ds), np.asarray(fr.s)
    # The OPM's measure: the finite difference of a on the 0.2 s grid, the first step from the start's a.
    jerk = np.diff(np.concatenate([[a0], a])) / DT
    assert np.abs(jerk).max() <= J + GRID_TOL
    assert a.min() >= min(-D, a0) - 1e-9 and (v >= 0).all()
    # On a fine grid too: speed and acceleration continuous, no reversing, the stop held at a = 0.
    segments = braking_segments(v0, a0, J, D)
    t_stop = sum(d for _, d in segments)
    fine = np.linspace(0.0, t_stop + 2.0, 4001)
    s_f, v_f, a_f = integrate_jerk(fine, 0.0, v0, a0, segments)
    assert np.abs(np.diff(a_f) / np.diff(fine)).max() <= J + 1e-6
    assert np.abs(np.diff(v_f)).max() < 0.01 and v_f.min() > -1e-9
    after = fine >= t_stop
    assert np.abs(v_f[after]).max() < 1e-9 and np.abs(a_f[after]).max() < 1e-9
    assert np.ptp(s_f[after]) < 1e-9
    # Once braking (a <= 0), speed never increases; on the grid, the stop position is held exactly.
    braking = np.flatnonzero(a_f <= 0)[0]
    assert (np.diff(v_f[braking:]) <= 1e-12).all()
    if t_stop < T[-1]:
        held = T >= t_stop
        assert np.allclose(s[held], s_f[-1], atol=1e-9) and np.abs(v[held]).max() < 1e-9 and (a[held] == 0).all()
    # Exact stop position: the integral of the speed.
    assert s_f[-1] == pytest.approx(np.trapezoid(v_f, fine), abs=1e-3)


@pytest.mark.parametrize("v0, a0", [(v, a) for v, a in STARTS if LIMITS.gentle_jerk * v >= 0.5 * a * a])
def test_the_gentle_stop_ramps_at_its_own_jerk_and_ends_held_at_rest(v0, a0):
    """"gentle" is the "brake" stop at ``gentle_jerk`` (< 2 m/s³: the OPM's "aggressive" bound) and goes first."""
    candidates = _brake(_start(v0, a0))
    assert candidates[0].name == "gentle"
    fr = candidates[0].frenet
    a, v = np.asarray(fr.dds), np.asarray(fr.ds)
    assert np.abs(np.diff(np.concatenate([[a0], a])) / DT).max() <= LIMITS.gentle_jerk + GRID_TOL
    assert a.min() >= min(-D, a0) - 1e-9 and (v >= 0).all()
    segments = braking_segments(v0, a0, LIMITS.gentle_jerk, D)
    if sum(d for _, d in segments) < T[-1]:
        assert np.abs(v[-1]) < 1e-9 and a[-1] == 0


def test_stopping_distance_from_10_m_s_and_the_stepped_fallback():
    # From a = 0: ramp 0.83 s, hold, release 0.83 s; v0/D + D/J s over v0²/(2D) + v0·D/(2J) m, i.e. the step's
    # 10 m plus 4.17 m. The step (a = -5 from the first grid point on) shows a jerk of 25 m/s³ on the grid.
    segments = braking_segments(10.0, 0.0, J, D)
    t_stop = sum(d for _, d in segments)
    s, _, _ = integrate_jerk(np.array([t_stop]), 0.0, 10.0, 0.0, segments)
    assert t_stop == pytest.approx(10.0 / D + D / J)
    assert s[0] == pytest.approx(100.0 / (2 * D) + 10.0 * D / (2 * J))
    assert s[0] == pytest.approx(14.1667, abs=1e-3)
    step_jerk = D / DT
    assert step_jerk == pytest.approx(25.0)


def test_a_start_braking_too_hard_to_release_in_time_releases_faster_without_reversing():
    # jerk·v0 = 3 < a0²/2 = 8: at jerk 6 the ego would reverse before a reaches 0; it releases at a0²/(2·v0).
    v0, a0 = 0.5, -4.0
    fr = _brake(_start(v0, a0))[0].frenet
    a, v = np.asarray(fr.dds), np.asarray(fr.ds)
    assert (v >= 0).all() and v[-1] == 0 and a[-1] == 0
    assert braking_segments(v0, a0, J, D) == [(a0 * a0 / (2 * v0), 2 * v0 / -a0)]


def test_at_rest_it_stays_at_rest():
    fr = _brake(_start(0.0, 0.0, l0=0.4))[0].frenet
    assert (np.asarray(fr.ds) == 0).all() and (np.asarray(fr.s) == 0).all()
    assert (np.asarray(fr.l) == 0.4).all()            # no sideways slide at rest


def _lateral_ok(fr, tol=1e-6):
    l, dl, ddl, v = (np.asarray(x) for x in (fr.l, fr.dl, fr.ddl, fr.ds))
    assert np.abs(ddl).max() <= LIMITS.lat_acc + tol
    assert abs(dl[-1]) < tol and abs(ddl[-1]) < tol
    stopped = v == 0
    assert np.ptp(l[stopped]) < tol if stopped.any() else True      # the offset only changes while moving
    return l


@pytest.mark.parametrize("l0, dl0, centre", [(1.5, 0.3, 0.0),    # half way into the left lane: back to the route
                                             (2.1, 0.5, 3.5),    # past the line: on into the left lane
                                             (2.1, -0.4, 3.5),   # past the line, heading back: the nearer one
                                             (0.6, 0.0, 0.0)])   # off-centre in the route lane
def test_a_start_mid_lane_change_ends_at_the_nearer_lane_centre(l0, dl0, centre):
    l = _lateral_ok(_brake(_start(10.0, 0.0, l0, dl0))[0].frenet)
    assert abs(l[-1] - centre) < 1e-6
    assert abs(l[0] - l0) < 1e-12


def test_the_old_fallback_held_the_offset_straddling_two_lanes():
    # The case the issue is about: l = 1.75 is on the lane line; the fallback now ends inside one lane.
    l = _lateral_ok(_brake(_start(10.0, 0.0, 1.74, 0.8))[0].frenet)
    assert min(abs(l[-1] - c) for c in (0.0, 3.5)) <= LANE_WIDTH / 2 - EGO_HALF_WIDTH


def test_a_fast_lateral_start_keeps_the_bound_and_ends_inside_one_lane():
    # 1 m/s towards the left lane from l = 1.6 (nearer the route lane): all the way back within 14 m would
    # need about 6 m/s²; the fallback returns as far as the bound allows and ends inside the route lane.
    fr = _brake(_start(10.0, 0.0, 1.6, 1.0))[0].frenet
    l = _lateral_ok(fr)
    assert 0.0 < l[-1] <= LANE_WIDTH / 2 - EGO_HALF_WIDTH


def test_an_aborted_lane_change_with_a_car_standing_ahead_in_the_lane_it_leaves_ends_in_the_other_lane():
    # Half way into the left lane at 7 m/s with a car standing 9 m ahead in the route lane: braking back into
    # the route lane hits it (the jerk-limited stop takes 7.8 m, the stepped one 4.9 m; the car's rear is 6.75 m
    # past the ego's front), braking on into the left lane does not. Straight road: x = s, y = l.
    start = _start(7.0, 0.0, 1.5, 0.6)
    candidates = _brake(start)
    names = [c.name for c in candidates]
    assert names == ["gentle", "brake", "hard", "brake_other", "hard_other", "keep_other", "keep", "full"]
    obs_xy = np.zeros((1, 1, len(T), 2))
    obs_xy[..., 0] = 9.0
    first = _first_collisions(candidates, obs_xy)
    assert first[0] < len(T) and first[1] < len(T) and first[2] < len(T)
    choice = choose_candidate(names, first, len(T))
    assert names[choice] == "brake_other" and first[choice] == len(T)
    l = _lateral_ok(candidates[choice].frenet)
    assert 3.5 - (LANE_WIDTH / 2 - EGO_HALF_WIDTH) <= l[-1] <= 3.5 + 1e-6      # inside the left lane
    kept = candidates[names.index("keep_other")].frenet
    assert np.allclose(np.asarray(kept.ds), 7.0) and abs(np.asarray(kept.l)[-1] - 3.5) < 1e-6
    # Near a lane centre (0.5 m or less off it) nothing is added; right of the route lane there is no lane here.
    assert [c.name for c in _brake(_start(7.0, 0.0, 0.5, 0.6))] == ["gentle", "brake", "hard", "keep", "full"]
    assert [c.name for c in _brake(_start(7.0, 0.0, -1.2, -0.6))] == ["gentle", "brake", "hard", "keep", "full"]


def _highway_fallback(obstacles_ahead, config=None):
    """The planner's fallback for an ego at 10 m/s on the built-in highway, with standing cars
    ``[(m ahead, lane)]``."""
    view, episode = view_of("overtake", 10.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    pred = straight_prediction([lane_pose(episode.lanes, s0 + d, lane) for d, lane in obstacles_ahead],
                               [0.0] * len(obstacles_ahead))
    planner = FFStreamsPlanner(config)
    scene = analyse_scene(view, pred, planner.config)
    return view, planner._fallback(view, scene, 3, CycleStats(tuple(s.name for s in planner.config.registry)), pred)


def test_planner_falls_back_jerk_limited_when_no_collision_is_imminent():
    # No stream may be certified on the open highway (only "stop", which has no target here), the emergency
    # level neither: the cycle falls back with nothing around, and brakes at the gentle ramp (< 2 m/s³).
    view, _ = view_of("overtake", 10.0)
    plan = FFStreamsPlanner(dataclasses.replace(PlannerConfig(), streams=("stop",))).plan(
        view, straight_prediction([], []))
    assert plan.is_fallback and plan.diagnostics["fallback_motion"] == "gentle"
    a = np.asarray(plan.trajectory.a)             # on the straight highway the Cartesian a equals dds
    assert np.abs(np.diff(np.concatenate([[view.ego.a], a])) / DT).max() <= LIMITS.gentle_jerk + 1e-3 < 2.0
    assert np.abs(np.asarray(plan.trajectory.v)[-1]) < 1e-6 and np.abs(a[-1]) < 1e-6
    assert np.isfinite(np.asarray(plan.trajectory.x)).all()


def test_a_car_the_ramp_would_hit_but_the_step_clears_makes_the_fallback_brake_hard():
    # The ramp lengthens the stop by v0·D/(2J) = 4.17 m from 10 m/s (14.2 m; "hard", the old step, 10 m). A car
    # standing 17 m ahead (its rear 14.75 m, 12.5 m beyond the ego's front) is hit by the ramped stop but not by
    # the hard one: the fallback brakes hard. 40 m ahead none hits it: the gentle ramp (22.9 m from 10 m/s).
    half = (2.254, 0.805)
    fr = _named(_brake(_start(10.0, 0.0)), "brake").frenet
    s_step = np.where(T < 2.0, 10.0 * T - 0.5 * D * T ** 2, 10.0)
    obs_xy = np.zeros((1, 1, len(T), 2))
    obs_xy[..., 0] = 17.0
    args = (np.zeros((1, 1, len(T))), np.array([4.5]), np.array([1.8]))
    ramped = first_collision(np.stack([np.asarray(fr.s), np.zeros(len(T))], -1), np.zeros(len(T)), half, obs_xy,
                             *args)
    stepped = first_collision(np.stack([s_step, np.zeros(len(T))], -1), np.zeros(len(T)), half, obs_xy, *args)
    assert stepped == len(T) and ramped < len(T)
    view, plan = _highway_fallback([(17.0, "init")])
    assert plan.diagnostics["fallback_motion"] == "hard"
    assert plan.trajectory.s[-1] - plan.trajectory.s[0] == pytest.approx(100.0 / (2 * D), abs=0.05)   # the step
    assert plan.trajectory.a[0] == -D
    assert plan.trajectory.s[-1] - plan.trajectory.s[0] + 2.254 < 17.0 - 2.25
    _, plan = _highway_fallback([(40.0, "init")])
    assert plan.diagnostics["fallback_motion"] == "gentle"


def test_first_collision_matches_box_overlap_at_the_boundary():
    half = (2.0, 1.0)
    for gap, hit in ((0.01, False), (-0.01, True)):
        obs = np.array([[[[4.0 + gap, 0.0]]]])     # obstacle half length 2: boxes touch at gap 0
        got = first_collision(np.zeros((1, 2)), np.zeros(1), half, obs, np.zeros((1, 1, 1)), np.array([4.0]),
                              np.array([2.0]))
        assert (got == 0) == hit
    # Rotated by 90 degrees, the obstacle's half width (1) faces the ego: overlap up to 3 m.
    obs = np.array([[[[2.95, 0.0]]]])
    assert first_collision(np.zeros((1, 2)), np.zeros(1), half, obs, np.full((1, 1, 1), np.pi / 2),
                           np.array([4.0]), np.array([2.0])) == 0


def test_zone_rule_adds_a_continue_through_candidate_only_where_braking_stops_in_the_zone():
    ego_half = 2.254
    before = _brake(_start(10.0), zone=(30.0, 40.0))          # stops at 14.2 m: well before the zone
    assert [c.name for c in before] == ["gentle", "brake", "hard", "full"]
    inside = _brake(_start(10.0), zone=(10.0, 20.0))          # stops at 14.2 m: inside
    # Both capped stops end at rest inside the zone: they come after the motions that leave it or, like the full
    # brake (6.25 m), stop before it, or like the gentle stop (22.9 m) beyond it (ties: leave it, or stay out of it).
    assert [c.name for c in inside] == ["gentle", "continue", "escape", "full", "brake", "hard"]
    go = _named(inside, "continue").frenet
    v, s, a = np.asarray(go.ds), np.asarray(go.s), np.asarray(go.dds)
    braking_from = s[np.flatnonzero(v < 10.0 - 1e-9)[0] - 1]
    assert braking_from <= 20.0 + ego_half + 2.0 and s[-1] - ego_half > 20.0     # at rest behind the zone
    assert np.abs(np.diff(np.concatenate([[0.0], a])) / DT).max() <= J + GRID_TOL
    passed = _brake(_start(10.0, s0=25.0), zone=(10.0, 20.0))  # already through
    assert [c.name for c in passed] == ["gentle", "brake", "hard", "full"]
    # At rest inside the zone: pulling away out of it ("escape", jerk-limited up to fallback_escape_acc), or stay.
    at_rest = _brake(_start(0.0), zone=(-5.0, 5.0))
    assert [c.name for c in at_rest] == ["escape", "brake"]
    out = at_rest[0].frenet
    a = np.asarray(out.dds)
    assert a.max() <= LIMITS.escape_acc + 1e-9
    assert np.abs(np.diff(np.concatenate([[0.0], a])) / DT).max() <= J + GRID_TOL
    assert np.asarray(out.s)[-1] - ego_half > 5.0                                # out of the zone within the horizon
    capped = fallback_candidates(T, _start(0.0), LANES, LIMITS, (-5.0, 5.0), ego_half, 4.0)[0].frenet
    assert abs(np.asarray(capped.ds).max() - 4.0) < 1e-6                       # the zone's curve speed
    assert np.asarray(capped.s)[-1] - ego_half > 5.0
    escape = _named(inside, "escape").frenet                                    # from 10 m/s: leaves it sooner
    left = lambda fr: T[np.flatnonzero(np.asarray(fr.s) - ego_half > 20.0)[0]]  # noqa: E731
    assert left(escape) < left(go)


def test_planner_fallback_picks_the_candidate_that_collides_later_at_the_conflict_zone():
    # The straight crossing: the left turn's zone lies in its bend, where going on through it at 10 m/s asks
    # 7.6 m/s² (gentle) to 11 m/s² (continue) of the car (see the overdriven tests below).
    view, episode = view_of("straight", 10.0)
    z0, z1 = episode.conflict_s
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    view, _ = view_of("straight", 10.0, s_offset=(z0 + 4.0) - (s0 + 14.17))      # braking stops 4 m in
    planner = FFStreamsPlanner()
    scene = analyse_scene(view, straight_prediction([], []), planner.config)
    stats = CycleStats(tuple(s.name for s in planner.config.registry))
    s_rest = float(scene.start.s) + 12.0
    # Crossing traffic that reaches s0 + 12 m (between the hard stop's 10 m and the ramp's 14.2 m, inside the
    # zone) at t = 3 s and stays there: both stops are hit, the continue-through one is past the zone by then.
    x, y, th, _, _ = episode.lanes.path.interpolate(s_rest)
    poses = [(float(x) - 3.0 * 6.0 * np.cos(th + np.pi / 2), float(y) - 3.0 * 6.0 * np.sin(th + np.pi / 2),
              float(th + np.pi / 2))]
    crossing = straight_prediction(poses, [6.0])
    crossing = dataclasses.replace(crossing, xy=crossing.xy.copy())
    crossing.xy[:, :, 15:] = crossing.xy[:, :, 15:16]        # arrives at t = 3 s and stands
    plan = planner._fallback(view, scene, 3, stats, crossing)
    assert plan.diagnostics["fallback_motion"] == "gentle"      # stops at 22.9 m: past the zone, before t = 3 s
    assert plan.trajectory.s[-1] - scene.ego_half_length > z1
    # Without the gentle stop, going on through the zone.
    stiff = FFStreamsPlanner(dataclasses.replace(PlannerConfig(), fallback_gentle_jerk=PlannerConfig().fallback_jerk))
    plan = stiff._fallback(view, scene, 3, stats, crossing)
    assert plan.diagnostics["fallback_motion"] == "continue"
    assert plan.trajectory.s[-1] - scene.ego_half_length > z1
    # Without traffic (a tie: nothing collides) it leaves the zone rather than stop inside it (both capped stops end
    # with the ego's footprint in the zone here: the crossing traffic's way, after the horizon if not before).
    assert stiff._fallback(view, scene, 3, stats, straight_prediction([], [])).diagnostics[
        "fallback_motion"] == "continue"
    assert planner._fallback(view, scene, 3, stats, straight_prediction([], [])).diagnostics[
        "fallback_motion"] == "gentle"


def test_choice_latest_first_collision_ties_to_the_earlier_candidate_but_hard_when_all_collide():
    names = ["brake", "hard", "continue"]
    assert choose_candidate(names, [26, 26, 26], 26) == 0          # nothing collides: the ramp
    assert choose_candidate(names, [12, 15, 26], 26) == 2          # only going through is clear
    assert choose_candidate(names, [12, 15, 9], 26) == 1           # the hard stop collides latest
    assert choose_candidate(names, [12, 12, 12], 26) == 1          # all collide at once: the slower impact
    assert choose_candidate(["brake", "hard"], [20, 14], 26) == 0  # the ramp collides later
    # Margins spent (every candidate "collides" at once): the bare footprints decide which touches first.
    other = ["brake", "hard", "brake_other", "keep_other"]
    assert choose_candidate(other, [0, 0, 0, 0], 26, [3, 2, 9, 26]) == 3     # the bare keep clears
    assert choose_candidate(other, [0, 0, 0, 0], 26, [3, 5, 5, 2]) == 1      # tie at 5: hard, it hits slower
    assert choose_candidate(other, [4, 0, 0, 0], 26, [4, 26, 26, 26]) == 0   # the margins first


def test_full_brake_is_the_last_resort_behind_a_leader_braking_harder_than_the_cap():
    # CHN_Tianjin-12_28: the ego at 25 m/s, 21 m behind a leader at 17 m/s that brakes at 5.92 m/s² to 4 m/s.
    # Stops capped at 5 m/s² run into it; the full brake (8 m/s² from t = 0) does not. Straight road: x = s, y = l.
    start = _start(25.0, 0.0, 0.0, 0.0)
    candidates = _brake(start)
    names = [c.name for c in candidates]
    assert names == ["gentle", "brake", "hard", "keep", "full"]
    full = candidates[-1].frenet
    a = np.asarray(full.dds)
    assert abs(a.min() + LIMITS.full_decel) < 1e-9 and LIMITS.full_decel == PlannerConfig().fallback_full_decel
    assert np.asarray(full.ds)[-1] == 0.0 and np.all(np.diff(np.asarray(full.s)) >= -1e-9)   # stops, no reversing
    t = np.asarray(T)
    v_lead = np.maximum(17.0 - 5.92 * t, 4.0)
    s_lead = 2.254 + 21.0 + 2.25 + np.concatenate([[0.0], np.cumsum(0.5 * (v_lead[1:] + v_lead[:-1]) * np.diff(t))])
    obs_xy = np.stack([s_lead, np.zeros_like(s_lead)], -1)[None, None]
    first = _first_collisions(candidates, obs_xy)
    assert all(f < len(T) for f in first[:4]) and first[4] == len(T)      # keeping 25 m/s hits it soonest
    assert names[choose_candidate(names, first, len(T))] == "full"
    # Where every stop collides at once the hardest goes first; where nothing collides, the gentlest.
    assert names[choose_candidate(names, [7] * 5, len(T))] == "full"
    assert names[choose_candidate(names, [len(T)] * 5, len(T))] == "gentle"


def test_full_decel_below_the_cap_is_refused():
    with pytest.raises(ValueError, match="full_decel"):
        dataclasses.replace(LIMITS, full_decel=LIMITS.decel - 1.0)
    with pytest.raises(ValueError, match="fallback_full_decel"):
        FallbackLimits.of(dataclasses.replace(PlannerConfig(), fallback_full_decel=float("nan")))


def test_where_every_stop_is_hit_from_behind_the_speed_is_kept_back_in_the_lane():
    # USA_US101-22_1: crossing lanes in dense traffic, every stop was predicted to be hit by a car close behind
    # (a recorded car does not react), the full brake was driven and the ego stood on the motorway. Here: 12 m/s,
    # accelerating at 1 m/s², 0.4 m off the lane centre, a car 9 m behind (centre to centre) at 12 m/s.
    # Straight road: x = s, y = l.
    candidates = _brake(_start(12.0, 1.0, 0.4, 0.3))
    names = [c.name for c in candidates]
    assert names == ["gentle", "brake", "hard", "keep", "full"]
    kept = _named(candidates, "keep").frenet
    v, a = np.asarray(kept.ds), np.asarray(kept.dds)
    assert np.abs(np.diff(np.concatenate([[1.0], a])) / DT).max() <= J + GRID_TOL      # eased, not stepped
    assert abs(a[-1]) < 1e-9 and v[-1] == pytest.approx(12.0 + 1.0 ** 2 / (2 * J))      # then held
    assert abs(np.asarray(kept.l)[-1]) < 1e-6 and abs(np.asarray(kept.dl)[-1]) < 1e-9  # at the lane centre
    s_behind = -9.0 + 12.0 * T
    obs_xy = np.stack([s_behind, np.zeros_like(s_behind)], -1)[None, None]
    first = _first_collisions(candidates, obs_xy)
    assert all(f < len(T) for i, f in enumerate(first) if names[i] != "keep") and first[names.index("keep")] == len(T)
    assert names[choose_candidate(names, first, len(T))] == "keep"
    # With nothing around, a stop is preferred (the tie goes to the earlier candidate).
    assert names[choose_candidate(names, [len(T)] * 5, len(T))] == "gentle"


def test_overdriven_counts_from_the_first_step_beyond_the_lateral_bound():
    v = np.full(6, 10.0)
    kappa = np.array([0.0, 0.01, 0.05, -0.0501, 0.2, 0.0])          # v²|κ|: 0, 1, 5 (the bound: kept), 5.01, 20
    assert first_overdriven(v, kappa, 5.0) == 3
    assert first_overdriven(v, kappa, 20.0) == 6                     # never beyond: the window's length
    assert first_overdriven(np.zeros(6), kappa, 0.5) == 6            # at rest no bend is too sharp
    # Brought forward where some candidate keeps within the bound; unchanged where none does.
    assert with_overdriven([26, 14, 26], [5, 26, 26], 26) == [5, 14, 26]
    assert with_overdriven([26, 14, 26], [5, 9, 3], 26) == [26, 14, 26]


@pytest.mark.parametrize("v0, old, overdriven", [(12.0, "gentle", True), (10.0, "gentle", False)])
def test_the_fallback_brakes_harder_only_where_the_gentle_stop_would_take_the_turn_too_fast(v0, old, overdriven):
    """At the left turn's start (κ up to 0.114 /m ahead) with nothing around, the gentle stop from 12 m/s enters
    the turn at 8.8 m/s² (a plan the car cannot follow: DEU_Ffb-2_2's drift into a crossing car): the fallback
    takes the first candidate within max(a_lat_max, emergency_decel). From 10 m/s the gentle stop asks 3.3 m/s²
    and stays the choice."""
    config = PlannerConfig()
    bound = max(config.a_lat_max, config.emergency_decel)
    view, _ = view_of("left_turn", v0)
    pred = straight_prediction([], [])
    scene = analyse_scene(view, pred, config)
    candidates = fallback_candidates(T, scene.start, scene.lanes, LIMITS, scene.conflict, scene.ego_half_length)
    lateral = {c.name: np.abs(np.asarray(cart.v) ** 2 * np.asarray(cart.kappa)).max()
               for c in candidates for cart in [to_cartesian(view.lanes.path, c.frenet)]}
    assert candidates[0].name == old and (lateral[old] > bound) == overdriven
    planner = FFStreamsPlanner(config)
    plan = planner._fallback(view, scene, 3, CycleStats(tuple(s.name for s in config.registry)), pred)
    chosen = plan.diagnostics["fallback_motion"]
    assert (chosen != old) == overdriven
    assert np.abs(np.asarray(plan.trajectory.v) ** 2 * np.asarray(plan.trajectory.kappa)).max() <= bound
    assert lateral[chosen] <= bound
