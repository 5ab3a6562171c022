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
