"""The state a scenario run re-plans from: the KS follower holds each step's acceleration constant (the mean
of the plan's over the step), so the next cycle starts from the plan's acceleration where the follower is on
its plan: re-planning a jerk-limited ramp every cycle keeps the plan's jerk instead of losing a step of it
each time."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.interface import PlannedTrajectory
from ffjax.sim._ks_follow import follow_plan
from ffjax.sim._scenario_run import ON_PLAN_SPEED, _replan_acceleration

DT, CYCLE = 0.1, 2          # a 0.1 s file, re-planning every 0.2 s


def _ramp(v0: float, a0: float, jerk: float, a_cap: float = 1.3, horizon: float = 5.0) -> PlannedTrajectory:
    """Straight along x from the origin: the acceleration ramps from a0 at ``jerk`` up to ``a_cap``
    (integrated on a fine grid, independently of the planner's profiles)."""
    t = np.arange(0.0, horizon + 1e-9, 0.01)
    a = np.minimum(a0 + jerk * t, a_cap)
    v = v0 + np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * 0.01)])
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.01)])
    zero, nan = np.zeros_like(t), np.full_like(t, np.nan)
    return PlannedTrajectory(t, x, zero, zero, v, a, zero, nan, nan, nan, nan, nan, nan)


def _closed_loop(cycles: int, jerk: float, replan) -> float:
    """The acceleration after ``cycles`` re-plans of a jerk ramp from rest, each from the state ``replan``
    gives (ego dict, plan, t) -> a."""
    ego, a_start = dict(x=0.0, y=0.0, yaw=0.0, v=0.0, a=0.0, kappa=0.0), 0.0
    for _ in range(cycles):
        plan = _ramp(ego["v"], a_start, jerk)
        states = follow_plan(ego, plan, DT, CYCLE)
        ego = {**states[-1], "x": 0.0, "y": 0.0}          # each plan starts at the origin
        a_start = replan(ego, plan, CYCLE * DT)
    return a_start


def test_on_its_plan_the_next_cycle_starts_from_the_plans_acceleration():
    plan = _ramp(5.0, 0.0, 0.7)
    ego = dict(x=0.0, y=0.0, yaw=0.0, v=5.0, a=0.0, kappa=0.0)
    states = follow_plan(ego, plan, DT, CYCLE)
    # The follower's last step holds the plan's mean acceleration over it, 0.7 * 0.15 m/s².
    assert states[-1]["a"] == pytest.approx(0.7 * 0.15, abs=2e-3)
    assert _replan_acceleration(states[-1], plan, CYCLE * DT, "ks") == pytest.approx(0.7 * 0.2, abs=1e-6)
    # Perfect tracking copies the plan's states: nothing to correct.
    assert _replan_acceleration(states[-1], plan, CYCLE * DT, "perfect") == states[-1]["a"]


def test_off_its_plan_the_follower_keeps_its_own_acceleration():
    plan = _ramp(5.0, 0.0, 0.7)
    behind = dict(x=0.0, y=0.0, yaw=0.0, v=float(np.interp(0.2, plan.t, plan.v)) - 2 * ON_PLAN_SPEED, a=-0.4,
                  kappa=0.0)
    assert _replan_acceleration(behind, plan, 0.2, "ks") == -0.4


def test_re_planning_a_ramp_every_cycle_keeps_its_jerk():
    # 1 s of re-plans at 0.7 m/s³ from rest: the plan's 0.7 m/s² (restarting from the follower's acceleration
    # lost a quarter of each cycle's ramp, and the loss compounds).
    kept = _closed_loop(5, 0.7, lambda ego, plan, t: _replan_acceleration(ego, plan, t, "ks"))
    lost = _closed_loop(5, 0.7, lambda ego, plan, t: ego["a"])
    assert kept == pytest.approx(0.7, abs=0.01)
    assert lost < 0.6
