"""Count motion primitives through the pipeline for each generator rule set, and for the shared XMLs.

Why the paper's 2697, the tutorial generator's 2071 and the baseline's 2709 differ: all sample the same
BMW 320i grid (21 speeds x 17 steering angles, T = 0.5 s), but with the rules of two different
commonroad-search generators.
``PrimitiveGrid.gsmp()`` (the 2019 GSMP notebook that made the published file) reproduces every one
of its 2697 primitives to 1e-15 (checked against the SM pickle) plus 12 more: two borderline 0.1 s
transitions (0.0188 m and 0.019996 m misfit against the 0.02 m margin) that the original's SLSQP fit
rejected (one of them on one mirror side only) keep 4 more raw primitives, which rescue 8 from pruning.

Columns: raw (generated incl. mirrors, or <Trajectory> elements of a file), unique (after the loader's
dedupe), loaded (after iterative dead-end pruning), off_grid (raw primitives whose end speed misses the
speed grid, v_switch saturation; the loader prunes them), mean successors.

Usage: python experiments/count_primitives.py [--shared ../shared] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from ffjax.baselines import PrimitiveGrid, count_primitives, load_primitives, read_primitive_file

# name -> (grid, what it is). The baseline's default set is "GSMP (reproduces 2697)" (MotionPrimitivePlanner).
RULES = {
    "tutorial (PrimitiveGrid())": (PrimitiveGrid(), "SM tutorial generator: RK4~odeint, check per 0.1 s, quirk"),
    "tutorial, no quirk": (PrimitiveGrid(original_quirk=False), "as above, without the first-failure break"),
    "tutorial, Euler 0.05 s": (PrimitiveGrid(integrator="euler", substeps=2), "quirk kept"),
    "GSMP without validator": (PrimitiveGrid.gsmp(validator="none"), "Euler 0.05, check per sub-step"),
    "GSMP with RK4": (PrimitiveGrid.gsmp(integrator="rk4", substeps=10), "GSMP rules, exact integration"),
    "GSMP (reproduces 2697; baseline default)": (PrimitiveGrid.gsmp(), "Euler 0.05, check per sub-step, 0.02 m fit"),
}
PUBLISHED = {"raw": 3066, "unique": 2858, "loaded": 2697, "mean_successors": 21.24}  # GS output + SM pickle
SPEC_LOADED = {"V_0.0_20.0_Vstep_4.0": 167, "V_0.0_20.0_Vstep_2.0": 524, "V_0.0_20.0_Vstep_1.0": 207}


def rule_rows() -> list[dict]:
    rows = []
    for name, (grid, note) in RULES.items():
        c = count_primitives(grid)
        rows.append({"rules": name, "raw": c.raw, "unique": c.unique, "loaded": c.loaded, "off_grid": c.off_grid,
                     "mean_successors": round(c.mean_successors, 2), "note": note})
    rows.append({"rules": "published BMW320i 2697 file", **PUBLISHED, "off_grid": None,
                 "note": "GS loader print + SM automaton pickle (spec section 1)"})
    return rows


def xml_rows(shared: Path) -> list[dict]:
    rows = []
    for path in sorted((shared / "motion_primitives").glob("*.xml")):
        raw, short = read_primitive_file(path)
        ends = raw[:, [0, -1]].reshape(len(raw), -1)
        prims = load_primitives(path)
        expected = next((n for prefix, n in SPEC_LOADED.items() if path.name.startswith(prefix)), None)
        rows.append({"rules": path.name, "raw": len(raw) + short, "unique": len(np.unique(ends, axis=0)),
                     "loaded": len(prims), "off_grid": None, "mean_successors": round(prims.mean_successors, 2),
                     "note": f"spec: {expected}" if expected else "spec: 7"})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--shared", type=Path, default=Path(os.environ.get("FFJAX_SHARED", "../shared")))
    ap.add_argument("--json", type=Path, help="write the rows as JSON here")
    args = ap.parse_args()
    rows = rule_rows() + (xml_rows(args.shared) if (args.shared / "motion_primitives").is_dir() else [])
    print(f"{'rules / file':<70} {'raw':>5} {'uniq':>5} {'loaded':>6} {'offgrid':>7} {'succ':>6}  note")
    for r in rows:
        off = "-" if r["off_grid"] is None else r["off_grid"]
        print(f"{r['rules']:<70} {r['raw']:>5} {r['unique']:>5} {r['loaded']:>6} {off:>7} "
              f"{r['mean_successors']:>6}  {r['note']}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
