"""No compilation inside an episode: after ``warmup`` every kernel a cycle reaches is compiled (issue 18).

Closed-loop episodes of the three set-ups on the built-in maps (shortened), the real-map left turn (whose
start admits no feasible candidate at t = 0, so that warm-up must compile the certification re-sampling
without picks), and one whose road is walled off across both lanes just ahead, so that the cycle reaches
the emergency level and the fallback. A
listener on JAX's backend-compile event counts compilations from the end of ``warmup`` on.
"""
from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest
from scenes import lane_pose, straight_prediction, view_of

from ffjax.planner import FFStreamsPlanner
from ffjax.predict import ConstantVelocityPredictor
from ffjax.sim import make_episode, run_episode
from ffjax.world import SETUP_NAMES, ObstacleTrack, paper_setup, project

# A new executable outside the in-memory caches: compiled, or loaded from the persistent compilation cache
# (the test session shares one, tests/conftest.py; a load there would be a compile in a user's loop).
_COMPILE_EVENTS = ("/jax/core/compile/backend_compile_duration", "/jax/compilation_cache/cache_retrieval_time_sec")
_compiles: list[str] = []


def _on_event(event: str, duration: float, **kwargs) -> None:
    if event in _COMPILE_EVENTS:
        _compiles.append(event)


jax.monitoring.register_event_duration_secs_listener(_on_event)


class _Counting(FFStreamsPlanner):
    """Records, per cycle after warm-up, how many compilations it triggered and what it decided."""

    def __init__(self):
        super().__init__()
        self.after_warmup: int | None = None
        self.cycles: list[tuple[int, dict]] = []

    def warmup(self, view, prediction, **kwargs):
        super().warmup(view, prediction, **kwargs)
        self.after_warmup = len(_compiles)

    def plan(self, view, prediction):
        before = len(_compiles)
        plan = super().plan(view, prediction)
        self.cycles.append((len(_compiles) - before, plan.diagnostics))
        return plan


def _short(name: str, seed: int, time_limit: float, **setup_kwargs):
    setup = paper_setup(name, **setup_kwargs)
    return make_episode(dataclasses.replace(setup, time_limit=min(time_limit, setup.time_limit)), seed)


def _walled(time_limit: float):
    """The overtake episode with two standing cars across both lanes 22 m ahead of the ego's start."""
    episode = _short("overtake", 0, time_limit)
    lanes = episode.lanes
    s0 = float(project(lanes.path, *episode.setup.ego_start[:2])[0])
    t = episode.tracks[0].t
    walls = []
    for j, lane in enumerate((lanes.path, lanes.left)):
        s_lane = float(project(lane, *lanes.path.interpolate(s0 + 22.0)[:2])[0])
        x, y, th, _, _ = lane.interpolate(np.full(len(t), s_lane))
        walls.append(ObstacleTrack(90 + j, t, x, y, th, np.zeros(len(t)), np.zeros(len(t)), 4.5, 2.0))
    return dataclasses.replace(episode, tracks=walls + episode.tracks, names=["wall0", "wall1"] + episode.names)


def _run(episode) -> _Counting:
    planner = _Counting()
    run_episode(episode, planner, ConstantVelocityPredictor())
    assert planner.after_warmup is not None, "run_episode did not call warmup"
    return planner


@pytest.mark.parametrize("name", SETUP_NAMES)
def test_episode_compiles_nothing_after_warmup(name):
    planner = _run(_short(name, 1, 20.0))
    compiled = [(k, d["level"]) for k, (n, d) in enumerate(planner.cycles) if n]
    assert not compiled, f"{name}: cycles (index, level) compiled after warmup: {compiled}"
    assert len(_compiles) == planner.after_warmup


def test_real_map_episode_compiles_nothing_after_warmup(scenarios_dir):
    # Seed 0's first cycles pick nothing on levels 2 and 3 and then, at t = 0.2 s, certify candidates there.
    planner = _run(_short("left_turn", 0, 3.0, map_kind="real", scenarios_dir=scenarios_dir))
    compiled = [(k, d["level"]) for k, (n, d) in enumerate(planner.cycles) if n]
    assert not compiled, f"real left turn: cycles (index, level) compiled after warmup: {compiled}"
    assert len(_compiles) == planner.after_warmup


def test_emergency_and_fallback_compile_nothing_after_warmup():
    planner = _run(_walled(6.0))
    emergency = [d for _, d in planner.cycles if d.get("emergency")]
    fallback = [d for _, d in planner.cycles if d.get("fallback")]
    assert emergency and fallback, "the walled episode must reach the emergency level and the fallback"
    compiled = [(k, d["level"], d.get("emergency")) for k, (n, d) in enumerate(planner.cycles) if n]
    assert not compiled, f"cycles (index, level, emergency) compiled after warmup: {compiled}"


def test_warmup_covers_every_obstacle_count_up_to_max_obstacles():
    view, episode = view_of("overtake", 12.0)
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])

    def ahead(m):     # m cars in the route lane, 30 m apart from 25 m ahead on
        return straight_prediction([lane_pose(episode.lanes, s0 + 25.0 + 30.0 * i) for i in range(m)], [5.0] * m)

    planner = FFStreamsPlanner()
    planner.warmup(view, ahead(1), max_obstacles=9)
    before = len(_compiles)
    for m in range(10):
        planner.plan(view, ahead(m))
    assert len(_compiles) == before, f"{len(_compiles) - before} compilations for 0..9 obstacles after warmup"


def test_obstacle_buckets_double_and_warmup_lists_each_bucket_a_count_up_to_the_maximum_falls_in():
    from ffjax.planner._reservation import RESERVATION_PIECES
    from ffjax.planner._warmup import obstacle_bucket, warm_shapes

    for count in range(300):
        bucket = obstacle_bucket(count)
        assert bucket >= max(count, 1) and bucket & (bucket - 1) == 0, (count, bucket)
        assert bucket == 4 or bucket < 2 * count, f"{count} obstacles padded to {bucket}: more than doubled"
    with pytest.raises(ValueError, match="count"):
        obstacle_bucket(-1)
    view, episode = view_of("overtake", 12.0)
    pred = straight_prediction([lane_pose(episode.lanes, 40.0)], [5.0])
    config = FFStreamsPlanner().config
    reserved = RESERVATION_PIECES if config.conflict_reservation and view.conflict_s is not None else 0
    for top in (0, 3, 9, 70):
        shapes = warm_shapes(config, view, pred, top)
        wanted = sorted({obstacle_bucket(m + (reserved if m else 0)) for m in range(top + 1)})
        assert [count for count, _ in shapes if count] == wanted, (top, shapes)
    # a dense recorded highway (70 obstacles in reach): 4 .. 128, not the 18 or more multiples of 4 of before
    assert len(warm_shapes(config, view, pred, 70)) == 6
