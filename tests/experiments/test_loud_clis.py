"""The commands fail loudly (issue 15, "CLIs that fail loudly" and "results that lie"), each finding
reproduced: bad counts are argparse errors naming the range; an unknown override key lists the valid keys;
a bad value is the config's own error, reported once before any task runs; a sweep whose tasks all fail
exits non-zero with the first error and prints no ``nan%`` table; one ``--point`` under two ``--set``
configurations runs both. Only the last one runs episodes (2 of them, inline)."""
from __future__ import annotations

import pytest

import ffjax.experiment as experiment
from ffjax.experiment import ResultsStore, Workspace, run_ablations, run_paper_tables, run_soak, run_sweep
from ffjax.experiment._cli import main as ffjax_main


def _exit(capsys, fn, argv) -> tuple[int | str, str]:
    with pytest.raises(SystemExit) as raised:
        fn(argv)
    captured = capsys.readouterr()
    return raised.value.code, captured.out + captured.err


@pytest.mark.parametrize("fn, argv, allowed", [
    (run_paper_tables, ["--n", "0"], ">= 1"), (run_paper_tables, ["--n", "-1"], ">= 1"),
    (run_paper_tables, ["--n", "many"], ">= 1"), (run_sweep, ["--n", "0"], ">= 1"),
    (run_sweep, ["--workers", "0"], ">= 1"), (run_sweep, ["--retries", "-1"], ">= 0"),
    (run_sweep, ["--threads", "0"], ">= 1"), (run_ablations, ["--n", "0"], ">= 1"),
    (run_ablations, ["--workers", "-2"], ">= 1"), (run_soak, ["--episodes", "0"], ">= 1"),
    (run_soak, ["--seed-start", "-1"], ">= 0")])
def test_bad_counts_are_argparse_errors_naming_the_range(capsys, tmp_path, fn, argv, allowed):
    code, text = _exit(capsys, fn, argv + ["--out", str(tmp_path)])
    assert code == 2 and allowed in text and argv[0] in text
    assert not (tmp_path / "results.sqlite").exists()          # nothing ran


def test_unknown_set_key_lists_the_valid_keys(capsys, tmp_path):
    code, text = _exit(capsys, run_paper_tables, ["--set", "sampling.w_jerkk=0.2", "--point", "p", "--n", "1",
                                                  "--out", str(tmp_path)])
    assert code == 2 and "sampling.w_jerkk" in text
    assert "valid keys" in text and "sampling.w_jerk," in text and "horizon" in text
    assert "TypeError" not in text
    code, text = _exit(capsys, run_paper_tables, ["--planner", "baseline", "--set", "nosuch=1", "--point", "p",
                                                  "--n", "1", "--out", str(tmp_path)])
    assert code == 2 and "nosuch" in text and "search.heuristic" in text


@pytest.mark.parametrize("param, says", [("horizon=abc", "horizon: expected a number"),
                                         ("nosuch=1", "valid keys"), ("sampling.w_jerk=abc", "sampling.w_jerk"),
                                         ("horizon=3.1", "horizon"), ("max_level=9", "max_level")])
def test_sweep_with_a_bad_param_exits_2_before_any_task(capsys, tmp_path, monkeypatch, param, says):
    def never(*args, **kwargs):
        raise AssertionError("a task ran")

    monkeypatch.setattr(Workspace, "run_row", never)
    code, text = _exit(capsys, run_sweep, ["--param", param, "--n", "1", "--executor", "inline", "--map", "builtin",
                                           "--out", str(tmp_path), "--jax-cache", "none"])
    assert code == 2 and says in text and "--param" in text
    assert text.count("error:") == 1                              # reported once, not per task
    assert "nan%" not in text


def test_sweep_whose_tasks_all_fail_exits_nonzero_with_the_first_error(capsys, tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ValueError("config: num_modes must be >= 1, got 0")  # what a bad value fails with inside a task

    monkeypatch.setattr(Workspace, "run_row", broken)
    code, text = _exit(capsys, run_sweep, ["--param", "sampling.w_jerk=0.1,0.2", "--n", "2", "--retries", "0",
                                           "--executor", "inline", "--map", "builtin", "--out", str(tmp_path),
                                           "--jax-cache", "none", "--no-plots"])
    assert code != 0 and "all 4 tasks failed" in str(code)
    assert "num_modes must be >= 1" in str(code)
    assert "nan" not in text and "%" not in text                  # no table of nothing
    assert ResultsStore(tmp_path / "results.sqlite").rows == []


def test_sweep_with_some_failed_tasks_prints_the_rest_and_exits_nonzero(capsys, tmp_path, monkeypatch):
    def half(self, planner, predictor, map_kind, scenario, seed, *, point, params, scenarios_dir):
        if seed == 1:
            raise RuntimeError("seed 1 breaks")
        hash_, version, _ = experiment.row_provenance(planner, predictor, map_kind, params)
        return dict(planner=planner, predictor=predictor, map=map_kind, scenario=scenario, point=point, seed=seed,
                    config_hash=hash_, code_version=version, outcome="success", success=1, time=10.0,
                    opm_class="normal", max_acc=1.0, max_dec=1.0, max_lat_acc=1.0, max_lon_jerk=1.0,
                    max_lat_jerk=1.0, jerk_integral=1.0, cycles=50, latency_mean_ms=1.0, latency_p95_ms=1.0,
                    fallback_cycles=0, max_level=1, ego_speed=10.0)

    monkeypatch.setattr(Workspace, "run_row", half)
    code, text = _exit(capsys, run_sweep, ["--param", "sampling.w_jerk=0.1", "--n", "2", "--retries", "0",
                                           "--executor", "inline", "--map", "builtin", "--out", str(tmp_path),
                                           "--jax-cache", "none", "--no-plots"])
    assert "1 of 2 tasks failed" in str(code) and "seed 1 breaks" in str(code)
    assert "sampling.w_jerk=0.1    1" in text                     # the table counts the one row written
    assert "incomplete (fewer than 2)" in text and "code versions" in text
    assert (tmp_path / "episodes.csv").read_text().count("\n") == 2     # the export: header + 1 row


def test_ffjax_command_exit_codes(capsys, tmp_path):
    assert ffjax_main(["nosuch"]) == 2
    with pytest.raises(SystemExit) as raised:
        ffjax_main(["soak", "--workers", "0"])
    assert raised.value.code == 2 and "--workers" in capsys.readouterr().err


def test_one_point_under_two_set_configurations_runs_both(tmp_path, capsys, jax_cache_dir):
    experiment.use_jax_cache(str(jax_cache_dir))
    common = ["--n", "1", "--scenarios", "straight", "--map", "builtin", "--out", str(tmp_path), "--point", "p"]
    run_paper_tables(common + ["--set", "sampling.w_jerk=0.2"])
    first = capsys.readouterr().out
    run_paper_tables(common + ["--set", "sampling.w_jerk=0.5"])
    second = capsys.readouterr().out
    rows = ResultsStore(tmp_path / "results.sqlite").rows
    assert len(rows) == 2 and len({r["config_hash"] for r in rows}) == 2     # the second ran its own episode
    for text in (first, second):
        assert "n per scenario: straight 1" in text and "configs: " in text
        assert text.split("configs: ")[1].split()[0] in {r["config_hash"] for r in rows}
    assert first.split("configs: ")[1].split()[0] != second.split("configs: ")[1].split()[0]
    run_paper_tables(common + ["--set", "sampling.w_jerk=0.5"])              # the same config again: nothing new
    assert len(ResultsStore(tmp_path / "results.sqlite").rows) == 2


def test_an_old_episodes_csv_is_imported_once_with_its_bad_lines_reported(tmp_path, capsys):
    from test_results_store import _legacy_lines, _write_csv
    lines = _legacy_lines(range(3))
    lines[2] = lines[2][:4] + lines[2][5:] + [""]                  # seed 1: column-shifted
    lines[3][lines[0].index("seed")] = "2.5"                        # seed 2: not an integer
    _write_csv(tmp_path / "episodes.csv", lines)
    store = experiment.open_results(tmp_path)
    text = capsys.readouterr().out
    assert "imported 1 rows, skipped 2" in text and "episodes.csv:3" in text and "episodes.csv:4" in text
    assert [r["seed"] for r in store.rows] == [0] and store.rows[0]["code_version"] == experiment.UNKNOWN
    assert (tmp_path / "episodes.csv.imported").exists()
    assert (tmp_path / "episodes.csv").read_text().count("\n") == 2   # the export: header + the good row
    store.close()
    assert len(experiment.open_results(tmp_path).rows) == 1 and capsys.readouterr().out == ""   # only once


def test_zero_modes_is_refused_before_any_task():
    """``collision.num_modes=0`` used to fail inside every task (three retries each) and print nan%."""
    from ffjax.experiment import planner_config

    with pytest.raises(ValueError, match=r"collision\.num_modes must be >= 1"):
        planner_config({"collision.num_modes": 0})
