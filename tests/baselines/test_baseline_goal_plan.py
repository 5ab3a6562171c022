"""The closed loop's one-shot character: a goal plan is kept while it stays collision-free, searched again
only when a new prediction invalidates it; the expansion budget binds; the real left turn is driven."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _baseline_world import SET_167, goal_ahead, primitive_file, static_obstacle, straight_road, view_on

from ffjax.baselines import BaselineConfig, MotionPrimitivePlanner, ObstacleChecker, SearchConfig, load_primitives
from ffjax.world import CartesianState, paper_setup


@pytest.fixture(scope="module")
def prims(shared_dir):
    return load_primitives(primitive_file(shared_dir, SET_167))


def _advance(view, plan, steps: int = 2):
    """The view ``steps`` x 0.1 s later with the ego exactly on ``plan``."""
    tr = plan.trajectory
    ego = CartesianState(tr.x[steps], tr.y[steps], tr.yaw[steps], tr.v[steps], tr.a[steps], tr.kappa[steps])
    return dataclasses.replace(view, ego=ego, time=view.time + 0.1 * steps)


def test_goal_plan_is_kept_until_a_new_prediction_makes_it_collide(prims):
    planner = MotionPrimitivePlanner(BaselineConfig(primitives=prims, search=SearchConfig(max_expansions=2000)))
    view = view_on(straight_road(), goal_ahead(110.0))
    first = planner.plan(view, None)
    assert first.diagnostics["status"] == "goal" and not first.diagnostics["kept"]
    view = _advance(view, first)
    kept = planner.plan(view, None)
    assert kept.diagnostics["kept"] and kept.diagnostics["expansions"] == 0
    np.testing.assert_allclose(kept.trajectory.x[1:], first.trajectory.x[3:])    # the same plan, 0.2 s on
    np.testing.assert_allclose(kept.trajectory.y[1:], first.trajectory.y[3:])
    # a new prediction puts a parked car on the kept plan, 3 s ahead: the plan is dropped and replaced
    tr = kept.trajectory
    blocker = static_obstacle(float(tr.x[30]), float(tr.y[30]))
    view = _advance(view, kept)
    replanned = planner.plan(view, blocker)
    d = replanned.diagnostics
    assert not d["kept"] and d["expansions"] > 0 and d["status"] == "goal"
    checker = ObstacleChecker(blocker, ego_length=view.ego_length, ego_width=view.ego_width, backend="dc")
    new = replanned.trajectory
    assert checker.free(new.x[None, 1:], new.y[None, 1:], new.yaw[None, 1:], 1)[0]
    # a prediction that leaves the plan free keeps it
    assert planner.plan(_advance(view, replanned), static_obstacle(-50.0, 0.0)).diagnostics["kept"]


def test_kept_plan_is_dropped_when_the_ego_left_it(prims):
    planner = MotionPrimitivePlanner(BaselineConfig(primitives=prims, search=SearchConfig(max_expansions=2000)))
    view = view_on(straight_road(), goal_ahead(110.0))
    planner.plan(view, None)
    moved = dataclasses.replace(view, time=0.2, ego=CartesianState(view.ego.x + 3.0, 0.0, 0.0, 8.0))
    assert not planner.plan(moved, None).diagnostics["kept"]


@pytest.mark.parametrize("budget", [1, 7, 40])
def test_expansion_budget_binds_and_repeats(prims, budget):
    """Far goal, huge wall-clock guard: the search stops after exactly ``budget`` expansions, the same way twice."""
    search = SearchConfig(max_expansions=budget, time_budget=600.0)
    config = BaselineConfig(primitives=prims, search=search, keep_goal_plan=False)
    view = view_on(straight_road(), goal_ahead(280.0))
    plans = [MotionPrimitivePlanner(config).plan(view, None) for _ in range(2)]
    for plan in plans:
        assert plan.diagnostics["status"] == "partial" and plan.diagnostics["expansions"] == budget
    np.testing.assert_array_equal(plans[0].trajectory.x, plans[1].trajectory.x)


def test_full_search_after_a_miss_waits_then_retries(prims):
    """A full search that misses the goal is followed by cycle-budget searches for ``retry_interval`` s,
    then by a full one again, whose wait doubles after a second miss."""
    search = SearchConfig(max_expansions=30, time_budget=600.0)
    config = BaselineConfig(primitives=prims, search=search, cycle_expansions=5, retry_interval=0.4, commit=False)
    planner = MotionPrimitivePlanner(config)
    view = view_on(straight_road(), goal_ahead(280.0))
    budgets = []
    for k in range(10):
        budgets.append(planner.plan(dataclasses.replace(view, time=0.2 * k), None).diagnostics["expansions"])
    assert budgets == [30, 5, 30, 5, 5, 5, 30, 5, 5, 5]


def test_lattice_pruning_keeps_the_tree_answer_on_an_empty_road(prims):
    """The pure tree (``lattice_cell = 0``) and the lattice reach the same goal on an empty road; the lattice
    generates no more nodes."""
    view = view_on(straight_road(), goal_ahead(110.0))
    out = {}
    for cell in (0.0, 2.0):
        config = BaselineConfig(primitives=prims, search=SearchConfig(max_expansions=3000, lattice_cell=cell))
        out[cell] = MotionPrimitivePlanner(config).plan(view, None).diagnostics
    assert out[0.0]["status"] == out[2.0]["status"] == "goal"
    assert out[2.0]["generated"] <= out[0.0]["generated"]


def test_real_left_turn_reaches_the_goal(scenarios_dir):
    """End to end on the real map with the original heuristic (GBFS, time to go), seed 1000 (the lead's
    tables use 0-99): the ego turns left into the goal lane. Before the kept goal plan and the lattice it
    drove straight on and timed out."""
    from ffjax.predict import ConstantVelocityPredictor
    from ffjax.sim import make_episode, run_episode
    setup = paper_setup("left_turn", map_kind="real", scenarios_dir=scenarios_dir)
    result = run_episode(make_episode(setup, 1000), MotionPrimitivePlanner(BaselineConfig()),
                         ConstantVelocityPredictor())
    assert result.outcome == "success"
    assert any(not row["fallback"] for row in result.log)
