"""The paper's comparison from stored rows: both tables, every planner / predictor / variant side by side.

    ffjax paper-report [--results results/paper] [--n 100] [--markdown results/paper/TABLES.md] [--json PATH]

Reads the rows of ``<results>/results.sqlite`` when it exists, else of ``<results>/episodes.csv`` (the
committed export; it is read, never moved or rewritten). A *variant* is one (planner, predictor, map,
point), e.g. FFStreams++ with QCNet and ``point=no_reservation``. A table never mixes code versions or
configs: a variant's cells come from one (config hash, code version) pair, the one with the most rows; rows
of its other pairs are named under the tables as ignored. A cell with fewer than ``--n`` episodes (seeds
0..n-1) shows its n.

Table 1 is the paper's success table (success per set-up next to the paper's number, collisions, the
"overtaking after waiting" share, mean cycle time weighted by cycles); table 2 the OPM comfort classes per
set-up (share normal or better / aggressive / extremely aggressive / abnormal) next to the class the paper
reports; table 3 how each variant drove each set-up: the OPM shares again, the share of episodes with a
fallback or emergency braking, the median decision switches, the medians of the episodes' maximum
deceleration and longitudinal / lateral jerk, the worst cycle latency of all episodes and the median of the
episodes' 95th-percentile latency (``driving_metrics``). Rows of older runs that lack a column show "—" there.
Set-ups beyond the paper's (``overtake_wait``) get their own columns when rows of them are stored.
"""
from __future__ import annotations

import argparse
import math
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

from ffjax.sim import OPM_CLASSES
from ffjax.world import ALL_SETUP_NAMES, WAITING_SETUP_NAMES

from ._args import int_at_least
from ._driving import driving_metrics, fmt
from ._outputs import EXPORT_NAME, STORE_NAME, write_json
from ._results import ResultsStore
from ._rows import default_results_dir
from ._tables import PAPER

__all__ = ["PAPER_OPM", "load_rows", "comparison_tables", "run_paper_report"]

#: The comfort class the paper reports (FFStreams++: "Normal Driver" at the intersection, normal/aggressive on
#: the highway; the search-based planner: "aggressive driver").
PAPER_OPM = {"ffstreams": {"left_turn": "normal", "straight": "normal", "overtake": "normal/aggressive"},
             "baseline": {"left_turn": "aggressive", "straight": "aggressive", "overtake": "aggressive"}}
PLANNER_LABEL = {"ffstreams": "FFStreams++", "baseline": "search baseline"}
PREDICTOR_LABEL = {"cv": "CV", "ca": "CA", "gt": "ground truth", "qcnet": "QCNet"}
SCENARIO_LABEL = {"left_turn": "left turn", "straight": "straight", "overtake": "overtaking",
                  "overtake_wait": "overtaking, neighbour behind"}
_VARIANT_KEY = ("planner", "predictor", "map", "point")


def load_rows(results: Path | str) -> list[dict]:
    """Every valid row of a results folder: its ``results.sqlite``, else its ``episodes.csv`` (imported into a
    temporary store, so the rows are validated exactly as the store validates them; the CSV is not touched).

    Raises:
        FileNotFoundError: the folder holds neither file.
    """
    results = Path(results)
    if (results / STORE_NAME).exists():
        with ResultsStore(results / STORE_NAME) as store:
            return list(store.rows)
    if not (results / EXPORT_NAME).exists():
        raise FileNotFoundError(f"{results}: no {STORE_NAME} and no {EXPORT_NAME} (run paper-tables --out {results})")
    with tempfile.TemporaryDirectory() as tmp, ResultsStore(Path(tmp) / STORE_NAME) as store:
        report = store.import_csv(results / EXPORT_NAME)
        if report.problems:
            print(f"note: {report}")
        return list(store.rows)


def _variant_label(planner: str, predictor: str, map_kind: str, point: str) -> str:
    label = f"{PLANNER_LABEL.get(planner, planner)}, {PREDICTOR_LABEL.get(predictor, predictor)}"
    return label + ("" if point == "default" else f", {point}") + ("" if map_kind == "real" else f" ({map_kind})")


def _order(variant: tuple) -> tuple:
    planner, predictor, map_kind, point = variant
    return (list(PLANNER_LABEL).index(planner) if planner in PLANNER_LABEL else 9, map_kind != "real",
            point != "default", point, predictor != "cv", predictor)


def select_variants(rows: list[dict], n: int | None = None) -> tuple[dict, list[str]]:
    """Rows per variant (one config hash and code version each, see the module doc) and notes on what was left
    out. ``n``: keep seeds 0..n-1 only."""
    groups: dict = defaultdict(lambda: defaultdict(list))
    for row in rows:
        if n is not None and int(row["seed"]) >= n:
            continue
        groups[tuple(row[k] for k in _VARIANT_KEY)][(row["config_hash"], row["code_version"])].append(row)
    chosen, notes = {}, []
    for variant in sorted(groups, key=_order):
        pairs = sorted(groups[variant].items(), key=lambda kv: (-len(kv[1]), kv[0]))
        (hash_, version), best = pairs[0]
        chosen[variant] = best
        notes.append(f"{_variant_label(*variant)}: config {hash_}, code {version}, {len(best)} rows")
        for (other_hash, other_version), other in pairs[1:]:
            notes.append(f"  ignored: config {other_hash}, code {other_version}, {len(other)} rows")
    return chosen, notes


def _share(k: int, n: int) -> str:
    return f"{k / n:.0%}" if n else "–"


def _cell(sel: list[dict], n: int | None, text: str) -> str:
    return text if n is None or len(sel) >= n else f"{text} (n={len(sel)})"


def _mean_cycle_ms(sel: list[dict]) -> float:
    """Mean cycle latency over all cycles of the rows (each row's mean weighted by its cycles)."""
    pairs = [(int(r["cycles"]), float(r["latency_mean_ms"])) for r in sel
             if r.get("latency_mean_ms") not in (None, "") and int(r["cycles"]) > 0]
    total = sum(c for c, _ in pairs)
    return sum(c * m for c, m in pairs) / total if total else math.nan


def comparison_tables(variants: dict, n: int | None = None) -> tuple[str, dict]:
    """The three tables as Markdown for ``variants`` (``select_variants``), and a flat summary."""
    scenarios = [s for s in ALL_SETUP_NAMES if any(r["scenario"] == s for rows in variants.values() for r in rows)]
    # the paper's "overtaking after waiting" column always, one for each other waiting set-up with rows
    waiting = [s for s in WAITING_SETUP_NAMES if s == "overtake" or s in scenarios]
    summary: dict = {}
    head = ["planner / prediction"] + [SCENARIO_LABEL.get(s, s) for s in scenarios] + \
        [f"{SCENARIO_LABEL.get(s, s)} after waiting" for s in waiting] + ["collisions", "mean cycle ms"]
    lines = ["**Success rate** (goal reached without collision, off-road or time-out; paper in brackets)", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for variant, rows in variants.items():
        planner, label = variant[0], _variant_label(*variant)
        cells = []
        for scenario in scenarios:
            sel = [r for r in rows if r["scenario"] == scenario]
            wins = sum(r["outcome"] == "success" for r in sel)
            paper = PAPER.get(planner, {}).get(scenario)
            text = _share(wins, len(sel)) + ("" if paper is None else f" ({paper:.0%})")
            cells.append(_cell(sel, n, text) if sel else "–")
            if sel:
                summary[f"{label}|success_{scenario}"] = wins / len(sel)
        for scenario in waiting:
            over = [r for r in rows if r["scenario"] == scenario]
            waited = sum(r["outcome"] == "success" and r.get("waited_for_obstacle2") in (1, "1") for r in over)
            paper_waited = PAPER.get(planner, {}).get("waited") if scenario == "overtake" else None
            cells.append((_share(waited, len(over)) + ("" if paper_waited is None else f" ({paper_waited:.0%})"))
                         if over else "–")
            if over:
                summary[f"{label}|after_waiting_{scenario}"] = waited / len(over)
        collisions = sum(r["outcome"] == "collision" for r in rows)
        cells.append(f"{collisions} / {len(rows)}")
        mean_ms = _mean_cycle_ms(rows)
        cells.append("–" if math.isnan(mean_ms) else f"{mean_ms:.0f}")
        summary[f"{label}|collisions"] = collisions
        summary[f"{label}|mean_cycle_ms"] = mean_ms
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "**OPM comfort class** (share of episodes: normal or better / aggressive / extremely aggressive / "
              "abnormal; the paper's class in brackets)", "",
              "| planner / prediction | " + " | ".join(SCENARIO_LABEL.get(s, s) for s in scenarios) + " |",
              "|" + "---|" * (len(scenarios) + 1)]
    for variant, rows in variants.items():
        planner, label = variant[0], _variant_label(*variant)
        cells = []
        for scenario in scenarios:
            sel = [r for r in rows if r["scenario"] == scenario]
            if not sel:
                cells.append("–")
                continue
            shares = _opm_counts(sel)
            paper = PAPER_OPM.get(planner, {}).get(scenario)
            text = " / ".join(_share(k, len(sel)) for k in shares) + ("" if paper is None else f" ({paper})")
            cells.append(_cell(sel, n, text))
            summary[f"{label}|opm_normal_or_better_{scenario}"] = shares[0] / len(sel)
            summary[f"{label}|opm_abnormal_{scenario}"] = shares[3] / len(sel)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", *_driving_table(variants, scenarios, n, summary)]
    return "\n".join(lines), summary


def _opm_counts(sel: list[dict]) -> list[int]:
    """Episodes normal or better / aggressive / extremely aggressive / abnormal."""
    counts = Counter(r["opm_class"] for r in sel)
    return [sum(counts[c] for c in OPM_CLASSES[:OPM_CLASSES.index("normal") + 1]), counts["aggressive"],
            counts["extremely_aggressive"], counts["abnormal"]]


def _driving_table(variants: dict, scenarios: list[str], n: int | None, summary: dict) -> list[str]:
    """Table 3: one line per variant and set-up (see the module doc)."""
    head = ["planner / prediction", "set-up", "OPM", "hard braking", "switches", "max dec m/s²",
            "max lon jerk m/s³", "max lat jerk m/s³", "latency max ms", "latency p95 ms"]
    lines = ["**Comfort and driving** (per episode, over the episodes: OPM shares normal or better / aggressive / "
             "extremely aggressive / abnormal; hard braking = share with a fallback or emergency cycle; switches, "
             "max dec, max jerks, latency p95: medians of the episodes' values; latency max: worst cycle of all "
             f"episodes; {fmt(None, '')}: not stored in these rows)", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for variant, rows in variants.items():
        label = _variant_label(*variant)
        for scenario in scenarios:
            sel = [r for r in rows if r["scenario"] == scenario]
            if not sel:
                continue
            m = driving_metrics(sel)
            opm = " / ".join(_share(k, len(sel)) for k in _opm_counts(sel))
            cells = [_cell(sel, n, opm), fmt(m.hard_braking_share, ".0%"), fmt(m.median_switches, ".1f"),
                     fmt(m.median_max_dec, ".2f"), fmt(m.median_max_lon_jerk, ".2f"),
                     fmt(m.median_max_lat_jerk, ".2f"), fmt(m.latency_max_ms, ".0f"),
                     fmt(m.median_latency_p95_ms, ".0f")]
            lines.append(f"| {label} | {SCENARIO_LABEL.get(scenario, scenario)} | " + " | ".join(cells) + " |")
            for key, value in (("hard_braking_share", m.hard_braking_share),
                               ("median_decision_switches", m.median_switches),
                               ("median_max_dec", m.median_max_dec), ("median_max_lon_jerk", m.median_max_lon_jerk),
                               ("median_max_lat_jerk", m.median_max_lat_jerk), ("latency_max_ms", m.latency_max_ms),
                               ("median_latency_p95_ms", m.median_latency_p95_ms)):
                if value is not None:
                    summary[f"{label}|{key}_{scenario}"] = value
    return lines


def run_paper_report(argv=None, *, prog: str | None = None) -> dict:
    """The ``paper-report`` command with command-line arguments ``argv``; returns the flat summary."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=default_results_dir() / "paper",
                        help="folder with results.sqlite or episodes.csv")
    parser.add_argument("--n", type=int_at_least(1), default=100, help="episodes per cell (seeds 0..n-1)")
    parser.add_argument("--markdown", type=Path, default=None, help="also write the tables to this file")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        rows = load_rows(args.results)
    except FileNotFoundError as exc:
        parser.error(str(exc))
    variants, notes = select_variants(rows, args.n)
    if not variants:
        parser.error(f"{args.results}: no rows with seeds below {args.n}")
    text, summary = comparison_tables(variants, args.n)
    source = "\n".join(f"- {line}" if not line.startswith("  ") else f"  - {line.strip()}" for line in notes)
    document = f"{text}\n\nRows ({args.results}, seeds 0..{args.n - 1} per set-up):\n\n{source}\n"
    print(document)
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(document)
        print(f"tables: {args.markdown}")
    if args.json:
        write_json(args.json, summary)
    return summary
