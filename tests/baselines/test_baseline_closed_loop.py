"""Replanning every 0.2 s: commitment to the running primitive, passing a static obstacle safely."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _baseline_world import SET_167, goal_ahead, primitive_file, static_obstacle, straight_road, view_on

from ffjax.baselines import BaselineConfig, MotionPrimitivePlanner, SearchConfig, load_primitives
from ffjax.collision import ALL_MODES, CollisionConfig, dc_collision_free
from ffjax.planner import Decision
from ffjax.world import CartesianState

CYCLE = 0.2   # s, the simulator's replanning period


@pytest.fixture(scope="module")
def prims(shared_dir):
    return load_primitives(primitive_file(shared_dir, SET_167))


def _run(planner, view, prediction, cycles: int):
    """Execute the first 0.2 s of every plan; returns the executed centre poses [C+1,4] and the plans."""
    poses, plans = [(view.ego.x, view.ego.y, view.ego.yaw, view.ego.v)], []
    k = int(round(CYCLE / 0.1))
    for _ in range(cycles):
        plan = planner.plan(view, prediction)
        plans.append(plan)
        tr = plan.trajectory
        ego = CartesianState(tr.x[k], tr.y[k], tr.yaw[k], tr.v[k], tr.a[k], tr.kappa[k])
        poses.append((ego.x, ego.y, ego.yaw, ego.v))
        view = dataclasses.replace(view, ego=ego, time=view.time + CYCLE)
    return np.asarray(poses), plans


def _free(obstacle, x, y, yaw) -> bool:
    """Independent check (drivability checker) of centre poses ``[S]`` against the static obstacle."""
    s = len(x)
    free = dc_collision_free(CollisionConfig(num_modes=ALL_MODES), x[None], y[None], yaw[None],
                             np.repeat(obstacle.xy[:, :, :1], s, axis=2), np.repeat(obstacle.yaw[:, :, :1], s, axis=2),
                             obstacle.prob, obstacle.length, obstacle.width)
    return bool(free.all())


def test_replanning_with_commitment_passes_static_obstacle(prims):
    obstacle = static_obstacle(45.0, 0.0, horizon=5.0)
    config = BaselineConfig(primitives=prims, search=SearchConfig(time_budget=5.0, max_expansions=1000))
    poses, plans = _run(MotionPrimitivePlanner(config), view_on(straight_road(), goal_ahead(110.0)), obstacle, 30)
    assert _free(obstacle, poses[:, 0], poses[:, 1], poses[:, 2])          # what was executed
    assert poses[-1, 0] > 50.0 and poses[-1, 1] > 1.5                       # lane change carried through
    assert not any(p.is_fallback for p in plans)
    assert all(p.diagnostics["committed"] or p.diagnostics["kept"] for p in plans[1:])   # on the previous plan
    assert any(p.decision is Decision.LEFT_CHANGE for p in plans)


def test_replanning_with_original_snapping_plans_are_collision_free(prims):
    """The original's snapping (speed to the grid, steering reset to 0 every cycle) stalls lane changes
    (spec section 5a); every plan it returns is still collision-free. Its braking fallback is not checked
    (strongest braking, as in FFStreams++), so what is executed after a late stall may touch the obstacle."""
    obstacle = static_obstacle(45.0, 0.0, horizon=5.0)
    config = BaselineConfig(primitives=prims, commit=False, snap="speed", keep_goal_plan=False,   # search each cycle
                            search=SearchConfig(time_budget=5.0, max_expansions=1000))
    _, plans = _run(MotionPrimitivePlanner(config), view_on(straight_road(), goal_ahead(110.0)), obstacle, 30)
    assert all(p.diagnostics["committed_steps"] == 0 for p in plans)
    for plan in plans:
        if not plan.is_fallback:
            tr = plan.trajectory
            assert _free(obstacle, tr.x, tr.y, tr.yaw)
            assert plan.diagnostics["snapped_steer"] == 0.0


def test_memory_is_ignored_when_the_ego_left_the_plan(prims):
    planner = MotionPrimitivePlanner(BaselineConfig(primitives=prims, search=SearchConfig(time_budget=5.0)))
    view = view_on(straight_road(), goal_ahead(110.0))
    planner.plan(view, None)
    moved = dataclasses.replace(view, time=0.2, ego=CartesianState(view.ego.x + 5.0, 0.0, 0.0, 8.0))
    plan = planner.plan(moved, None)
    assert not plan.diagnostics["committed"] and plan.trajectory.x[0] == pytest.approx(15.0)
    planner.reset()
    assert not planner.plan(dataclasses.replace(view, time=0.2), None).diagnostics["committed"]
