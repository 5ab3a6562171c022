"""Starts that the nominal levels used to refuse: braking harder than a_max (right after a fallback) and a
start on its corridor's edge drifting outward. Both had no feasible candidate, so the planner braked on."""
from __future__ import annotations

import dataclasses

import numpy as np
from scenes import straight_prediction, view_of

from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.planner._scene import START_RETURN_ACC, START_SLACK, analyse_scene
from ffjax.world import CartesianState, project


def _open_road(v0: float, a0: float = 0.0, l0: float = 0.0, heading: float = 0.0, setup: str = "overtake"):
    """The built-in map of ``setup`` with nothing on it; the ego at its start moved to offset ``l0`` (m), with
    acceleration ``a0`` and its heading ``heading`` rad off the lane's."""
    view, episode = view_of(setup, v0)
    path = episode.lanes.path
    s0 = float(project(path, view.ego.x, view.ego.y)[0])
    x, y, theta, _, _ = path.interpolate(s0)
    ego = CartesianState(float(x - l0 * np.sin(theta)), float(y + l0 * np.cos(theta)), float(theta + heading),
                         v0, a0, 0.0)
    return dataclasses.replace(view, ego=ego)


def test_a_re_plan_from_the_fallbacks_braking_releases_it_without_the_emergency_level():
    view = _open_road(10.0, a0=-5.0)
    plan = FFStreamsPlanner().plan(view, straight_prediction([], []))
    assert not plan.is_fallback and not plan.diagnostics["emergency"]
    a = np.asarray(plan.trajectory.a)
    assert abs(a[0] + 5.0) < 1e-3                               # continuous at the seam
    t = np.asarray(plan.trajectory.t)
    assert np.all(np.abs(a) <= 2.0 + 3.0 * np.clip(1.0 - t / 1.0, 0.0, 1.0) + 1e-3)
    assert np.all(np.abs(a[t >= 1.0]) <= 2.0 + 1e-3)


def test_without_the_release_the_same_start_has_no_nominal_plan():
    config = PlannerConfig()
    config = dataclasses.replace(config, sampling=dataclasses.replace(config.sampling, a_release_time=0.0))
    plan = FFStreamsPlanner(config).plan(_open_road(10.0, a0=-5.0), straight_prediction([], []))
    assert plan.is_fallback or plan.diagnostics["emergency"]


def test_a_start_on_the_corridor_edge_drifting_outward_gets_room_for_its_drift():
    # The go-straight approach: a single lane, both edges bound the corridor.
    config = PlannerConfig()
    inside = analyse_scene(_open_road(8.0, setup="straight"), straight_prediction([], []), config)
    edge = inside.corridor[1]
    assert np.isfinite(edge) and np.isfinite(inside.corridor[0])
    view = _open_road(8.0, l0=edge, heading=0.04, setup="straight")     # l̇ = v·sin(0.04) ≈ 0.32 m/s outward
    scene = analyse_scene(view, straight_prediction([], []), config)
    dl0 = float(scene.start.dl)
    assert dl0 > 0.25
    assert np.isclose(scene.corridor[1], float(scene.start.l) + START_SLACK + dl0 ** 2 / (2 * START_RETURN_ACC))
    assert scene.corridor[0] == inside.corridor[0]
    plan = FFStreamsPlanner(config).plan(view, straight_prediction([], []))
    assert not plan.is_fallback and not plan.diagnostics["emergency"]
    assert np.asarray(plan.trajectory.l).max() <= scene.corridor[1] + 1e-3
