"""Jerk-limited stops and slow-downs in the planner (``MARGINS.ramp_*``, ``ramp_stop_grid``) and the jerk-aware
stopping invariant before a reserved zone (``stopping_distance``, ``PlannerConfig.reservation_stop_jerk``)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scenes import straight_prediction, view_of

from ffjax.interface import Decision
from ffjax.planner import FIRM_JERK, MARGINS, FFStreamsPlanner, PlannerConfig
from ffjax.planner._fallback import FallbackLimits
from ffjax.planner._kernels import stopping_distance
from ffjax.planner._planner import _needed_decel
from ffjax.sampling import ramp_stop_acc
from ffjax.sampling._ramp import ramp_stop_distance
from ffjax.sim import OPM_THRESHOLDS


def test_the_firm_jerk_is_below_the_judges_aggressive_bound_and_every_firm_default_is_it():
    lon_jerk_column = 3                               # (acc, dec, lat acc, long jerk, lat jerk)
    assert OPM_THRESHOLDS["normal"][lon_jerk_column] < FIRM_JERK < OPM_THRESHOLDS["aggressive"][lon_jerk_column]
    config = PlannerConfig()
    assert config.reservation_stop_jerk == config.fallback_gentle_jerk == FIRM_JERK
    assert FallbackLimits.gentle_jerk == FIRM_JERK    # the dataclass default
    assert max(MARGINS.ramp_stop_jerks) == max(j for j, _ in MARGINS.ramp_profiles) == FIRM_JERK


def _simulated_stop(v, a, jerk, decel, dt=1e-4):
    """Distance to rest by explicit integration: the deceleration ramps at ``jerk`` to ``decel`` and holds."""
    s = 0.0
    while v > 0:
        a = max(a - jerk * dt, -decel) if a > -decel else -decel
        s += v * dt + 0.5 * a * dt * dt
        v += a * dt
    return s


@pytest.mark.parametrize("v, a, jerk, decel", [(7.0, 0.0, 1.9, 3.0), (7.0, 1.0, 1.9, 3.0), (2.0, -1.0, 0.7, 2.0),
                                               (0.5, 0.5, 1.9, 1.5), (6.0, -4.0, 1.9, 2.0), (9.0, 0.0, np.inf, 2.5)])
def test_stopping_distance_matches_an_integration(v, a, jerk, decel):
    ours = float(stopping_distance(np.float64(v), np.float64(a), jerk, decel, xp=np))
    ref = _simulated_stop(v, a, min(jerk, 1e6), decel) if np.isfinite(jerk) else v * v / (2 * decel)
    assert abs(ours - ref) < 2e-3 * (1 + ref)


def test_needed_decel_is_the_least_that_fits():
    speed, acc, gap = np.array([7.0, 3.0, 10.0]), np.array([0.0, -1.0, 0.5]), np.array([15.5, 4.0, 30.0])
    need = _needed_decel(speed, acc, gap, 1.9)
    fits = stopping_distance(speed, acc, 1.9, need, xp=np) <= gap
    tighter = stopping_distance(speed, acc, 1.9, need - 0.05, xp=np) <= gap
    assert fits.all() and not tighter.any()
    # 2 m from 3 m/s cannot be done at that jerk whatever the deceleration (the ramp alone takes 2.36 m):
    assert _needed_decel(np.array([3.0]), np.array([-1.0]), np.array([2.0]), 1.9)[0] == pytest.approx(29.95)


def test_ramp_stop_acc_stops_within_the_distance_and_no_lower_cap_does():
    v0, a0 = np.array([7.0, 4.0, 10.0]), np.array([0.0, -0.5, 0.8])
    distance, jerk = np.array([14.0, 9.0, 35.0]), np.array([1.9, 0.7, 1.9])
    acc = np.asarray(ramp_stop_acc(v0, a0, distance, jerk, 6.0))
    assert np.all(acc < 6.0)
    assert np.all(np.asarray(ramp_stop_distance(v0, a0, jerk, acc)) <= distance + 1e-3)
    assert np.all(np.asarray(ramp_stop_distance(v0, a0, jerk, 0.98 * acc)) > distance)
    # Too short at that jerk: the cap returned is the largest allowed.
    assert float(ramp_stop_acc(4.0, -0.5, 6.0, 0.7, 6.0)) == pytest.approx(6.0)


def _reserving_oncoming(episode):
    """A slow oncoming vehicle on its lane that occupies the conflict zone from ~3 s on (it reserves it)."""
    from test_planner_decisions import _oncoming
    return _oncoming(episode, 12.0, 4.0)


def test_a_fast_start_before_a_reserved_zone_stops_with_the_jerk_of_an_aggressive_driver():
    """7 m/s, 15 m before a zone an oncoming car will hold: a stop at <= 2 m/s² is physically impossible there;
    the plan stops before the zone with its deceleration ramped at <= 1.9 m/s³ (before the ramps the emergency
    level's polynomials stepped the jerk to 2.6 m/s³ on the first step: OPM "abnormal"), and is no fallback."""
    planner = FFStreamsPlanner()
    view, episode = view_of("straight", 7.0)
    plan = planner.plan(view, _reserving_oncoming(episode))
    assert plan.decision in (Decision.YIELD, Decision.STOP)
    traj = plan.trajectory
    jerk = np.abs(np.diff(np.asarray(traj.a))) / 0.2
    assert jerk.max() <= 1.9 + 1e-3
    s_end = float(np.asarray(traj.s)[-1])
    assert s_end + 0.5 * planner.config.collision.ego_length <= episode.conflict_s[0]
    assert float(np.asarray(traj.v)[-1]) < 0.1


def test_a_brake_is_released_within_the_comfort_jerk():
    """Braking at 1 m/s² at 2 m/s with the road clear: the re-plan releases the brake and drives on with the seam
    and every step within the comfort bound (0.8 m/s³); the quartics alone needed 1.15 m/s³ here."""
    planner = FFStreamsPlanner()
    view, episode = view_of("overtake", 2.0, s_offset=-60.0)
    ego = dataclasses.replace(view.ego, a=-1.0)
    view = dataclasses.replace(view, ego=ego)
    far = straight_prediction([(1e4, 1e4, 0.0)], [0.0])
    plan = planner.plan(view, far)
    a = np.concatenate([[-1.0], np.asarray(plan.trajectory.a)])
    assert plan.decision is Decision.FOLLOW
    assert np.abs(np.diff(a)).max() / 0.2 <= planner.config.comfort.lon_jerk + 1e-3
    assert float(np.asarray(plan.trajectory.v)[-1]) > 2.0
