"""The stream registry: a new maneuver is one Stream record + one PDDL action; records agree with the domain."""
from __future__ import annotations

import dataclasses
from importlib import resources

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scenes import view_of

from ffjax.planner import (
    DEFAULT_LEVELS,
    DEFAULT_STREAMS,
    STREAMS,
    CycleStats,
    Decision,
    FFStreamsPlanner,
    PlannerConfig,
    Stream,
    StreamContext,
    applicable,
    check_streams,
    stream_grids,
    stream_of_action,
)
from ffjax.planner._streams import MARGINS, per_horizon_slot
from ffjax.predict import Prediction
from ffjax.sampling import MASK_NAMES, velocity_keeping_grid
from ffjax.search import driving_domain, maneuvers, parse_domain

SLOW_SPEED = 8.0          # m/s, the toy stream's target

SLOW_DOWN_ACTION = """
  (:action slow_down
    :parameters (?q1 - conf ?q2 - conf)
    :precondition (and (ego_at ?q1) (traj ?q1 ?q2) (slow_traj ?q1 ?q2) (idle)
                       (forall (?o - obstacles) (checked_traj ?q1 ?q2 ?o)))
    :effect (and (ego_at ?q2) (not (ego_at ?q1)) (moved_forward)
                 (increase (curr_time) (time_of_traj ?q1 ?q2))
                 (increase (cost) (+ 2 (traj_cost ?q1 ?q2)))))
"""


def _slow_down_grid(ctx: StreamContext, level) -> jax.Array:
    """Slow down in the current lane to about SLOW_SPEED (end speeds in [SLOW_SPEED - 0.5, SLOW_SPEED])."""
    speeds = jnp.linspace(SLOW_SPEED - 0.5, SLOW_SPEED, level.n_speeds)
    lateral = ctx.lane_l + jnp.linspace(-level.lateral_spread, level.lateral_spread, level.n_lateral)
    return velocity_keeping_grid(speeds, lateral, level.horizons, v_desired=ctx.v_desired, l_desired=ctx.lane_l)


SLOW_DOWN = Stream("slow_down", "slow_down", "slow_traj", Decision.YIELD, 2.0, _slow_down_grid,
                   lambda ctx: float(ctx.v0) > SLOW_SPEED)


def _extended_domain():
    """The packaged driving domain plus the toy maneuver: one type-fact predicate and one action."""
    text = (resources.files("ffjax.search") / "domains" / "driving.pddl").read_text()
    text = text.replace("(stop_traj ?q1 - conf ?q2 - conf))", "(stop_traj ?q1 - conf ?q2 - conf)\n"
                        "    (slow_traj ?q1 - conf ?q2 - conf))", 1)
    head, tail = text.rsplit(")", 1)
    return parse_domain(head + SLOW_DOWN_ACTION + ")" + tail, source="driving+slow_down")


def _toy_config(**kw) -> PlannerConfig:
    return PlannerConfig(registry=(*DEFAULT_STREAMS, SLOW_DOWN), domain=_extended_domain(), **kw)


def test_a_registered_toy_stream_is_certified_and_chosen(tmp_path):
    view, _ = view_of("overtake", 13.0)
    empty = Prediction.empty(0.2 * np.arange(61))
    # Without comfort limits (the paper's planner) level 1's plan ends the cycle, so the count is one level's.
    only = FFStreamsPlanner(_toy_config(streams=("slow_down",), comfort=None))
    plan = only.plan(view, empty)
    assert [a.name for a in plan.actions] == ["slow_down"]
    assert plan.decision is Decision.YIELD and plan.diagnostics["maneuvers"] == "slow_down"
    assert plan.diagnostics["candidates_slow_down"] == DEFAULT_LEVELS[0].size
    assert SLOW_SPEED - 0.5 - 1e-3 <= plan.trajectory.ds[-1] <= SLOW_SPEED + 1e-3
    assert np.all(np.abs(plan.trajectory.a) <= only.config.sampling.a_max + 1e-3)
    # With all seven streams the toy is certified too (its facts are in the problem), and the cheaper
    # follow wins on the empty road: cost 5 + J near the cruise speed against 2 + J with a large speed error.
    both = FFStreamsPlanner(_toy_config(streams=(*STREAMS, "slow_down"), write_problems=tmp_path))
    plan = both.plan(view, empty)
    assert plan.decision is Decision.FOLLOW and plan.diagnostics["maneuvers"] == "follow"
    problem = next(tmp_path.glob("*.pddl")).read_text()
    assert "(slow_traj q0" in problem and "(keep_speed_traj q0" in problem


def test_stream_records_match_the_packaged_domain():
    check_streams(DEFAULT_STREAMS)
    domain = maneuvers(driving_domain())
    consumers = stream_of_action(DEFAULT_STREAMS)
    assert set(consumers) == set(domain)                            # every maneuver action has its stream
    assert {s.action for s in DEFAULT_STREAMS} <= set(domain)
    for action, s in consumers.items():
        assert s.type_fact == domain[action].type_fact
    assert consumers["left_return"].name == "left" and consumers["left_change"].name == "left"
    for s in DEFAULT_STREAMS:
        assert (s.type_fact, s.cost) == (domain[s.action].type_fact, domain[s.action].cost)
    assert STREAMS == tuple(s.name for s in DEFAULT_STREAMS)


def test_a_record_that_disagrees_with_the_domain_is_an_error():
    with pytest.raises(ValueError, match="stream 'slow_down': action 'slow_down' is not a maneuver"):
        PlannerConfig(registry=(*DEFAULT_STREAMS, SLOW_DOWN))                 # packaged domain: no such action
    wrong_cost = dataclasses.replace(SLOW_DOWN, cost=3.0)
    with pytest.raises(ValueError, match="stream 'slow_down'.*cost 3.0.*adds 2.0"):
        PlannerConfig(registry=(*DEFAULT_STREAMS, wrong_cost), domain=_extended_domain())
    wrong_fact = dataclasses.replace(DEFAULT_STREAMS[0], type_fact="yield_traj")
    with pytest.raises(ValueError, match="stream 'follow'.*keep_speed_traj"):
        PlannerConfig(registry=(wrong_fact, *DEFAULT_STREAMS[1:]))
    with pytest.raises(ValueError, match="distinct names"):
        PlannerConfig(registry=(*DEFAULT_STREAMS, DEFAULT_STREAMS[0]))
    with pytest.raises(ValueError, match="subset of"):
        PlannerConfig(streams=("slow_down",))                                # not in the default registry


def _context(**kw) -> StreamContext:
    base = dict(s0=10.0, v0=12.0, lane_l=0.0, left_l=3.5, has_left=True, v_desired=13.9, leader_s=40.0,
                leader_v=5.0, has_leader=True, entry_s=60.0, has_entry=True)
    return StreamContext.create(**{**base, **kw})


def test_grids_are_concatenated_in_registry_order():
    level = DEFAULT_LEVELS[1]
    ctx = _context()
    registry = (SLOW_DOWN, *DEFAULT_STREAMS[::-1])
    grid = jax.jit(stream_grids, static_argnums=(1, 2))(ctx, level, registry)
    assert grid.size == len(registry) * level.size
    for j, s in enumerate(registry):
        part = s.grid(ctx, level)
        assert part.size == level.size, s.name
        for field in ("T", "s_end", "v_end", "l_end", "quintic_lon", "v_desired"):
            np.testing.assert_allclose(np.asarray(getattr(grid, field))[j * level.size:(j + 1) * level.size],
                                       np.asarray(getattr(part, field)), rtol=1e-6, err_msg=f"{s.name}.{field}")


@pytest.mark.parametrize("horizons", [(3.0, 4.0, 5.0), tuple(np.round(np.arange(3.8, 5.01, 0.2), 1))])
def test_a_level_with_more_horizons_than_ramp_profiles_builds_its_grids(horizons):
    """A dense level (bench_cycle's, 7 horizons) spreads the 4 ramp profiles and stop jerks over its horizon
    slots, gentle to hard, instead of failing to broadcast 4 of them to 7; a default level keeps the last ones."""
    level = dataclasses.replace(DEFAULT_LEVELS[0], horizons=horizons)
    ctx = _context(has_leader=False, has_stop=True, stop_s=40.0)            # the yield stops before a zone
    grid = jax.jit(stream_grids, static_argnums=(1, 2))(ctx, level, DEFAULT_STREAMS)
    assert grid.size == len(DEFAULT_STREAMS) * level.size
    jerks = per_horizon_slot(MARGINS.ramp_stop_jerks, len(horizons))
    if len(horizons) <= len(MARGINS.ramp_stop_jerks):
        np.testing.assert_array_equal(jerks, np.float32(MARGINS.ramp_stop_jerks[-len(horizons):]))
    else:
        assert set(jerks.tolist()) == set(np.float32(MARGINS.ramp_stop_jerks).tolist())
        assert np.all(np.diff(jerks) >= 0)                      # gentle to hard, each over consecutive slots
    part = slice(STREAMS.index("yield") * level.size, (STREAMS.index("yield") + 1) * level.size)
    ramps = np.asarray(grid.ramp_jerk)[part][np.asarray(grid.ramp_lon)[part]]
    assert ramps.size and set(np.unique(ramps).tolist()) <= set(
        np.float32([j for j, _ in MARGINS.ramp_profiles] + list(MARGINS.ramp_stop_jerks)).tolist())


def test_applicability_follows_the_registry():
    ctx = _context(has_left=True, has_right=False, overtaking=False, entry_s=5.0)   # entry behind the start
    np.testing.assert_array_equal(applicable(ctx), [True, True, True, False, False, False])
    np.testing.assert_array_equal(applicable(_context(v0=5.0), (SLOW_DOWN, DEFAULT_STREAMS[5])), [False, True])


def test_cycle_stats_count_per_stream_and_mask():
    stats = CycleStats(("a", "b"))
    feasible = np.array([1, 1, 0, 1, 0, 0, 1, 1], bool)       # 2 starts × 2 streams × 2 candidates
    clear = np.array([1, 0, 1, 1, 1, 1, 0, 1], bool)
    stats.count_level(feasible, clear, np.arange(len(MASK_NAMES)), n_starts=2)
    assert stats.candidates == {"a": 4, "b": 4}
    assert stats.feasible == {"a": 2, "b": 3} and stats.collision_free == {"a": 1, "b": 2}
    flat = stats.diagnostics(2, fallback=False, cost=1.5, maneuvers=["a", "b"])
    assert flat["maneuvers"] == "a+b" and flat["rejected_ok_frame"] == len(MASK_NAMES) - 1
    assert list(flat)[-len(MASK_NAMES):] == [f"rejected_{m}" for m in MASK_NAMES]
