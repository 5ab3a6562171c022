"""paper_tables' --set/--point and the runner's baseline overrides (no episode is run)."""
from __future__ import annotations

import pytest

import paper_tables
import runner


def test_parse_overrides_reads_json_then_strings():
    params = paper_tables.parse_overrides(["search.heuristic=route", "commit=false", "search.max_expansions=500",
                                           "num_modes=2"])
    assert params == {"search.heuristic": "route", "commit": False, "search.max_expansions": 500, "num_modes": 2}
    with pytest.raises(SystemExit, match="KEY=VALUE"):
        paper_tables.parse_overrides(["search.heuristic"])


def test_overrides_need_their_own_point(capsys):
    with pytest.raises(SystemExit):
        paper_tables.main(["--planner", "baseline", "--set", "search.heuristic=route", "--n", "1"])
    assert "--point" in capsys.readouterr().err


def test_baseline_config_reaches_the_nested_search_config():
    config = runner.baseline_config({"search.heuristic": "route", "search.max_expansions": 40, "commit": False})
    assert (config.search.heuristic, config.search.max_expansions, config.commit) == ("route", 40, False)
    assert config.search.algorithm == "gbfs"                     # untouched fields keep their defaults
    with pytest.raises(ValueError, match="search"):
        runner.baseline_config({"collision.margin": 1.0})
    with pytest.raises(ValueError, match="heuristic"):
        runner.baseline_config({"search.heuristic": "euclid"})
