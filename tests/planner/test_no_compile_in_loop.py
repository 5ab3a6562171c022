"""No compilation inside a real-map episode that reaches the emergency level and the fallback (issue 18).

``test_no_recompile.py`` covers the built-in maps and the real left turn's ordinary cycles; here the real
left turn and the real overtake are walled off across the ego's lanes just ahead, so that the cycles go
through every level, the emergency level (its ``sampling`` differs only in ``a_max``, a traced field: it
shares the first level's kernels) and the fallback (numpy only). A listener on JAX's backend-compile event
counts compilations after ``warmup``; the episodes are cut to a few seconds.
"""
from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from ffjax.planner import FFStreamsPlanner
from ffjax.predict import ConstantVelocityPredictor
from ffjax.sim import make_episode, run_episode
from ffjax.world import ObstacleTrack, paper_setup, project

# A new executable outside the in-memory caches: compiled, or loaded from the persistent compilation cache
# (the test session shares one, tests/conftest.py; a load there would be a compile in a user's loop).
_COMPILE_EVENTS = ("/jax/core/compile/backend_compile_duration", "/jax/compilation_cache/cache_retrieval_time_sec")
_compiles: list[float] = []


def _on_event(event: str, duration: float, **kwargs) -> None:
    if event in _COMPILE_EVENTS:
        _compiles.append(duration)


jax.monitoring.register_event_duration_secs_listener(_on_event)


class _Counting(FFStreamsPlanner):
    """Records per cycle after warm-up the compilations it triggered, with the cycle's diagnostics."""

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


def _walled(name: str, scenarios_dir, ahead: float, time_limit: float):
    """Episode 0 of the real-map set-up ``name``, cut to ``time_limit`` s, with a standing car across the
    route lane and its left neighbour (where there is one) ``ahead`` m along the route from the ego."""
    setup = paper_setup(name, map_kind="real", scenarios_dir=scenarios_dir)
    episode = make_episode(dataclasses.replace(setup, time_limit=time_limit), 0)
    lanes = episode.lanes
    s0 = float(project(lanes.path, *setup.ego_start[:2])[0])
    t = episode.tracks[0].t
    walls = []
    for j, lane in enumerate(p for p in (lanes.path, lanes.left) if p is not None):
        s_lane = float(project(lane, *lanes.path.interpolate(s0 + ahead)[:2])[0])
        x, y, th, _, _ = lane.interpolate(np.full(len(t), s_lane))
        walls.append(ObstacleTrack(90 + j, t, x, y, th, np.zeros(len(t)), np.zeros(len(t)), 4.5, 2.0))
    return dataclasses.replace(episode, tracks=walls + episode.tracks,
                               names=[f"wall{j}" for j in range(len(walls))] + episode.names)


@pytest.mark.parametrize("name, ahead", [("left_turn", 15.0), ("overtake", 22.0)])
def test_real_map_emergency_and_fallback_compile_nothing_after_warmup(name, ahead, scenarios_dir):
    planner = _Counting()
    run_episode(_walled(name, scenarios_dir, ahead, 3.0), planner, ConstantVelocityPredictor())
    assert planner.after_warmup is not None, "run_episode did not call warmup"
    diagnostics = [d for _, d in planner.cycles]
    assert any(d["emergency"] for d in diagnostics) and any(d["fallback"] for d in diagnostics), \
        f"{name}: the walled episode must reach the emergency level and the fallback"
    compiled = [(k, d["level"], d["emergency"], d["fallback"]) for k, (n, d) in enumerate(planner.cycles) if n]
    assert not compiled, f"{name}: cycles (index, level, emergency, fallback) compiled after warmup: {compiled}"
    assert len(_compiles) == planner.after_warmup
