"""Braking only as hard as needed (issue 16): jerk-limited stops, the previous plan's continuation, and a
fallback that avoids what the comfortable levels cannot."""
from __future__ import annotations

import numpy as np
import pytest
from scenes import lane_pose, straight_prediction, view_of

from ffjax.collision import CollisionConfig, dc_collision_free
from ffjax.interface import PlannedTrajectory
from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.planner._braking import (
    BRAKING_LEVELS,
    IN_LANE,
    BrakingLevel,
    as_trajectory,
    braking_levels,
    braking_profile,
    choose_resort,
    continuation,
)
from ffjax.predict import Prediction
from ffjax.world import FrenetState, project, to_cartesian

T = 0.2 * np.arange(36)


def _stop_time(v0: float, a0: float, level: BrakingLevel) -> float:
    """Upper bound on a jerk-limited stop's duration: ramp from a0 to the cap, brake, ramp out."""
    return (level.decel - min(a0, 0.0)) / level.jerk + v0 / level.decel + level.decel / level.jerk


@pytest.mark.parametrize("seed", range(40))
def test_braking_profiles_are_jerk_bounded_stop_and_end_in_the_lane(seed):
    rng = np.random.default_rng(seed)
    v0, a0 = rng.uniform(0.0, 15.0), rng.uniform(-2.0, 1.5)
    l0, dl0 = rng.uniform(-2.0, 2.0), rng.uniform(-0.5, 0.5)
    start = FrenetState(s=10.0, ds=v0, dds=a0, l=l0, dl=dl0, ddl=0.0)
    for level in BRAKING_LEVELS:
        fr = braking_profile(start, level, 0.0, T)
        for name in ("s", "ds", "dds", "l", "dl", "ddl"):
            assert np.isfinite(getattr(fr, name)).all(), (level, name)
        jerk = np.diff(fr.dds) / np.diff(T)
        # from the seam on; a start already braking harder than the ramp-out allows needs a²/(2v)
        bound = max(level.jerk, 0.5 * min(a0, 0.0) ** 2 / max(v0, 1e-9)) if v0 > 0 else level.jerk
        assert np.abs(jerk).max() <= bound + 0.1, (level, np.abs(jerk).max())
        assert fr.dds.min() >= -level.decel - 1e-9
        assert np.all(np.diff(fr.ds) <= 1e-9) and np.all(fr.ds >= 0) and np.all(np.diff(fr.s) >= -1e-9)
        if _stop_time(v0, a0, level) < T[-1]:
            assert fr.ds[-1] == pytest.approx(0.0, abs=1e-6) and abs(fr.dds[-1]) <= level.jerk * 0.02
        # never sideways: the lateral rate follows the longitudinal one (|dl/ds| bounded)
        assert np.all(np.abs(fr.dl) <= 0.27 * fr.ds + 1e-6)
        travel = fr.s[-1] - fr.s[0]
        if fr.ds[-1] == 0.0 and travel > 40.0 * abs(l0) + 5.0 and abs(dl0) < 1e-9:
            assert abs(fr.l[-1]) <= IN_LANE + 1e-6, (level, fr.l[-1])      # steered back into the lane


def test_braking_levels_respect_the_vehicle_limit():
    capped = braking_levels(3.0)
    assert max(b.decel for b in capped) == 3.0 and len(capped) == len(BRAKING_LEVELS)
    assert [b.jerk for b in capped] == [b.jerk for b in BRAKING_LEVELS]


def test_continuation_shifts_the_previous_plan_and_runs_on_at_its_end_speed():
    view, episode = view_of("overtake", 10.0)
    path = episode.lanes.path
    n, dt = 26, 0.2
    t = dt * np.arange(n)
    s = 40.0 + 10.0 * t - 0.25 * t ** 2
    ds = 10.0 - 0.5 * t
    fr = FrenetState(s=s, ds=ds, dds=np.full(n, -0.5), l=np.full(n, 0.1), dl=np.zeros(n), ddl=np.zeros(n))
    c = to_cartesian(path, fr)
    prev = PlannedTrajectory(t=t, x=c.x, y=c.y, yaw=c.yaw, v=c.v, a=c.a, kappa=c.kappa, s=s, ds=ds, dds=fr.dds,
                             l=fr.l, dl=fr.dl, ddl=fr.ddl)
    out = continuation(prev, 3, n, dt, path)
    assert len(out.t) == n and out.t[0] == 0.0 and np.allclose(np.diff(out.t), dt)
    assert np.allclose(out.s[: n - 3], s[3:]) and np.allclose(out.x[: n - 3], c.x[3:])
    v_end = ds[-1]
    assert np.allclose(out.ds[n - 3:], v_end) and np.allclose(np.diff(out.s[n - 4:]), v_end * dt)
    assert np.allclose(out.l, 0.1)
    assert continuation(prev, n, n, dt, path) is None and continuation(prev, 0, n, dt, path) is None


def test_fallback_avoids_a_wall_the_comfortable_levels_cannot():
    """A wall across every lane 36 m ahead at 14 m/s: braking at a_max = 2 m/s² needs 49 m, so no level
    plans; the last resort must stop before it, jerk-limited (gentler than a step)."""
    planner = FFStreamsPlanner(PlannerConfig(emergency_decel=5.0))
    view, episode = view_of("overtake", 14.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    poses = [lane_pose(episode.lanes, s0 + 36.0)]
    x, y, yaw = poses[0]
    for off in (-3.6, 3.6, 7.2):
        poses.append((x - off * np.sin(yaw), y + off * np.cos(yaw), yaw))
    prediction = straight_prediction(poses, [0.0] * 4)
    plan = planner.plan(view, prediction)
    traj = plan.trajectory
    assert plan.diagnostics["emergency"] or plan.is_fallback
    if plan.is_fallback:
        jerk = np.abs(np.diff(traj.dds) / np.diff(traj.t))
        assert plan.diagnostics["brake_jerk"] < 25.0 and jerk.max() <= plan.diagnostics["brake_jerk"] + 0.1
        assert traj.ds[-1] == pytest.approx(0.0, abs=1e-6)
    n = len(traj.t)
    top = prediction.top_modes(2)
    free = dc_collision_free(CollisionConfig(margin_lon=0.0, margin_lat=0.0, num_modes=2), traj.x[None],
                             traj.y[None], traj.yaw[None], top.xy[:, :, :n], top.yaw[:, :, :n], top.prob,
                             top.length, top.width)
    assert free.all(), "the last resort runs into the wall"


def test_reset_forgets_the_previous_plan():
    planner = FFStreamsPlanner()
    view, _ = view_of("overtake", 13.0)
    planner.plan(view, Prediction.empty(0.2 * np.arange(61)))
    assert planner._previous is not None
    planner.reset()
    assert planner._previous is None


def test_a_stop_driving_the_turn_too_fast_is_no_safe_resort():
    """Seed 27 of the real-map left turn: at 9.1 m/s before the turn the gentlest stop (2 m/s², 0.8 m/s³)
    was collision-free only because it drove the turn at v²κ ≈ 8 m/s² (bound 3) and so crossed the zone
    before the oncoming car; taken as the "comfortable" stop, it left the ego too fast to stop short of
    the zone a second later. A last resort must keep the bounds a sampled candidate keeps."""
    planner = FFStreamsPlanner(PlannerConfig(emergency_decel=5.0))
    view, episode = view_of("left_turn", 9.08)
    path = episode.lanes.path
    s0 = float(project(path, view.ego.x, view.ego.y)[0])
    start = FrenetState(s=s0, ds=9.08, dds=0.0, l=0.0, dl=0.0, ddl=0.0)
    times = 0.2 * np.arange(35)
    gentle = as_trajectory(path, braking_profile(start, BRAKING_LEVELS[0], 0.0, times), 0.2)
    strong = as_trajectory(path, braking_profile(start, BRAKING_LEVELS[-1], 0.0, times), 0.2)
    assert np.abs(gentle.v ** 2 * gentle.kappa).max() > planner.config.a_lat_max     # the set-up holds
    assert not planner._within_bounds(gentle, continued=False, a_max=5.0)
    assert planner._within_bounds(strong, continued=False, a_max=5.0)
    # Both collision-free and resting outside the zone: only the bounds tell them apart.
    labels = [(BRAKING_LEVELS[0], gentle), (BRAKING_LEVELS[-1], strong)]
    first, rest = np.array([35, 35]), np.array([float(gentle.s[-1]), float(strong.s[-1])])
    unchecked = choose_resort(labels, first, rest, None, 2.5, 35, 2.0)
    assert unchecked.comfortable == 0                          # what wip-F did
    checked = choose_resort(labels, first, rest, None, 2.5, 35, 2.0, np.array([False, True]))
    assert checked.comfortable is None and checked.fallback == 1 and not checked.safe[0]
