"""Each ablation variant runs one episode on the built-in map (inline, sharing compiled kernels)."""
from __future__ import annotations

import json

import pytest

from ffjax.experiment import (
    ABLATION_VARIANTS,
    ResultsStore,
    make_planner,
    planner_config,
    qcnet_available,
    run_ablations,
)


@pytest.mark.parametrize("variant", list(ABLATION_VARIANTS))
def test_variant_runs_one_episode(variant, tmp_path, jax_cache_dir):
    if ABLATION_VARIANTS[variant][0] == "qcnet" and (why := qcnet_available()):
        pytest.skip(f"no QCNet checkpoint: {why}")
    summary = run_ablations(["--scenarios", "straight", "--n", "1", "--variants", variant, "--map", "builtin",
                           "--executor", "inline", "--out", str(tmp_path), "--jax-cache", str(jax_cache_dir),
                           "--json", str(tmp_path / "summary.json")])
    rows = ResultsStore(tmp_path / "results.sqlite").rows
    assert len(rows) == 1 and rows[0]["point"] == variant and rows[0]["seed"] == 0
    assert rows[0]["outcome"] in ("success", "collision", "offroad", "timeout")
    assert rows[0]["predictor"] == (ABLATION_VARIANTS[variant][0] or "cv")
    assert summary["n_" + variant + "_straight"] == 1
    assert json.loads((tmp_path / "summary.json").read_text())["failed_tasks"] == 0


def test_variants_without_overtake_never_plan_it():
    planner = make_planner("ffstreams", {"streams_off": "overtake"})
    assert "overtake" not in planner.config.streams and "yield" in planner.config.streams
    both = planner_config({"streams_off": "overtake+yield"})
    assert both.streams == ("follow", "left", "right", "stop")
    with pytest.raises(ValueError, match="streams_off"):
        planner_config({"streams_off": "teleport"})
