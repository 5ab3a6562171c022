"""Each ablation variant runs one episode on the built-in map (inline, sharing compiled kernels)."""
from __future__ import annotations

import json

import pytest

import ablate
import runner


@pytest.mark.parametrize("variant", list(ablate.VARIANTS))
def test_variant_runs_one_episode(variant, tmp_path, jax_cache_dir):
    if ablate.VARIANTS[variant][0] == "qcnet" and (why := ablate.qcnet_available()):
        pytest.skip(f"no QCNet checkpoint: {why}")
    summary = ablate.main(["--scenarios", "straight", "--n", "1", "--variants", variant, "--map", "builtin",
                           "--executor", "inline", "--out", str(tmp_path), "--jax-cache", str(jax_cache_dir),
                           "--json", str(tmp_path / "summary.json")])
    rows = runner.ResultsCSV(tmp_path / "episodes.csv").rows
    assert len(rows) == 1 and rows[0]["point"] == variant and rows[0]["seed"] == "0"
    assert rows[0]["outcome"] in ("success", "collision", "offroad", "timeout")
    assert rows[0]["predictor"] == (ablate.VARIANTS[variant][0] or "cv")
    assert summary["n_" + variant + "_straight"] == 1
    assert json.loads((tmp_path / "summary.json").read_text())["failed_tasks"] == 0


def test_variants_without_overtake_never_plan_it():
    planner = runner.make_planner("ffstreams", {"streams_off": "overtake"})
    assert isinstance(planner, runner.StreamSubsetPlanner) and "overtake" not in planner.allowed


def test_stream_subset_restricts_every_level_and_the_emergency_level(monkeypatch):
    from ffjax.planner import FFStreamsPlanner
    seen = []
    monkeypatch.setattr(FFStreamsPlanner, "_level", lambda self, *a, only=None, **kw: seen.append(only) or [])
    planner = runner.StreamSubsetPlanner(runner.planner_config({}), "overtake+yield")
    planner._level(0, None, None, None, None, None, [], {})                              # a normal level
    planner._level(0, None, None, None, None, None, [], {}, only=("yield", "stop"))      # the emergency level
    planner._level(0, None, None, None, None, None, [], {}, only=("yield",))
    assert seen == [("follow", "left", "right", "stop"), ("stop",), ("<none>",)]
