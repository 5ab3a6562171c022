"""The soak: its plan check catches a non-finite trajectory (fast, a stand-in planner), and a short soak
through the local executor runs every set-up on both maps without an exception, a NaN or a non-finite plan
(slow: it compiles the planner in two workers)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ffjax.experiment import NonFinitePlanError, ResultsStore, run_soak, soak_tasks
from ffjax.experiment._soak import FiniteCheckedPlanner
from ffjax.interface import Decision, Plan, PlannedTrajectory


class _View:
    time = 1.0


class _Stub:
    """A planner returning a fixed trajectory; ``timing`` and ``reset`` reach it through the wrapper."""

    timing = "timing"

    def __init__(self, **fields):
        arrays = {f: np.zeros(4) for f in ("t", "x", "y", "yaw", "v", "a", "kappa")}
        arrays.update({f: np.full(4, np.nan) for f in ("s", "ds", "dds", "l", "dl", "ddl")})   # not provided
        arrays.update(fields)
        self.trajectory = PlannedTrajectory(**arrays)
        self.resets = 0

    def plan(self, view, prediction):
        return Plan([], self.trajectory, Decision.FALLBACK)

    def reset(self):
        self.resets += 1


def test_the_plan_check_names_the_non_finite_fields():
    ok = FiniteCheckedPlanner(_Stub())
    assert ok.plan(_View(), None).trajectory is ok.planner.trajectory
    ok.reset()
    assert ok.timing == "timing" and ok.planner.resets == 1
    for fields, bad in (({"x": np.array([0.0, np.nan, 0.0, 0.0])}, "'x'"), ({"v": np.full(4, np.inf)}, "'v'"),
                        ({"l": np.array([0.0, 0.0, np.nan, 0.0])}, "'l'")):   # a Frenet field half given
        with pytest.raises(NonFinitePlanError, match=bad):
            FiniteCheckedPlanner(_Stub(**fields)).plan(_View(), None)


def test_soak_tasks_cycle_through_set_ups_and_maps():
    tasks = soak_tasks(12, seed_start=1000)
    assert [t.seed for t in tasks] == list(range(1000, 1012))
    assert {(t.scenario, t.map) for t in tasks[:6]} == {(s, m) for s in ("left_turn", "straight", "overtake")
                                                       for m in ("builtin", "real")}
    assert all(t.planner == "ffstreams" and t.predictor == "cv" and t.point == "soak" for t in tasks)


@pytest.mark.slow
def test_a_short_soak_runs_clean(tmp_path, jax_cache_dir, scenarios_dir):
    # Half the episodes are on the real maps: the shared scenarios (skipped, like every data test, without them).
    summary = run_soak(["--episodes", "6", "--workers", "2", "--out", str(tmp_path), "--jax-cache",
                        str(jax_cache_dir), "--json", str(tmp_path / "soak.json"), "--scenarios-dir",
                        str(scenarios_dir)])
    assert summary["exceptions"] == summary["nonfinite_plans"] == summary["bad_rows"] == 0
    assert summary["stored"] == 6 and json.loads((tmp_path / "soak.json").read_text())["episodes"] == 6
    rows = ResultsStore(tmp_path / "results.sqlite").rows
    assert sorted(r["seed"] for r in rows) == list(range(1000, 1006))
    assert {r["map"] for r in rows} == {"builtin", "real"}
