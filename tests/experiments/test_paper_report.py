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


def _driving_rows() -> list[dict]:
    """FFStreams++ rows with the driving columns (left turns; wait-then-overtake), baseline rows of an older run
    without them."""
    rows = []
    for seed, (hard, switches, worst, p95, dec) in enumerate([(1, 1, 50.0, 20.0, 5.0), (0, 2, 80.0, 30.0, 1.0),
                                                             (0, 3, 200.0, 40.0, 2.0), (0, 10, 30.0, 90.0, 3.0)]):
        common = dict(map="real", hard_braking=hard, decision_switches=switches, latency_max_ms=worst,
                      latency_p95_ms=p95, max_dec=dec, emergency_cycles=0)
        rows.append(_row(seed, scenario="left_turn", **common))
        rows.append(_row(seed, scenario="overtake_wait", waited_for_obstacle2=int(seed != 0), overtook=1, **common))
        rows.append(_row(seed, planner="baseline", map="real", scenario="left_turn"))     # no driving columns
    return rows


def test_the_driving_table_lists_braking_switches_maxima_and_latency_per_variant_and_set_up():
    variants, _ = select_variants(_driving_rows(), n=4)
    text, summary = comparison_tables(variants, n=4)
    label = "FFStreams++, CV"
    assert summary[f"{label}|hard_braking_share_left_turn"] == 0.25
    assert summary[f"{label}|median_decision_switches_left_turn"] == 2.5          # of 1, 2, 3, 10
    assert summary[f"{label}|latency_max_ms_left_turn"] == 200.0                   # the worst cycle of all
    assert summary[f"{label}|median_latency_p95_ms_left_turn"] == 35.0             # median of 20, 30, 40, 90
    assert summary[f"{label}|median_max_dec_left_turn"] == 2.5
    # OPM shares (all "normal" in _row), hard braking, switches, dec, lon / lat jerk, latency max, p95
    assert "| FFStreams++, CV | left turn | 100% / 0% / 0% / 0% | 25% | 2.5 | 2.50 | 0.40 | 0.30 | 200 | 35 |" in text
    # the older baseline rows lack the columns: "—", never a made-up 0
    assert "| search baseline, CV | left turn | 100% / 0% / 0% / 0% | — | — | 0.80 | 0.40 | 0.30 | — | 60 |" in text
    assert "search baseline, CV|hard_braking_share_left_turn" not in summary
    # the wait-then-overtake set-up has its own success and after-waiting columns
    assert "overtaking, neighbour behind after waiting" in text.splitlines()[2]
    assert summary[f"{label}|after_waiting_overtake_wait"] == 0.75
    assert summary[f"{label}|success_overtake_wait"] == 1.0


def test_rows_of_an_older_csv_without_the_driving_columns_load_and_render(tmp_path):
    import csv

    from ffjax.experiment import RESULT_FIELDS
    driving = ("latency_max_ms", "hard_braking", "emergency_cycles", "decision_switches")
    old_fields = [f for f in RESULT_FIELDS if f not in driving]
    folder = tmp_path / "old"
    folder.mkdir()
    with open(folder / "episodes.csv", "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(old_fields)
        writer.writerows([[_row(seed, map="real", scenario="left_turn")[k] for k in old_fields] for seed in range(3)])
    summary = run_paper_report(["--results", str(folder), "--n", "3", "--markdown", str(tmp_path / "T.md")])
    assert summary["FFStreams++, CV|success_left_turn"] == 1.0
    assert "FFStreams++, CV|hard_braking_share_left_turn" not in summary
    assert "| FFStreams++, CV | left turn | 100% / 0% / 0% / 0% | — | — | 0.80 | 0.40 | 0.30 | — | 60 |" \
        in (tmp_path / "T.md").read_text()


def test_the_text_tables_cover_the_variant_set_up_and_the_median_p95():
    from ffjax.experiment import paper_summary
    rows = [r for r in _driving_rows() if r["planner"] == "ffstreams"]
    text, summary = paper_summary(rows, "ffstreams")
    assert summary["success_rate_overtake_wait"] == 1.0 and summary["overtake_wait_after_waiting_share"] == 0.75
    assert summary["median_latency_p95_ms_left_turn"] == 35.0 and summary["latency_max_ms_overtake_wait"] == 200.0
    assert summary["hard_braking_share_overtake_wait"] == 0.25
    assert any(line.startswith("overtake_wait") and line.split()[-2:] == ["200", "35"] for line in text.splitlines())
