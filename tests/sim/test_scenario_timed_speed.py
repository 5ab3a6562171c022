"""The per-cycle cruise speed of a scenario run meets the goal's time window: faster where the base speed
arrives late, slower where it arrives before the window opens, the base speed otherwise."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ffjax.sim._scenario_world import GOAL_AIM, _ramp_distance, timed_speed

INF = math.inf


def _arrival(v_target: float, v0: float, gap: float, dt: float = 0.01) -> float:
    """Independent check: integrate the ramp (0.6 up / 1.5 down m/s², as the module assumes) until ``gap`` m."""
    from ffjax.sim._scenario_world import CRUISE_RAMP_DOWN, CRUISE_RAMP_UP
    t, s, v = 0.0, 0.0, v0
    while s < gap and t < 100.0:
        rate = CRUISE_RAMP_UP if v_target > v else -CRUISE_RAMP_DOWN
        v_next = min(v + rate * dt, v_target) if rate > 0 else max(v + rate * dt, v_target)
        s += 0.5 * (v + v_next) * dt
        v, t = v_next, t + dt
    return t


def test_the_base_speed_stands_where_it_meets_the_window_or_there_is_none():
    assert timed_speed(15.0, 20.0, 0.0, 15.0, 0.0, (0.0, 10.0), (100.0, 150.0)) == 15.0   # arrives at ~6.9 s
    assert timed_speed(15.0, 20.0, 0.0, 15.0, 0.0, (0.0, INF), (100.0, 150.0)) == 15.0    # no time window
    assert timed_speed(15.0, 20.0, 0.0, 15.0, 0.0, (0.0, 10.0), (INF, INF)) == 15.0       # no goal position
    assert timed_speed(15.0, 20.0, 160.0, 15.0, 0.0, (0.0, 10.0), (100.0, 150.0)) == 15.0  # already past it
    assert timed_speed(15.0, 20.0, 0.0, 15.0, 11.0, (0.0, 10.0), (100.0, 150.0)) == 15.0   # window closed


def test_a_late_arrival_speeds_up_just_enough():
    # 10 m/s base from 10 m/s: 100 m in 10 s; the region begins 120 m ahead and the window closes at 10 s.
    v = timed_speed(10.0, 20.0, 0.0, 10.0, 0.0, (0.0, 10.0), (120.0, 150.0))
    assert 10.0 < v < 20.0
    assert _ramp_distance(10.0, v, 10.0) == pytest.approx(120.0 + GOAL_AIM, abs=1e-6)
    assert _arrival(v, 10.0, 120.0 + GOAL_AIM) == pytest.approx(10.0, abs=0.02)
    # Out of reach even at the cap: the cap.
    assert timed_speed(10.0, 12.0, 0.0, 10.0, 0.0, (0.0, 10.0), (120.0, 150.0)) == pytest.approx(12.0)


def test_an_early_arrival_slows_down_to_wait_for_the_window():
    # 14 m/s from 10 m/s passes a region 26-36 m ahead long before the window (exactly t = 5 s) opens.
    v = timed_speed(14.0, 18.0, 0.0, 10.0, 0.0, (5.0, 5.0), (26.0, 36.0))
    assert v < 10.0
    assert _ramp_distance(10.0, v, 5.0) == pytest.approx(36.0 - GOAL_AIM, abs=1e-6)
    # Not late either: the region's start is reached by the time the window closes.
    assert _ramp_distance(10.0, v, 5.0) >= 26.0 + GOAL_AIM - 1e-6


def test_the_target_is_monotonic_in_the_distance_left():
    gaps = np.linspace(90.0, 160.0, 8)
    targets = [timed_speed(10.0, 30.0, 0.0, 10.0, 0.0, (0.0, 8.0), (g, g + 50.0)) for g in gaps]
    assert np.all(np.diff(targets) >= -1e-9)


def test_a_wait_no_ramp_can_make_slows_to_the_base_speed_not_to_a_stop():
    # USA_Peach-1_1 at t = 0.6 s: 12.96 m/s, 13.3 m along; the region is 35.8-40.0 m, the window 2.8-3.0 s. Even
    # a stop at the ramp rate drives 24.9 m in the 2.2 s before the window opens, past the region's end less the
    # aim (23.7 m): the wait cannot be made, and the target was 0 (the planner braked at 8 m/s²). Now it goes on
    # slowing to the base speed, which puts it in the region as the window opens.
    assert _ramp_distance(12.96, 0.0, 2.2) > 40.0 - GOAL_AIM - 13.3
    assert timed_speed(9.34, 12.34, 13.3, 12.96, 0.6, (2.8, 3.0), (35.8, 40.0)) == 9.34
    assert 35.8 < 13.3 + _ramp_distance(12.96, 9.34, 2.2) < 40.0
    assert timed_speed(14.0, 18.0, 13.3, 12.96, 0.6, (2.8, 3.0), (35.8, 40.0)) == 12.96    # never faster than now
    # A wait a ramp can make is still timed: base 11 m/s, the region 35.0-41.3 m (a stop drives 24.88 m, the base
    # speed 25.5 m, the region's end less the aim is 25.0 m away).
    v = timed_speed(11.0, 12.34, 13.3, 12.96, 0.6, (2.8, 3.0), (35.0, 41.3))
    assert 0.0 < v < 11.0 and _ramp_distance(12.96, v, 2.2) == pytest.approx(41.3 - GOAL_AIM - 13.3, abs=1e-6)
