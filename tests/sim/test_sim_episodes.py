"""Closed-loop episodes: every scenario type on both maps, determinism, a planted collision, resuming."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.planner import FFStreamsPlanner
from ffjax.predict import ConstantVelocityPredictor, Prediction
from ffjax.sim import make_episode, run_episode
from ffjax.world import SETUP_NAMES, ObstacleTrack, paper_setup, project

VOLATILE = ("latency_ms", "prediction_ms")


@pytest.fixture(scope="module")
def planner():
    return FFStreamsPlanner()


def _stable(log):
    return [{k: v for k, v in row.items() if k not in VOLATILE} for row in log]


@pytest.mark.parametrize("name", SETUP_NAMES)
def test_episode_runs_to_an_outcome_deterministically(planner, name, scenarios_dir):
    for map_kind in ("builtin", "real"):
        setup = paper_setup(name, map_kind=map_kind, scenarios_dir=scenarios_dir)
        first = run_episode(make_episode(setup, 3), planner, ConstantVelocityPredictor())
        again = run_episode(make_episode(setup, 3), planner, ConstantVelocityPredictor())
        assert first.outcome in ("success", "collision", "offroad", "timeout")
        assert _stable(first.log) == _stable(again.log)
        assert first.metrics["opm_class"] and first.metrics["cycles"] == len(first.log)


class _Blind:
    """A predictor that sees nothing (every obstacle far away)."""

    def predict(self, history, map_features, *, dt, num_steps):
        return Prediction.empty(dt * np.arange(num_steps))


def test_planted_collision_is_detected(planner):
    setup = paper_setup("overtake")
    episode = make_episode(setup, 0)
    s0 = float(project(episode.lanes.path, *setup.ego_start[:2])[0])
    t = episode.tracks[0].t
    x, y, theta, _, _ = episode.lanes.path.interpolate(np.full(len(t), s0 + 25.0))
    wall = ObstacleTrack(99, t, x, y, theta, np.zeros(len(t)), np.zeros(len(t)), 4.5, 2.0)
    planted = type(episode)(setup=episode.setup, seed=0, ego_speed=episode.ego_speed, lanes=episode.lanes,
                            tracks=[wall], names=["planted"], conflict_s=None, v_desired=episode.v_desired)
    result = run_episode(planted, planner, _Blind())
    assert result.outcome == "collision"
    assert result.metrics["collided_with"] == "planted"
    assert result.time < 5.0


def test_interrupted_run_resumes_without_duplicates(tmp_path, monkeypatch):
    from ffjax.experiment import ResultsStore, Workspace, run_paper_tables

    calls = []
    real = Workspace.run_row

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(Workspace, "run_row", counting)
    out = tmp_path / "paper"
    argv = ["--n", "2", "--scenarios", "straight", "--map", "builtin", "--out", str(out)]
    run_paper_tables(argv[:1] + ["1"] + argv[2:])          # "interrupted" after one episode
    with open(out / "episodes.csv", "a") as f:              # a half-written line in the CSV export is
        f.write("ffstreams,cv,builtin,straight,default,1,succ")   # never read: the store holds the rows
    run_paper_tables(argv)
    rows = ResultsStore(out / "results.sqlite").rows
    assert sorted(int(r["seed"]) for r in rows) == [0, 1]
    assert len(calls) == 2                                 # seed 0 was not rerun
    assert (out / "episodes.csv").read_text().count("\n") == 3      # header + 2 whole rows, exported anew


@pytest.mark.parametrize("offset", [-1.5, 0.0, 2.0])
def test_the_start_follows_the_lane_line_through_it(offset):
    """On a circular lane of radius R (counter-clockwise) the line at offset l (left positive) has the
    circle's heading and curvature 1 / (R − l): the closed form, not the path's own interpolation."""
    from ffjax.sim._episode import _start_heading
    from ffjax.world import reference_path_from_polyline

    radius = 40.0
    phi = np.linspace(0.0, 1.5, 400)
    path = reference_path_from_polyline(np.stack([radius * np.sin(phi), radius * (1 - np.cos(phi))], 1))
    at = 0.6                                                   # rad along the arc, far from both ends
    point = np.array([radius * np.sin(at), radius * (1 - np.cos(at))])
    normal = np.array([-np.sin(at), np.cos(at)])               # left of the heading (towards the centre)
    yaw, kappa = _start_heading(path, *(point + offset * normal))
    assert yaw == pytest.approx(at, abs=2e-3)
    assert kappa == pytest.approx(1.0 / (radius - offset), rel=2e-2)


@pytest.mark.parametrize("name", ["left_turn", "overtake"])
def test_the_episode_starts_along_its_lane(name, scenarios_dir):
    """The paper's start yaw is a rounded value (1.1° off the real intersection lane): the ego starts along
    the route's path instead, so the plan has no lateral speed to correct at t = 0."""
    import dataclasses

    setup = paper_setup(name, map_kind="real", scenarios_dir=scenarios_dir)
    one_cycle = dataclasses.replace(setup, time_limit=0.2)        # only the first logged state is read
    episode = make_episode(one_cycle, 5)
    result = run_episode(episode, FFStreamsPlanner(), ConstantVelocityPredictor(), warmup=False)
    s0 = float(project(episode.lanes.path, *setup.ego_start[:2])[0])
    _, _, theta, kappa, _ = episode.lanes.path.interpolate(np.array(s0))
    first = result.log[0]
    assert first["ego_yaw"] == pytest.approx(float(theta), abs=1e-9)
    assert first["ego_kappa"] == pytest.approx(float(kappa), abs=1e-4)
    assert abs(first["ego_yaw"] - setup.ego_start[2]) > 5e-3      # the rounded yaw is not what it starts with
