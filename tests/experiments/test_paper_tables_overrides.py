"""paper_tables' --set/--point and the runner's baseline overrides (no episode is run)."""
from __future__ import annotations

import pytest

from ffjax.experiment import baseline_config, paper_summary, parse_overrides, run_paper_tables


def test_parse_overrides_reads_json_then_strings():
    params = parse_overrides(["search.heuristic=route", "commit=false", "search.max_expansions=500",
                                           "num_modes=2"])
    assert params == {"search.heuristic": "route", "commit": False, "search.max_expansions": 500, "num_modes": 2}
    with pytest.raises(SystemExit, match="KEY=VALUE"):
        parse_overrides(["search.heuristic"])


def test_overrides_need_their_own_point(capsys):
    with pytest.raises(SystemExit):
        run_paper_tables(["--planner", "baseline", "--set", "search.heuristic=route", "--n", "1"])
    assert "--point" in capsys.readouterr().err


def test_baseline_config_reaches_the_nested_search_config():
    config = baseline_config({"search.heuristic": "route", "search.max_expansions": 40, "commit": False})
    assert (config.search.heuristic, config.search.max_expansions, config.commit) == ("route", 40, False)
    assert config.search.algorithm == "gbfs"                     # untouched fields keep their defaults
    with pytest.raises(ValueError, match="search"):
        baseline_config({"collision.margin": 1.0})
    with pytest.raises(ValueError, match="heuristic"):
        baseline_config({"search.heuristic": "euclid"})


def test_summary_separates_the_jerk_from_the_acceleration_classes():
    row = dict(scenario="straight", outcome="success", success="1", waited_for_obstacle2="", opm_class="abnormal",
               max_acc="1.0", max_dec="1.5", max_lat_acc="2.0", max_lon_jerk="25.0", max_lat_jerk="0.5")
    text, summary = paper_summary([row, dict(row, max_dec="9.0")], "baseline")
    assert summary["opm_abnormal_straight"] == 1.0
    assert summary["opm_no_jerk_normal_straight"] == 0.5 and summary["opm_no_jerk_abnormal_straight"] == 0.5
    assert "accelerations alone" in text
