"""The paper report: both tables from stored rows, one code version and config per variant, never mixed;
the committed CSV is read in place; cells short of --n episodes show their n."""
from __future__ import annotations

import pytest
from test_results_store import _row

from ffjax.experiment import (
    ResultsStore,
    comparison_tables,
    export_results,
    load_rows,
    open_results,
    run_paper_report,
    select_variants,
)


def _rows() -> list[dict]:
    rows = []
    for seed in range(4):      # FFStreams++ CV: 3 of 4 left turns, 1 collision; overtaking 2 of 4 after waiting
        rows.append(_row(seed, map="real", scenario="left_turn", cycles=10, latency_mean_ms=20.0,
                         **({} if seed else dict(outcome="collision", success=0, opm_class="abnormal",
                                                 collided_with="obstacle 2"))))
        rows.append(_row(seed, map="real", scenario="overtake", cycles=30, latency_mean_ms=40.0,
                         opm_class="aggressive", waited_for_obstacle2=int(seed < 2), overtook=1))
    for seed in range(4):      # the baseline, two code versions: the one with more rows wins, never a mix
        rows.append(_row(seed, planner="baseline", map="real", scenario="left_turn", code_version="bbbbbbbbbbbb",
                         outcome="timeout", success=0, opm_class="abnormal"))
    rows.append(_row(0, planner="baseline", map="real", scenario="left_turn", code_version="aaaaaaaaaaaa"))
    return rows


def test_tables_count_each_variant_from_one_code_version():
    variants, notes = select_variants(_rows(), n=4)
    assert list(variants) == [("ffstreams", "cv", "real", "default"), ("baseline", "cv", "real", "default")]
    assert {r["code_version"] for r in variants[("baseline", "cv", "real", "default")]} == {"bbbbbbbbbbbb"}
    assert any("ignored" in line and "aaaaaaaaaaaa" in line and "1 rows" in line for line in notes)
    text, summary = comparison_tables(variants, n=4)
    assert summary["FFStreams++, CV|success_left_turn"] == 0.75
    assert summary["search baseline, CV|success_left_turn"] == 0.0
    assert summary["FFStreams++, CV|collisions"] == 1
    # cycle-weighted: (4 x 10 x 20 + 4 x 30 x 40) / 160 cycles = 35 ms, not the plain mean 30
    assert summary["FFStreams++, CV|mean_cycle_ms"] == pytest.approx(35.0)
    assert "| FFStreams++, CV | 75% (84%) | 100% (92%) | 50% (47%) | 1 / 8 | 35 |" in text
    # OPM: left turn 3 normal + 1 abnormal; overtaking all aggressive; the paper's class beside it
    assert "| FFStreams++, CV | 75% / 0% / 0% / 25% (normal) | 0% / 100% / 0% / 0% (normal/aggressive) |" in text


def test_a_cell_short_of_n_shows_its_n_and_seeds_beyond_n_are_left_out():
    variants, _ = select_variants(_rows(), n=3)
    _, summary = comparison_tables(variants, n=3)
    assert summary["FFStreams++, CV|success_left_turn"] == pytest.approx(2 / 3)
    text, _ = comparison_tables(select_variants(_rows(), n=6)[0], n=6)
    assert "75% (84%) (n=4)" in text


def test_the_committed_csv_is_read_in_place_and_kept_by_open_results(tmp_path, capsys):
    store = ResultsStore(tmp_path / "made" / "results.sqlite")
    for row in _rows():
        store.append(row)
    export_results(store, tmp_path / "made")
    store.close()
    committed = tmp_path / "paper"
    committed.mkdir()
    csv_text = (tmp_path / "made" / "episodes.csv").read_text()
    (committed / "episodes.csv").write_text(csv_text)
    assert len(load_rows(committed)) == len(_rows())
    assert not (committed / "results.sqlite").exists()                   # reading made no store
    summary = run_paper_report(["--results", str(committed), "--n", "4", "--markdown", str(tmp_path / "T.md")])
    assert summary["FFStreams++, CV|success_left_turn"] == 0.75
    assert "ignored: config" in (tmp_path / "T.md").read_text()
    # paper-tables opens the folder: the rows keep their keys (they count as done), the file stays in place
    reopened = open_results(committed)
    assert len(reopened.done()) == len(_rows()) and (committed / "episodes.csv").read_text() == csv_text
    assert not (committed / "episodes.csv.imported").exists()
    reopened.close()


def test_a_folder_without_rows_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(SystemExit):
        run_paper_report(["--results", str(tmp_path)])
    assert "no results.sqlite and no episodes.csv" in capsys.readouterr().err
