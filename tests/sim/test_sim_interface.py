"""The planner interface the simulator drives: protocol, timing derived from the planner, set-up rules."""
from __future__ import annotations

import dataclasses

import pytest

from ffjax.baselines import BaselineConfig, MotionPrimitivePlanner, PrimitiveGrid, generate_primitives
from ffjax.interface import Planner, PlannerTiming
from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.predict import ConstantVelocityPredictor
from ffjax.sim import HISTORY, HISTORY_DT, make_episode, run_episode
from ffjax.world import paper_setup


@pytest.fixture(scope="module")
def baseline():
    prims = generate_primitives(PrimitiveGrid(num_v=3, num_steer=1))
    return MotionPrimitivePlanner(BaselineConfig(primitives=prims))


def test_both_planners_implement_the_protocol(baseline):
    for planner in (FFStreamsPlanner(), baseline):
        assert isinstance(planner, Planner)
        assert planner.reset() is None


def test_default_timing_is_the_papers_and_both_planners_agree(baseline):
    ff = FFStreamsPlanner().timing
    assert ff == PlannerTiming(cycle_dt=0.2, prediction_dt=0.2, prediction_steps=61)   # 12 s at 0.2 s
    assert baseline.timing == ff
    assert (HISTORY, HISTORY_DT) == (2.0, 0.1)


def test_prediction_steps_follow_the_planner_config():
    cfg = PlannerConfig()
    longer = dataclasses.replace(cfg, sampling=cfg.sampling.replace(num_steps=31), brake_steps=5,
                                 levels=tuple(dataclasses.replace(g, horizons=(*g.horizons[:-1], 6.0))
                                              for g in cfg.levels))
    assert longer.prediction_steps == 30 + 31 + 5
    assert dataclasses.replace(cfg, levels=cfg.levels[:1]).prediction_steps == 61   # same for every level set


def test_run_episode_rejects_what_is_not_a_planner():
    class PlanOnly:
        def plan(self, view, prediction):
            raise AssertionError("must not be called")

    with pytest.raises(TypeError, match="PlanOnly does not implement ffjax.interface.Planner"):
        run_episode(make_episode(paper_setup("straight"), 0), PlanOnly(), ConstantVelocityPredictor())


def test_setup_rules_are_data():
    overtake, left_turn = paper_setup("overtake"), paper_setup("left_turn")
    assert (overtake.requires_passing, overtake.waiting_reference) == ("front", "left_behind")
    assert (left_turn.requires_passing, left_turn.waiting_reference) == (None, None)
    with pytest.raises(ValueError, match=r"requires_passing: 'lead' is none of its obstacles \['oncoming'\]"):
        dataclasses.replace(left_turn, requires_passing="lead")
